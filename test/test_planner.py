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

"""plan(): feasible paths on both forests, determinism, stopping, and its errors."""

from grkoa_planner import PAPER_MODE, plan, PlanResult, Scenario
from grkoa_planner.path.cost import check_path
from grkoa_planner.resources import config_path
import numpy as np
import pytest

# The paper's GRKOA alone (the pipeline, plan()'s default, is tested in test_pipeline.py).
PAPER = PAPER_MODE
SIMPLE = Scenario.from_yaml(config_path('simple_forest.yaml'))
COMPLEX = Scenario.from_yaml(config_path('complex_forest.yaml'))


@pytest.mark.parametrize('scenario', [SIMPLE, COMPLEX], ids=['simple', 'complex'])
def test_grkoa_plans_a_feasible_path_on_both_forests_for_ten_seeds(scenario):
    for seed in range(10):
        r = plan(scenario, algorithm='grkoa', seed=seed, **PAPER)
        assert isinstance(r, PlanResult)
        assert r.feasible, f'seed {seed}: {r.reason}'
        # Re-check with the independent verdict, and the contract of each field.
        assert check_path(scenario, r.path).feasible
        assert r.path.shape == (100, 3) and r.waypoints.shape == (5, 3)
        np.testing.assert_allclose(r.path[0], scenario.start)
        np.testing.assert_allclose(r.path[-1], scenario.goal)
        assert r.length == pytest.approx(np.linalg.norm(np.diff(r.path, axis=0), axis=1).sum())
        assert r.length >= 152.63  # never shorter than the straight line
        assert r.evaluations == 30 * 51
        assert r.history.shape == (51,) and np.all(np.diff(r.history) <= 0)
        assert r.cost == pytest.approx(r.history[-1])
        assert r.seconds > 0


def test_simple_forest_paths_end_near_the_straight_line():
    lengths = [plan(SIMPLE, seed=s).length for s in range(5)]
    assert max(lengths) < 175.0  # measured: 154-157 with grkoa at 30 x 50


@pytest.mark.slow
def test_same_seed_same_path_bit_for_bit_and_seed_minus_one_is_fresh():
    a = plan(COMPLEX, seed=3)
    b = plan(COMPLEX, seed=3)
    assert np.array_equal(a.path, b.path) and a.cost == b.cost
    # Another seed is another run of the optimiser; the pipeline's refinement may still
    # reach the same path from the same corridor (it does for 3 and 4), the paper's may not.
    # With corridor seeds the global search may not improve on the best corridor's start
    # in either run (on this forest it does not: both histories are that start's cost),
    # so the runs are compared with random seeding.
    a1, c1 = (plan(COMPLEX, seed=s, seeding='random') for s in (3, 4))
    assert not np.array_equal(a1.history, c1.history)
    assert not np.array_equal(
        plan(COMPLEX, seed=3, **PAPER).path, plan(COMPLEX, seed=4, **PAPER).path
    )
    d, e = plan(COMPLEX, seed=-1, iterations=2), plan(COMPLEX, seed=-1, iterations=2)
    assert d.seed != e.seed and d.seed >= 0


def test_on_iteration_sees_every_iteration_and_should_stop_ends_early():
    seen = []
    r = plan(
        COMPLEX,
        seed=0,
        iterations=10,
        on_iteration=lambda k, best: seen.append((k, best)),
        **PAPER,
    )
    assert [k for k, _ in seen] == list(range(11))
    assert [b for _, b in seen] == r.history.tolist()
    calls = []

    def stop():
        calls.append(1)
        return len(calls) >= 4

    s = plan(COMPLEX, seed=0, iterations=50, should_stop=stop, **PAPER)
    assert s.stopped and s.history.size == 4 and s.evaluations == 30 * 4


@pytest.mark.parametrize('refine', [False, True], ids=['paper', 'pipeline'])
def test_should_stop_ends_a_sequential_sweep_between_planets(refine):
    """The reference code's order moves one planet at a time: plan() stops inside a sweep."""
    calls = []

    def stop():
        calls.append(1)
        return len(calls) > 12

    seq = {'update_order': 'sequential'}
    r = plan(
        COMPLEX,
        seed=0,
        iterations=50,
        should_stop=stop,
        hyper=seq,
        refine=refine,
        seeding='random',
    )
    # Polls: after the initial population, then one before each of the 30 planets.
    assert r.stopped and r.history.size == 1 and r.evaluations == 30 + 11
    assert not r.refined
    never = plan(COMPLEX, seed=0, iterations=3, should_stop=lambda: False, hyper=seq, **PAPER)
    plain = plan(COMPLEX, seed=0, iterations=3, hyper=seq, **PAPER)
    assert np.array_equal(never.path, plain.path)
    assert np.array_equal(never.history, plain.history)


@pytest.mark.parametrize(
    'kwargs, field',
    [
        ({'goal': (94.0, 89.0, float('nan'))}, 'goal'),
        ({'goal': (94.0, 89.0, 300.0)}, 'goal z=300 is outside the bounds'),
        ({'start': (52.0, 52.0, 10.0)}, 'start z=10 is below the terrain'),
        ({'goal': (45.0, 30.0, 200.0)}, 'goal (45, 30) is inside threat 0'),
        ({'goal': (10.0, 10.0, 50.0)}, 'equals start'),
        ({'algorithm': 'nope'}, 'nope'),
        ({'population': 1}, 'population=1'),
        ({'population': 2.5}, 'population=2.5'),
        ({'iterations': -1}, 'iterations=-1'),
        ({'seed': -7}, 'seed=-7'),
        ({'waypoints': -1}, 'waypoints=-1'),
        ({'samples': 1}, 'samples=1'),
    ],
)
def test_invalid_input_raises_naming_the_field(kwargs, field):
    with pytest.raises(ValueError) as err:
        plan(COMPLEX, **kwargs)
    assert field in str(err.value)


def test_infeasible_result_says_why():
    # Two iterations of a tiny population cannot cross the complex forest reliably; find a
    # seed whose best path is infeasible and check the reason names the violation.
    for seed in range(40):
        r = plan(COMPLEX, population=2, iterations=0, seed=seed, **PAPER)
        if not r.feasible:
            assert 'below terrain' in r.reason or 'threat' in r.reason
            assert not check_path(COMPLEX, r.path).feasible
            return
    pytest.fail('no infeasible random path in 40 seeds')


def test_waypoints_0_are_chosen_from_the_route_and_5_in_the_paper_mode():
    from grkoa_planner.planning.corridors import AUTO_MAX, AUTO_MIN

    r = plan(COMPLEX, seed=0, iterations=5, waypoints=0)
    assert AUTO_MIN <= len(r.waypoints) <= AUTO_MAX and r.feasible
    paper = plan(COMPLEX, seed=0, iterations=5, waypoints=0, **PAPER)
    same = plan(COMPLEX, seed=0, iterations=5, waypoints=5, **PAPER)
    assert len(paper.waypoints) == 5 and np.array_equal(paper.path, same.path)
