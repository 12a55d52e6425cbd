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
Progress bars on stderr behind one interface, ``callable(done, total)``.

``make_progress(label)`` returns tqdm's bar when tqdm is installed, else a plain-text one
(``trials [#####-----]  40/100   3.2 s``). ``batch.iter_batch(progress=True)`` uses it.
"""

import sys
import time


class Progress:
    """A plain-text progress bar on stderr: ``trials [#####-----]  40/100   3.2 s``."""

    def __init__(self, label: str = 'trials', stream=None, width: int = 30):
        self.label = label
        self.stream = stream or sys.stderr
        self.width = width
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int):
        filled = int(self.width * done / total)
        bar = '#' * filled + '-' * (self.width - filled)
        end = '\n' if done == total else ''
        self.stream.write(
            f'\r{self.label} [{bar}] {done:>{len(str(total))}}/{total} '
            f'{time.perf_counter() - self.t0:6.1f} s{end}'
        )
        self.stream.flush()


class _Tqdm:
    """tqdm's bar behind the ``callable(done, total)`` interface."""

    def __init__(self, tqdm, label: str):
        self._tqdm, self._label, self._bar = tqdm, label, None

    def __call__(self, done: int, total: int):
        if self._bar is None:
            self._bar = self._tqdm(total=total, desc=self._label, file=sys.stderr)
        self._bar.update(done - self._bar.n)
        if done == total:
            self._bar.close()


def make_progress(label: str = 'trials'):
    """Return a ``callable(done, total)`` bar on stderr: tqdm's if installed, else plain."""
    try:
        from tqdm import tqdm
    except ImportError:
        return Progress(label)
    return _Tqdm(tqdm, label)
