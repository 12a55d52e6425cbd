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

"""The programs run with one BLAS thread unless the environment says otherwise."""

import os
import subprocess
import sys

from grkoa_planner import blas

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHOW = "import os; print(','.join(os.environ.get(v, '-') for v in {!r}))".format(blas.VARIABLES)


def _run(code: str, **env) -> str:
    base = {k: v for k, v in os.environ.items() if k not in blas.VARIABLES}
    run = subprocess.run(
        [sys.executable, '-c', code],
        env=dict(base, **env),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    return run.stdout.strip().splitlines()[-1]


def test_unset_counts_become_one_and_set_ones_are_kept(monkeypatch):
    env = {'OMP_NUM_THREADS': '3'}
    monkeypatch.setitem(sys.modules, 'numpy', sys)  # numpy loaded: too late to change
    assert blas.prefer_one_thread(env) is False and env == {'OMP_NUM_THREADS': '3'}
    monkeypatch.delitem(sys.modules, 'numpy')
    assert blas.prefer_one_thread(env) is True
    assert env == {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '3', 'MKL_NUM_THREADS': '1'}


def test_the_cli_sets_one_thread_before_numpy_and_keeps_the_users_choice():
    code = 'import grkoa_planner.apps.cli, numpy; ' + SHOW
    assert _run(code) == '1,1,1'
    assert _run(code, OPENBLAS_NUM_THREADS='4') == '4,1,1'


def test_the_library_alone_leaves_the_environment_alone():
    assert _run('import grkoa_planner, numpy; grkoa_planner.plan; ' + SHOW) == '-,-,-'


def test_the_node_sets_one_thread_before_it_imports_the_node():
    # lifetime.main, with a stand-in for the node module (the heavy imports): the counts are
    # set, and nothing before the node's import has loaded numpy, so they take effect.
    code = (
        'import os, sys, types\n'
        'from grkoa_planner.ros import lifetime\n'
        'lifetime.hold_stop_signals = lambda: None\n'
        "sys.modules['grkoa_planner.ros.node'] = types.SimpleNamespace(main=lambda: 0)\n"
        "assert lifetime.main() == 0 and 'numpy' not in sys.modules\n" + SHOW
    )
    assert _run(code) == '1,1,1'
    assert _run(code, MKL_NUM_THREADS='2') == '1,1,2'
