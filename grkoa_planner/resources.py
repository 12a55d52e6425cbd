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

"""Files and folders: where the bundled configs are, and whether an output can be written."""

import os
import sys

from .errors import PlanInputError

PACKAGE = 'grkoa_planner'


def share_dirs():
    """Candidate share/grkoa_planner directories, most specific first."""
    dirs = []
    try:  # a ROS install (colcon or apt): the ament index knows the share directory
        from ament_index_python.packages import get_package_share_directory

        dirs.append(get_package_share_directory(PACKAGE))
    except Exception:  # noqa: BLE001 - not on a ROS install, or package not indexed
        pass
    dirs.append(os.path.join(sys.prefix, 'share', PACKAGE))  # pip / venv
    dirs.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # source tree
    return dirs


def config_path(name='complex_forest.yaml'):
    """Absolute path of a bundled config file; ValueError naming it if absent."""
    if os.path.sep in name or os.path.exists(name):
        return name
    for d in share_dirs():
        p = os.path.join(d, 'config', name)
        if os.path.exists(p):
            return p
    from .errors import BAD_CONFIG_FILE, PlanInputError

    raise PlanInputError(
        f'config file {name!r} not found in {share_dirs()}', 'config', BAD_CONFIG_FILE
    )


def check_output_file(path: str, flag: str) -> None:
    """Refuse (PlanInputError, naming ``flag``) an output file that cannot be written."""
    full = os.path.abspath(path)
    if os.path.isdir(full):
        raise PlanInputError(f'{flag} {path!r} is a directory, not a file', flag)
    if os.path.exists(full):
        if not os.access(full, os.W_OK):
            raise PlanInputError(f'{flag} {path!r} is not writable', flag)
        return
    _check_creatable(os.path.dirname(full), path, flag)


def check_output_dir(path: str, flag: str) -> None:
    """Refuse an output folder that is a file or cannot be created or written."""
    full = os.path.abspath(path)
    if os.path.exists(full):
        if not os.path.isdir(full):
            raise PlanInputError(f'{flag} {path!r} is a file, not a folder', flag)
        if not os.access(full, os.W_OK | os.X_OK):
            raise PlanInputError(f'{flag} {path!r} is not writable', flag)
        return
    _check_creatable(os.path.dirname(full), path, flag)


def _check_creatable(folder: str, path: str, flag: str) -> None:
    """Refuse a path whose nearest existing ancestor is not a writable folder."""
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    if not os.path.isdir(folder):
        raise PlanInputError(f'{flag} {path!r}: {folder!r} is a file, not a folder', flag)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise PlanInputError(f'{flag} {path!r}: folder {folder!r} is not writable', flag)
