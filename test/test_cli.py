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

"""grkoa-plan as a user runs it: a subprocess, its JSON and its plot."""

import json
import os
import subprocess
import sys

from grkoa_planner.resources import config_path
import numpy as np
import pytest

pytestmark = pytest.mark.apps  # left out of bash run.sh test-fast


def run(*args):
    return subprocess.run(
        [sys.executable, '-m', 'grkoa_planner.apps.cli', *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_plan_json_parses_and_matches_the_contract(tmp_path):
    out = tmp_path / 'new folder' / 'path.png'  # a folder that does not exist yet
    p = run(
        '--config',
        config_path('complex_forest.yaml'),
        '--start',
        '10',
        '10',
        '50',
        '--goal',
        '94',
        '89',
        '150',
        '--seed',
        '1',
        '--json',
        '--plot',
        str(out),
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    for key in ('length', 'cost', 'feasible', 'seconds', 'evaluations', 'waypoints', 'path'):
        assert key in d
    # N per iteration done, after the initial N; at most 50 (the stall can end it first).
    assert d['feasible'] is True and d['evaluations'] == 30 * len(d['history']) <= 30 * 51
    path = np.array(d['path'])
    assert path.shape == (100, 3)
    np.testing.assert_allclose(path[0], [10, 10, 50])
    np.testing.assert_allclose(path[-1], [94, 89, 150])
    assert d['length'] > 152.63
    assert out.exists() and out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert os.path.getsize(out) > 20000


def test_plan_defaults_to_the_bundled_complex_forest():
    p = run('--seed', '0', '--iterations', '5')
    assert p.returncode == 0, p.stderr
    assert 'length' in p.stdout and 'feasible' in p.stdout


def test_bad_goal_and_missing_file_exit_non_zero_naming_them(tmp_path):
    p = run('--goal', '94', '89', '999')
    assert p.returncode == 2 and 'goal z=999 is outside the bounds' in p.stderr
    missing = str(tmp_path / 'nowhere.yaml')
    p = run('--config', missing)
    assert p.returncode == 2 and 'nowhere.yaml' in p.stderr
    p = run('--algorithm', 'annealing')
    assert p.returncode == 2 and 'annealing' in p.stderr
