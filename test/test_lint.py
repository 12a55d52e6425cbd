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
Style is a test, as in every ROS 2 package; in the suite it is cheap.

``bash run.sh test`` runs, in a few seconds:
- ruff with the ament rules (pyproject.toml: ament_flake8's pycodestyle, pyflakes,
  flake8-builtins, -comprehensions and -quotes checks, and ament_pep257's docstring checks);
- ruff's formatter, which must leave the tree unchanged (``ruff format .`` formats it);
- what ruff does not check as ament_flake8 does: the import order (flake8-import-order's
  google style, run alone, as a second opinion on ruff's isort settings) and
  continuation-line indents (pycodestyle's E12x);
- the copyright header;
- mypy on the core library (skipped when mypy is absent).

ament_flake8 and ament_pep257 themselves (``ament`` marker: some 20 s of CPU) run where the
ROS tools are the judge: a plain ``pytest`` or ``colcon test``, ``bash run.sh lint`` and CI.
"""

import os
import shutil
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATHS = [
    os.path.join(ROOT, p)
    for p in (
        'grkoa_planner',
        'grkoa_msgs_py',
        'test',
        'benchmarks',
        'stress',
        'launch',
        'tools',
        'setup.py',
    )
]
pytestmark = pytest.mark.linter


def python_files():
    """Every Python file the lints cover, sorted."""
    files = []
    for base in PATHS:
        files += (
            [base]
            if base.endswith('.py')
            else [
                os.path.join(d, f) for d, _, fs in os.walk(base) for f in fs if f.endswith('.py')
            ]
        )
    return sorted(files)


def _tool(name):
    """Return the command that runs ``name`` from this interpreter's environment, or skip."""
    exe = shutil.which(name, path=os.path.dirname(sys.executable)) or shutil.which(name)
    if exe is None:
        pytest.skip(f'{name} is not installed (pip install -e .[test] installs it)')
    return exe


def test_ruff_finds_nothing():
    run = subprocess.run(
        [_tool('ruff'), 'check', '--no-cache', '--output-format', 'concise', *PATHS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stdout + run.stderr


def test_ruff_format_leaves_the_tree_unchanged():
    run = subprocess.run(
        [_tool('ruff'), 'format', '--check', '--no-cache', *PATHS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, 'run `ruff format .`:\n' + run.stdout + run.stderr


def test_import_order_is_ament_flake8s():
    from flake8_import_order.checker import ImportOrderChecker
    from flake8_import_order.styles import lookup_entry_point

    options = {
        'import_order_style': lookup_entry_point('google'),
        'application_import_names': [],
        'application_package_names': [],
    }
    errors = []
    for path in python_files():
        checker = ImportOrderChecker(path, None)
        checker.options = options
        errors += [
            f'{os.path.relpath(path, ROOT)}:{e.lineno}: {e.message}'
            for e in checker.check_order()
            if e.code != 'I202'
        ]  # ament ignores I202
    assert not errors, '\n'.join(errors)


def test_continuation_lines_are_ament_flake8s():
    """Check continuation-line indents (pycodestyle's E12x), which ruff does not check."""
    run = subprocess.run(
        [sys.executable, '-m', 'pycodestyle', '--select=E12,E13', '--max-line-length=99', *PATHS],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    # E121, E123 and E126 are pycodestyle's default ignores, which ament_flake8 keeps.
    errors = [
        line
        for line in run.stdout.splitlines()
        if line and not any(f' {c} ' in line for c in ('E121', 'E123', 'E126'))
    ]
    assert not errors and not run.stderr, '\n'.join(errors) + run.stderr


def test_copyright_header_on_every_python_file():
    # ament_copyright is not on PyPI; this checks the same thing for our one licence.
    missing = []
    for path in python_files():
        with open(path, encoding='utf-8') as fh:
            head = fh.read(600)
        if (
            'Copyright 2026 grkoa_planner developers' not in head
            or 'Apache License, Version 2.0' not in head
        ):
            missing.append(os.path.relpath(path, ROOT))
    assert not missing, f'no copyright header: {missing}'


@pytest.mark.slow
def test_mypy_passes_on_the_core():
    pytest.importorskip('mypy', reason='mypy is not installed (pip install -e .[test])')
    run = subprocess.run(
        [sys.executable, '-m', 'mypy'], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, run.stdout + run.stderr


@pytest.mark.ament
def test_flake8():
    from ament_flake8.main import main_with_errors

    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, f'Found {len(errors)} code style errors / warnings:\n' + '\n'.join(errors)


@pytest.mark.ament
def test_pep257():
    from ament_pep257.main import main

    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
