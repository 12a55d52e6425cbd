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

"""Style is a test, as in every ROS 2 package: ament_flake8, ament_pep257, copyright."""

import os

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATHS = [os.path.join(ROOT, p) for p in ('grkoa_planner', 'grkoa_msgs_py', 'test',
                                         'benchmarks', 'stress', 'launch', 'tools',
                                         'setup.py')]


@pytest.mark.linter
def test_flake8():
    from ament_flake8.main import main_with_errors
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)


@pytest.mark.linter
def test_pep257():
    from ament_pep257.main import main
    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'


@pytest.mark.linter
def test_copyright_header_on_every_python_file():
    # ament_copyright is not on PyPI; this checks the same thing for our one licence.
    missing = []
    for base in PATHS:
        files = [base] if base.endswith('.py') else [
            os.path.join(d, f) for d, _, fs in os.walk(base) for f in fs if f.endswith('.py')]
        for path in files:
            with open(path, encoding='utf-8') as fh:
                head = fh.read(600)
            if 'Copyright 2026 grkoa_planner developers' not in head or \
                    'Apache License, Version 2.0' not in head:
                missing.append(os.path.relpath(path, ROOT))
    assert not missing, f'no copyright header: {missing}'
