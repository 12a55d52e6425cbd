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

"""The benchmarks of the independent references run, on a tiny budget (not their figures)."""

import json

from benchmarks import quality, references, worlds
from grkoa_planner import Scenario
import numpy as np
import pytest


def test_every_family_makes_valid_worlds_as_a_function_of_family_index_seed():
    for spec in worlds.population(per_family=3):
        params = worlds.parameters(spec)
        sc = Scenario.from_dict(params)
        sc.check_point('start', sc.start)
        sc.check_point('goal', sc.goal)
        assert params == worlds.generate(spec['family'], spec['index'], spec['seed'])
    a = worlds.generate('ridge', 0, 0)
    assert a != worlds.generate('ridge', 1, 0) and a != worlds.generate('ridge', 0, 1)
    assert len(worlds.population()) >= 100
    names = {s['name'] for s in worlds.named()}
    assert {'simple', 'complex', 'ridge_pass', 'narrow_gap'} <= names


def test_worlds_module_runs(capsys):
    assert worlds.main(['--per-family', '1']) == 0
    assert 'every one valid' in capsys.readouterr().out


def test_independent_spline_and_objective_agree_with_the_planner_without_threats():
    spec = worlds.named()[0]                                # the simple forest: no threats
    sc, cost = references.make_cost(spec)
    x = np.random.default_rng(0).uniform(cost.lb, cost.ub, cost.lb.size)
    assert np.allclose(references.spline_path(sc.start, sc.goal, x), cost.path(x),
                       atol=1e-9)
    ind = references.independent(spec, x)
    assert ind['length'] == pytest.approx(float(cost.terms(x[None]).length[0]), rel=1e-12)
    assert ind['band'] == 0.0
    # Fitted to the straight line, the spline is the straight line.
    line = references.fit(cost, np.array([sc.start, sc.goal]))
    assert references.independent(spec, line)['length'] == pytest.approx(
        float(np.linalg.norm(sc.goal - sc.start)), rel=1e-6)


def test_independent_band_is_at_most_the_planners_bound():
    spec = {s['name']: s for s in worlds.named()}['complex']
    sc, cost = references.make_cost(spec)
    r = references.de_task({'kind': 'de', 'world': spec, 'seed': 0, 'budget': 3000})
    assert r['cost'] is not None and r['evaluations'] >= 3000
    t = cost.terms(np.array(r['waypoints'])[None])
    assert r['cost'] == pytest.approx(float(t.cost[0]))
    assert r['independent_cost'] <= r['cost'] + 1e-9
    assert r['independent_cost'] >= float(t.length[0]) - 1e-9


def test_references_module_writes_a_file(tmp_path):
    out = tmp_path / 'refs.json'
    assert references.main(['--named', '--worlds', 'simple', '--budget', '1',
                            '--de-seeds', '2', '--ompl-seconds', '0',
                            '--out', str(out)]) == 0
    doc = json.loads(out.read_text())
    entry = doc['worlds']['simple']
    assert entry['cost'] is not None and entry['check_path'] and entry['independent_checker']
    assert [r['seed'] for r in entry['runs']] == [0, 1]
    assert 'de_spread_percent' in entry and doc['budget']['de_seeds'] == 2


def test_quality_module_runs(capsys):
    assert quality.main(['--worlds', 'simple,ridge-00', '--population', '--seeds', '1',
                         '--planners', 'paper GRKOA']) == 0
    out = capsys.readouterr().out
    assert 'paper GRKOA' in out and '2/2 by check_path' in out


def test_ompl_reference_and_like_for_like_peers(capsys):
    pytest.importorskip('ompl')
    spec = worlds.named()[0]
    r = references.ompl_task({'kind': 'ompl', 'world': spec, 'seed': 1, 'seconds': 1.0,
                              'budget': 600})
    # A time-limited search may find nothing on a busy machine; what it finds is confirmed.
    if r['cost'] is None:
        assert r['method'] == 'OMPL Informed RRT*: no path' and r['evaluations'] == 0
    else:
        assert r['feasible'] and r['evaluations'] >= 600 and 'fitted' in r['method']
    from benchmarks import peers
    assert peers.main(['--pipeline', '--worlds', 'simple', '--runs', '1', '--ompl-runs', '1',
                       '--core', '-1']) == 0
    assert 'Ratio distribution' in capsys.readouterr().out
