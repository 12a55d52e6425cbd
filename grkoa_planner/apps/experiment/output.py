# Copyright 2026 grkoa_planner developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The output folder of a sweep: proved writable before the work, replaced whole at the end.

``OutputFolder('out/paper')`` works in ``out/paper.partial/`` beside it: ``prepare()``
creates that folder and its journal (so an output that cannot be written is found before
the first plan), the batch appends finished records to ``journal``, the outputs are written
into ``result`` and ``commit()`` puts them in place by renaming folders: ``out/paper`` is
at every moment either the whole earlier run, absent for an instant, or the whole new one,
never files of two runs. Until the commit the earlier run stays as it was and the journal
stays for ``--resume``; after it the work folder is gone.

The folder named by the user is replaced as a whole, so it must be new, empty, or one that
this tool wrote (``owns(path)`` says which): anything else is refused before the work
rather than deleted.
"""

import os
import shutil
from typing import Callable, Optional

from ...errors import PlanInputError

SUFFIX = '.partial'
JOURNAL = 'trials.jsonl'


class OutputFolder:
    """One run's output folder ``path`` and its work folder ``path + '.partial'``."""

    def __init__(
        self, path: str, flag: str = '--out', owns: Optional[Callable[[str], bool]] = None
    ):
        """``owns(path)``: True if an existing non-empty ``path`` is an earlier output."""
        self.given = path
        self.path = os.path.abspath(path)
        self.flag = flag
        self.owns = owns or (lambda _: False)
        self.work = self.path + SUFFIX
        self.journal = os.path.join(self.work, JOURNAL)
        self.result = os.path.join(self.work, 'result')
        self._previous = os.path.join(self.work, 'previous')

    def _refuse(self, why: str) -> PlanInputError:
        return PlanInputError(f'{self.flag} {self.given!r} {why}', self.flag)

    def prepare(self, resume: bool = False) -> int:
        """
        Check the folder, create the work folder and journal; return the records it held.

        Without ``resume`` the journal starts empty (the records it held are dropped).

        Raises PlanInputError naming the flag when the folder is a file, holds files this
        tool did not write, or cannot be written (the journal is created to prove it).
        """
        from .batch import read_journal

        if os.path.exists(self.path):
            if not os.path.isdir(self.path):
                raise self._refuse('is a file, not a folder')
            if os.listdir(self.path) and not self.owns(self.path):
                raise self._refuse(
                    'holds files of something else; it would be replaced as '
                    'a whole: give a new or empty folder, or an earlier '
                    'output of this command'
                )
        if os.path.exists(self.work) and not os.path.isdir(self.work):
            raise self._refuse(f'cannot be written: its work folder {self.work!r} is a file')
        try:
            os.makedirs(self.work, exist_ok=True)
            for stale in (self.result, self._previous):
                if os.path.isdir(stale):
                    shutil.rmtree(stale)
            found = len(read_journal(self.journal)) if os.path.exists(self.journal) else 0
            with open(self.journal, 'a' if resume else 'w', encoding='utf-8'):
                pass
            os.makedirs(self.result)
        except OSError as exc:
            raise self._refuse(
                f'cannot be written: {exc.strerror or exc}'
                + (f' ({exc.filename})' if exc.filename else '')
            ) from None
        return found

    def commit(self):
        """Put ``result`` in place of the folder, as a whole, and remove the work folder."""
        if os.path.exists(self.path):
            os.rename(self.path, self._previous)
        os.rename(self.result, self.path)
        shutil.rmtree(self._previous, ignore_errors=True)
        if os.path.exists(self.journal):
            os.remove(self.journal)
        try:
            os.rmdir(self.work)
        except OSError:
            pass  # someone put other files there: leave them

    def abandon(self):
        """Remove the work folder if its journal holds nothing to resume (a failed start)."""
        from .batch import read_journal

        if os.path.exists(self.journal) and read_journal(self.journal):
            return
        if os.path.exists(self.journal):
            os.remove(self.journal)
        shutil.rmtree(self.result, ignore_errors=True)
        try:
            os.rmdir(self.work)
        except OSError:
            pass
