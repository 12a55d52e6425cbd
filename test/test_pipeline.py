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

"""The planning pipeline: corridor seeding, refinement, its switches and its guards."""

import os

from grkoa_planner import PAPER_MODE, plan, Scenario
from grkoa_planner.errors import PlanInputError
from grkoa_planner.path.cost import check_path, PathCost
from grkoa_planner.planning import kernels, pipeline
from grkoa_planner.planning.corridors import corridor_waypoints, find_corridors
from grkoa_planner.planning.optimizers import make_optimizer
from grkoa_planner.planning.refine import SmoothObjective
from grkoa_planner.resources import config_path
import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
COMPLEX = Scenario.from_yaml(config_path('complex_forest.yaml'))
PAPER = PAPER_MODE


@pytest.mark.parametrize('algorithm', ['grkoa', 'pso', 'koa-matlab'])
def test_paper_switches_are_the_optimiser_alone(algorithm):
    """refine=False, seeding='random' is the optimiser alone, bit for bit."""
    r = plan(COMPLEX, algorithm=algorithm, seed=5, **PAPER)
    cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100)
    res = make_optimizer(algorithm).minimize(
        cost, cost.lb, cost.ub, 30, 50, np.random.default_rng(5)
    )
    assert np.array_equal(r.path, cost.path(res.x))
    assert np.array_equal(r.history, res.history)
    assert r.evaluations == res.evaluations and r.cost == res.fun
    assert (r.seeding, r.refined, r.refine_evaluations, r.notes) == ('random', False, 0, '')


def test_init_rows_replace_only_their_rows():
    """Optimizer.minimize(init=...) swaps rows of the first population, nothing else."""
    seen = []

    def f(X):
        seen.append(X.copy())
        return (X**2).sum(axis=1)

    lb, ub = -np.ones(4), np.ones(4)
    init = np.full((3, 4), 0.25)
    make_optimizer('pso').minimize(f, lb, ub, 8, 0, np.random.default_rng(1))
    plain = seen.pop()
    make_optimizer('pso').minimize(f, lb, ub, 8, 0, np.random.default_rng(1), init=init)
    seeded = seen.pop()
    assert np.array_equal(seeded[:3], init) and np.array_equal(seeded[3:], plain[3:])
    with pytest.raises(ValueError):
        make_optimizer('pso').minimize(f, lb, ub, 2, 0, np.random.default_rng(1), init=init)


def test_pipeline_is_the_default_and_repeatable():
    a = plan(COMPLEX, seed=2)
    b = plan(COMPLEX, seed=2)
    assert a.seeding == 'corridors' and a.corridors >= 2 and a.feasible
    assert np.array_equal(a.path, b.path) and a.cost == b.cost
    paper = plan(COMPLEX, seed=2, **PAPER)
    assert a.cost <= paper.cost


@pytest.mark.parametrize(
    'kwargs, field',
    [({'refine': 1}, 'planner.refine'), ({'seeding': 'lattice'}, 'planner.seeding')],
)
def test_bad_switches_are_refused(kwargs, field):
    with pytest.raises(PlanInputError) as err:
        plan(COMPLEX, **kwargs)
    assert err.value.field == field and err.value.code == 'INVALID_PARAMETER'


@pytest.mark.slow
def test_pipeline_beats_paper_grkoa_on_the_narrow_gap():
    """
    The hardest forest for the paper's GRKOA: a wall of threats with one narrow gap.

    Margin stated: for every one of 10 seeds, the pipeline's objective is at least 10 %
    below the paper GRKOA's with the same seed (the benchmark measures about 25-45 %).
    """
    sc = Scenario.from_yaml(os.path.join(ROOT, 'benchmarks', 'forests', 'narrow_gap.yaml'))
    for seed in range(10):
        paper = plan(sc, seed=seed, **PAPER)
        ours = plan(sc, seed=seed)
        assert ours.feasible
        assert ours.cost <= 0.9 * paper.cost, (seed, ours.cost, paper.cost)


def _fd_check(obj, w, step=1e-6):
    f, g = obj.value_and_grad(w)
    fd = np.array(
        [
            (obj.value_and_grad(w + e)[0] - obj.value_and_grad(w - e)[0]) / (2 * step)
            for e in np.eye(w.size) * step
        ]
    )
    return np.abs(g - fd).max() / max(np.abs(fd).max(), 1.0)


def test_analytic_gradient_matches_finite_differences():
    """At random points, and at points just inside the terrain and a threat band."""
    cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100)
    obj = SmoothObjective(cost)
    rng = np.random.default_rng(0)
    for _ in range(4):
        w = cost.lb + rng.random(cost.dimension) * (cost.ub - cost.lb)
        assert _fd_check(obj, w) < 1e-5
    # A feasible path, then each waypoint lowered to just above / below its ground.
    w = plan(COMPLEX, seed=0, **PAPER).waypoints.copy()
    ground = COMPLEX.terrain_height(w[:, 0], w[:, 1])
    for dz in (0.3, 1.0, 2.5):
        low = w.copy()
        low[:, 2] = ground + dz
        P = cost.path(low.ravel())
        g = COMPLEX.terrain_height(P[:, 0], P[:, 1]) + COMPLEX.clearance + obj.terrain_margin
        assert np.any(g > P[:, 2])  # the terrain penalty is active
        assert _fd_check(obj, low.ravel()) < 1e-5
    # A waypoint moved into threat 0's band (R + D < d < R + D + S) and inside it.
    for d in (8.5, 10.0, 6.5):
        near = w.copy()
        near[2, :2] = [COMPLEX.threats_x[0] + d, COMPLEX.threats_y[0]]
        assert _fd_check(obj, near.ravel()) < 1e-5


def _ridge_between_samples():
    """Build a straight path whose samples clear a thin ridge that its segments cut."""
    start, goal = np.array([10.0, 50.0, 50.0]), np.array([90.0, 50.0, 50.0])
    line = (start + (goal - start) * (np.arange(1, 6) / 6)[:, None]).ravel()
    base = Scenario(
        hills_x=[0.0],
        hills_y=[0.0],
        hills_height=[0.0],
        hills_spread_x=[1.0],
        hills_spread_y=[1.0],
        start=start,
        goal=goal,
    )
    P = PathCost(base, start, goal, 5, 100).path(line)
    x_mid = (P[50, 0] + P[51, 0]) / 2  # between two samples
    sc = base.replace(
        hills_x=[x_mid],
        hills_y=[50.0],
        hills_height=[80.0],
        hills_spread_x=[0.25],
        hills_spread_y=[30.0],
    )
    return sc, line


@pytest.mark.parametrize('n, samples, dense', [(5, 100, 3), (5, 40, 2), (33, 3000, 3)])
def test_check_point_maps_equal_the_whole_product(n, samples, dense):
    """The refinement's check points, built in blocks, are the dense map A applied."""
    from grkoa_planner.path.trajectory import basis_matrix
    from grkoa_planner.planning.refine import _check_point_maps

    B = basis_matrix(n, samples)
    Bi, off = B[:, 1:-1], np.outer(B[:, 0], COMPLEX.start) + np.outer(B[:, -1], COMPLEX.goal)
    f = np.arange(1, dense) / dense
    A = np.zeros(((samples - 1) * (dense - 1), samples))
    r = np.arange(samples - 1)
    for j, fj in enumerate(f):
        A[r * (dense - 1) + j, r], A[r * (dense - 1) + j, r + 1] = 1.0 - fj, fj
    A = np.vstack([np.eye(samples)[1:-1], A])
    Bt, offt = _check_point_maps(Bi, off, dense)
    np.testing.assert_allclose(Bt, A @ Bi, rtol=0, atol=1e-15)
    np.testing.assert_allclose(offt, A @ off, rtol=1e-15)


def test_refined_path_that_cuts_a_hill_between_samples_is_rejected(monkeypatch):
    sc, line = _ridge_between_samples()
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    P = cost.path(line)
    assert np.all(P[:, 2] >= sc.terrain_height(P[:, 0], P[:, 1]) + sc.clearance)
    assert not check_path(sc, P).feasible  # ... but a segment cuts the ridge
    over = line.reshape(5, 3).copy()
    over[:, 2] = 120.0  # the unrefined path: over the ridge
    over = over.ravel()
    assert check_path(sc, cost.path(over)).feasible
    # A refinement that proposes the straight (shorter, cutting) path is not accepted.
    monkeypatch.setattr(pipeline, 'refine', lambda cost, x0, **kw: (line.copy(), 0.0, 1, False, 1))
    x, f, improved, n, stopped = pipeline.refine_candidates(cost, over, [over])
    assert not improved and not stopped
    assert np.array_equal(x, over) and f == pytest.approx(cost(over[None])[0])


def test_should_stop_ends_the_refinement_at_once():
    """A stop asked once the optimiser is done: the refinement evaluates nothing."""
    done = []
    r = plan(
        COMPLEX,
        seed=1,
        on_iteration=lambda k, best: done.append(k),
        should_stop=lambda: bool(done) and done[-1] >= 50,
        stall_iterations=0,  # all 50 iterations
    )
    assert r.stopped and r.refine_evaluations == 0 and not r.refined
    assert done == list(range(51))
    # Unstopped, on_iteration hears once more: after the refinement.
    seen = []
    r = plan(
        COMPLEX, seed=1, on_iteration=lambda k, best: seen.append((k, best)), stall_iterations=0
    )
    assert [k for k, _ in seen] == list(range(52)) and seen[-1][1] == r.cost


def test_the_stall_ends_the_run_only_without_progress_and_a_stop_comes_first():
    tol = pipeline.STALL_TOLERANCE
    st = pipeline.Stall(3, None)
    # 10, then 9 (progress), then 9 and two gains below the tolerance: the third ends it.
    steps = [10.0, 9.0, 9.0, 9.0 * (1 - tol / 2), 9.0 * (1 - tol / 2) ** 2]
    assert [st(k, b) for k, b in enumerate(steps)] == [False] * 4 + [True] and st.ended
    st = pipeline.Stall(2, None)  # a gain above the tolerance starts the count again
    steps = [10.0, 10.0, 10.0 * (1 - 2 * tol), 10.0 * (1 - 2 * tol), 9.0, 9.0, 9.0]
    assert [st(k, b) for k, b in enumerate(steps)] == [False] * 6 + [True]
    st = pipeline.Stall(1, None)  # no finite best yet: no progress to measure, no end
    assert [st(k, np.inf) for k in range(4)] == [False] * 4 and not st.ended
    st = pipeline.Stall(1, lambda k, best: k == 1)  # the callback's stop comes first
    assert st(0, 5.0) is False and st(1, 5.0) is True and not st.ended


def test_the_global_search_ends_at_its_stall_and_the_refinement_goes_on():
    seen = []
    r = plan(COMPLEX, seed=1, on_iteration=lambda k, best: seen.append((k, best)))
    K = r.history.size - 1
    h, tol = r.history, pipeline.STALL_TOLERANCE
    assert 5 <= K < 50 and not r.stopped and r.refined and r.refine_evaluations > 0
    # Its last five iterations did not lower the best by more than the tolerance.
    assert h[K] >= h[K - 5] - tol * h[K - 5]
    assert [k for k, _ in seen] == list(range(K + 2)) and seen[-1][1] == r.cost
    # Without the stall the same run goes on: the same random stream up to K.
    full = plan(COMPLEX, seed=1, stall_iterations=0)
    assert full.history.size == 51 and np.array_equal(full.history[: K + 1], h)
    assert full.evaluations == 30 * 51 and r.evaluations == 30 * (K + 1)
    # A stop asked during the global search is still a stop: no refinement.
    r = plan(COMPLEX, seed=1, should_stop=lambda: True)
    assert r.stopped and r.refine_evaluations == 0


def test_the_paper_mode_runs_every_iteration_whatever_the_stall():
    r = plan(COMPLEX, seed=1, iterations=30, stall_iterations=1, **PAPER)
    h, tol = r.history, pipeline.STALL_TOLERANCE
    assert h.size == 31 and not r.stopped
    # ... though it had iterations without progress, where a stall of 1 would have ended it.
    assert any(h[k] >= h[k - 1] - tol * h[k - 1] for k in range(1, 31))


def test_without_the_refinement_the_corridor_seeded_search_runs_every_iteration():
    # The pipeline's other mode without refinement (corridor seeding alone): no stall end.
    r = plan(COMPLEX, seed=1, iterations=12, stall_iterations=1, refine=False)
    h, tol = r.history, pipeline.STALL_TOLERANCE
    assert r.seeding == 'corridors' and h.size == 13 and not r.stopped
    # ... though its best did not move, where a stall of 1 would have ended it.
    assert any(h[k] >= h[k - 1] - tol * h[k - 1] for k in range(1, 13))


def test_boxed_in_start_falls_back_to_random_seeding():
    ring = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    sc = COMPLEX.replace(
        threats_x=20.0 + 6.0 * np.cos(ring),
        threats_y=20.0 + 6.0 * np.sin(ring),
        threats_radius=np.full(10, 2.5),
        start=(20.0, 20.0, 120.0),
    )
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    assert find_corridors(cost) == []
    r = plan(sc, seed=0, iterations=5)
    assert r.seeding == 'random' and r.corridors == 0 and 'random seeding' in r.notes


def test_corridors_are_distinct_and_turn_into_waypoints():
    cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100)
    cs = find_corridors(cost)
    assert len(cs) >= 3 and not cs[0].fill
    W = [corridor_waypoints(cost, c).reshape(5, 3) for c in cs]
    for i in range(len(W)):
        for j in range(i):
            assert np.abs(W[i] - W[j]).max() > 5.0
    for c in cs:
        assert np.allclose(c.points[0], COMPLEX.start) and np.allclose(c.points[-1], COMPLEX.goal)


def test_cli_switches_give_the_paper_or_the_pipeline(capsys):
    import json

    from grkoa_planner.apps.cli import plan_main

    assert plan_main(['--seed', '3', '--no-refine', '--seeding', 'random', '--json']) == 0
    paper = json.loads(capsys.readouterr().out)
    assert paper['seeding'] == 'random' and not paper['refined']
    assert paper['cost'] == plan(COMPLEX, seed=3, **PAPER).cost
    assert plan_main(['--seed', '3', '--json']) == 0
    ours = json.loads(capsys.readouterr().out)
    assert ours['seeding'] == 'corridors' and ours['cost'] == plan(COMPLEX, seed=3).cost


def test_more_waypoints_are_tried_after_the_refinement():
    five = plan(COMPLEX, seed=4)
    more = plan(COMPLEX, seed=4, more_waypoints=10)
    assert more.feasible and len(more.waypoints) in (5, 10)
    assert more.cost <= five.cost
    if len(more.waypoints) == 10:
        # The pipeline's own objective: the local terrain margin (planner.solve's
        # cost_factory), which the whole box's bound may find violated near a hill.
        cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 10, 100, local_margin=True)
        assert np.array_equal(cost.path(more.waypoints.ravel()), more.path)
        assert more.cost == pytest.approx(cost(more.waypoints.ravel()[None])[0])


@pytest.mark.parametrize('algorithm', ['koa', 'woa'])
def test_every_algorithm_runs_inside_the_pipeline(algorithm):
    paper = plan(COMPLEX, algorithm=algorithm, seed=0, **PAPER)
    ours = plan(COMPLEX, algorithm=algorithm, seed=0)
    assert ours.feasible and ours.seeding == 'corridors' and ours.algorithm == algorithm
    assert ours.cost <= paper.cost or not paper.feasible


def test_the_pipeline_sees_the_hill_threats():
    """Under threats.from_hills the corridors and the refinement avoid the hills' cylinders."""
    sc = Scenario.from_yaml(config_path('complex_forest_paper_threats.yaml'))
    assert sc.n_threats == 0 and sc.n_effective_threats == sc.n_hills
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    for c in find_corridors(cost):
        d = np.hypot(
            c.points[:, None, 0] - sc.effective_threats_x,
            c.points[:, None, 1] - sc.effective_threats_y,
        )
        assert np.all(d > sc.effective_threats_radius + sc.uav_diameter)
    r = plan(sc, seed=0)
    paper = plan(sc, seed=0, **PAPER)
    assert r.feasible and r.seeding == 'corridors' and r.length < paper.length


@pytest.mark.parametrize(
    'forest', ['benchmarks/forests/ridge_pass.yaml', 'config/complex_forest.yaml']
)
def test_terrain_following_layers_find_shorter_corridors_above_the_ground(forest):
    """Layers as heights above ground resolve the pass and the low ways the z slices miss."""
    sc = Scenario.from_yaml(os.path.join(ROOT, forest))
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    flat = find_corridors(cost, shortcut=False)  # the lattices' own paths
    follow = find_corridors(cost, follow_terrain=True, shortcut=False)
    assert follow and follow[0].length < 0.99 * flat[0].length
    for c in follow:
        P = c.points
        assert np.all(P[:, 2] >= sc.terrain_height(P[:, 0], P[:, 1]) + sc.clearance)
        d = np.hypot(
            P[:, None, 0] - sc.effective_threats_x, P[:, None, 1] - sc.effective_threats_y
        )
        assert np.all(d > sc.effective_threats_radius + sc.uav_diameter)


def _flat_world(**threats):
    """Return a 100 x 100 x 60 box over flat ground, start and goal low on either side."""
    return Scenario.from_dict(
        {
            'bounds.min': [0.0, 0.0, 0.0],
            'bounds.max': [100.0, 100.0, 60.0],
            'terrain.hills.x': [50.0],
            'terrain.hills.y': [50.0],
            'terrain.hills.height': [0.0],
            'terrain.hills.spread_x': [10.0],
            'terrain.hills.spread_y': [10.0],
            'uav.diameter': 1.0,
            'uav.safety_margin': 5.0,
            'uav.clearance': 2.0,
            'start': [10.0, 50.0, 10.0],
            'goal': [90.0, 50.0, 10.0],
            **threats,
        }
    )


def _classes(scenario, corridors):
    """Tell for each pair of corridors whether one deforms into the other."""
    from grkoa_planner.planning.corridors import _FreeSpace

    free = _FreeSpace(scenario, 1.0)
    return {
        (i, j): free.deformable(a.points, b.points, 2.0)
        for i, a in enumerate(corridors)
        for j, b in enumerate(corridors)
        if i < j
    }


def test_paths_either_side_of_a_threat_do_not_deform_into_each_other():
    """The deformation test (equal fractions, straight segments): sides of a cylinder."""
    from grkoa_planner.planning.corridors import _FreeSpace

    sc = _flat_world(**{'threats.x': [50.0], 'threats.y': [50.0], 'threats.radius': [8.0]})
    free = _FreeSpace(sc, 1.0)
    left = np.array([[10.0, 50.0, 10.0], [50.0, 65.0, 10.0], [90.0, 50.0, 10.0]])
    left2 = np.array([[10.0, 50.0, 10.0], [50.0, 75.0, 12.0], [90.0, 50.0, 10.0]])
    right = left * [1.0, -1.0, 1.0] + [0.0, 100.0, 0.0]
    assert free.deformable(left, left2, 1.0)
    assert not free.deformable(left, right, 1.0)
    # Over a ridge and around its end are two; two ways up the same slope are one.
    ys = np.arange(20.0, 81.0, 5.0)
    ridge = _flat_world().replace(
        hills_x=np.full(ys.size, 50.0),
        hills_y=ys,
        hills_height=np.full(ys.size, 20.0),
        hills_spread_x=np.full(ys.size, 6.0),
        hills_spread_y=np.full(ys.size, 6.0),
    )
    free = _FreeSpace(ridge, 5.0)
    over = np.array([[10.0, 50.0, 10.0], [50.0, 50.0, 55.0], [90.0, 50.0, 10.0]])
    over2 = np.array([[10.0, 50.0, 10.0], [50.0, 47.0, 57.0], [90.0, 50.0, 10.0]])
    around = np.array([[10.0, 50.0, 10.0], [50.0, 95.0, 10.0], [90.0, 50.0, 10.0]])
    assert free.deformable(over, over2, 1.0)
    assert not free.deformable(over, around, 1.0)


def test_corridors_take_every_gap_of_a_threat_wall():
    """A wall of threats with two gaps: a corridor through each, and one per class."""
    ys = [y for y in np.arange(4.0, 100.0, 8.0) if not 28 < y < 40 and not 60 < y < 72]
    sc = _flat_world(
        **{'threats.x': [50.0] * len(ys), 'threats.y': ys, 'threats.radius': [4.0] * len(ys)}
    )
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    cs = find_corridors(cost)
    crossing = []
    for c in cs:
        P = c.points
        k = np.flatnonzero(np.diff(np.sign(P[:, 0] - 50.0)))[0]
        t = (50.0 - P[k, 0]) / (P[k + 1, 0] - P[k, 0])
        crossing.append(P[k, 1] + t * (P[k + 1, 1] - P[k, 1]))
    assert any(28 < y < 40 for y in crossing) and any(60 < y < 72 for y in crossing)
    distinct = [c for c in cs if not c.fill]
    assert len(distinct) >= 2
    assert not any(_classes(sc, distinct).values())
    for c in cs:  # pulled taut, still clear of every threat
        check = check_path(
            sc, np.vstack([np.linspace(a, b, 20) for a, b in zip(c.points[:-1], c.points[1:])])
        )
        assert not check.threat_hits


def test_taut_corridors_keep_their_class_and_are_shorter():
    sc = Scenario.from_yaml(os.path.join(ROOT, 'benchmarks', 'forests', 'narrow_gap.yaml'))
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    from grkoa_planner.planning.corridors import _FreeSpace

    free = _FreeSpace(sc, (sc.bounds_max[2] - sc.bounds_min[2]) / 13.0)
    raw = find_corridors(cost, shortcut=False)
    taut = find_corridors(cost)
    assert len(taut) >= 2
    for t in taut:  # each taut corridor is one of the lattice's, pulled straight
        assert any(
            free.deformable(t.points, r.points, 3.6) and t.length <= r.length + 1e-9 for r in raw
        )
    # The way through the gap and the way around the wall both survive the pulling.
    assert min(t.length for t in taut) < 120.0 < max(t.length for t in taut)


def test_waypoints_placed_at_the_bends_follow_a_sharp_turn_closer():
    """An L-shaped corridor: the fit tied to its bend passes nearer the corner."""
    from grkoa_planner.planning.corridors import bend_anchors, Corridor, greville

    sc = _flat_world()
    cost = PathCost(sc, (10.0, 10.0, 10.0), (90.0, 90.0, 10.0), 5, 100)
    corner = np.array([80.0, 15.0, 10.0])
    P = np.array(
        [[10.0, 10.0, 10.0], [45.0, 12.5, 10.0], corner, [85.0, 50.0, 10.0], [90.0, 90.0, 10.0]]
    )
    c = Corridor(points=P, length=float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()))
    u, s = bend_anchors(P, 5, 3.7)
    assert u[0] == 0.0 and u[-1] == 1.0 and np.all(np.diff(u) > 0) and np.all(np.diff(s) > 0)
    assert set(u[1:-1]) <= set(greville(5)[1:-1])
    near = {}
    for bends in (False, True):
        w = corridor_waypoints(cost, c, bends=bends)
        near[bends] = np.linalg.norm(cost.path(w) - corner, axis=1).min()
    assert near[True] < near[False]


def _hill_world():
    """Return the flat world's box with one tall hill between start and goal."""
    sc = _flat_world()
    return Scenario.from_dict(
        {
            'bounds.min': [0.0, 0.0, 0.0],
            'bounds.max': [100.0, 100.0, 80.0],
            'terrain.hills.x': [50.0],
            'terrain.hills.y': [50.0],
            'terrain.hills.height': [40.0],
            'terrain.hills.spread_x': [10.0],
            'terrain.hills.spread_y': [10.0],
            'uav.diameter': sc.uav_diameter,
            'uav.safety_margin': sc.safety_margin,
            'uav.clearance': sc.clearance,
            'start': [10.0, 50.0, 10.0],
            'goal': [90.0, 50.0, 10.0],
        }
    )


def test_a_fit_that_cuts_into_the_hill_is_pushed_clear():
    """Over a hill's top: the spline cuts the corridor's crest; the repaired fit does not."""
    from grkoa_planner.planning.corridors import Corridor

    sc = _hill_world()
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    top = 40.0 + sc.clearance + 1.0
    P = np.array([sc.start, [50.0, 50.0, top], sc.goal])
    c = Corridor(points=P, length=float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()))
    for bends in (False, True):
        plain = corridor_waypoints(cost, c, bends=bends, repair=False)
        fixed = corridor_waypoints(cost, c, bends=bends)
        t = cost.terms(np.stack([plain, fixed]))
        assert t.violations[0] > 0 and t.violations[1] == 0
        assert t.cost[1] < t.cost[0]
        assert check_path(sc, cost.path(fixed), report=False).feasible


def test_a_fit_that_is_clear_is_not_moved():
    from grkoa_planner.planning.corridors import Corridor

    sc = _flat_world()
    cost = PathCost(sc, sc.start, sc.goal, 5, 100)
    P = np.array([sc.start, [50.0, 60.0, 15.0], sc.goal])
    c = Corridor(points=P, length=float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()))
    np.testing.assert_array_equal(
        corridor_waypoints(cost, c), corridor_waypoints(cost, c, repair=False)
    )


def test_the_pulling_does_not_cut_through_a_threat_band():
    """A detour just outside a threat's band stays; without the band it is cut short."""
    from grkoa_planner.planning.corridors import _FreeSpace

    sc0 = _flat_world()
    reach = 5.0 + sc0.uav_diameter
    sc = _flat_world(
        **{'threats.x': [50.0], 'threats.y': [50.0 - reach - 2.0], 'threats.radius': [5.0]}
    )
    P = np.array([[10.0, 50.0, 10.0], [50.0, 54.0, 10.0], [90.0, 50.0, 10.0]])
    with_band = _FreeSpace(sc, -1.0, 0.3, 1.0, band_weight=1.0)
    without = _FreeSpace(sc, -1.0, 0.3, 1.0)
    assert len(with_band.shortcut(P, 1.0)) == 3  # through the band costs more
    assert len(without.shortcut(P, 1.0)) == 2  # free: the core is 2 m away


def _flat_line_past_a_threat(threat_y: float, **cost_options):
    """
    Return a cost on flat ground with one threat at (50, threat_y), and its straight line.

    The line runs from (10, 50, 50) to (90, 50, 50): its 5 waypoints, evenly spaced.
    """
    start, goal = np.array([10.0, 50.0, 50.0]), np.array([90.0, 50.0, 50.0])
    sc = Scenario(
        hills_x=[0.0],
        hills_y=[0.0],
        hills_height=[0.0],
        hills_spread_x=[1.0],
        hills_spread_y=[1.0],
        threats_x=[50.0],
        threats_y=[threat_y],
        threats_radius=[2.0],
        start=start,
        goal=goal,
    )
    cost = PathCost(sc, start, goal, 5, 100, **cost_options)
    return cost, (start + (goal - start) * (np.arange(1, 6) / 6)[:, None]).ravel()


def test_the_polish_takes_the_path_to_the_band_edge(monkeypatch):
    """Refined past a threat, the polished path keeps less of the band and costs less."""
    # The straight line runs 5 m from the threat's axis: in its band.
    cost, line = _flat_line_past_a_threat(55.0, local_margin=True)
    out = {}
    for eps in (None, pipeline.POLISH_EPS):
        monkeypatch.setattr(pipeline, 'POLISH_EPS', eps)
        x, f, _, stopped, _ = pipeline._refine_one(cost, line, None)
        assert x is not None and not stopped
        assert pipeline.verdict(cost, x) == (pytest.approx(f), True)
        out[eps] = f, float(cost.terms(x[None]).threat[0])
    (f0, t0), (f1, t1) = out[None], out[pipeline.POLISH_EPS]
    assert t0 > 0.05 and t1 < 0.2 * t0
    assert f1 < f0 - 0.03


def test_a_stop_during_the_polish_keeps_the_accepted_point(monkeypatch):
    """``_refine_one`` (more_waypoints' refinement) stopped in the polish: the point stays."""
    cost, line = _flat_line_past_a_threat(55.0, local_margin=True)
    polished = []
    real = pipeline._polish

    def polish(*args):  # the stop comes once the polish has begun
        polished.append(True)
        return real(*args)

    monkeypatch.setattr(pipeline, '_polish', polish)
    x, f, _, stopped, _ = pipeline._refine_one(cost, line, lambda: bool(polished))
    assert polished and stopped
    assert x is not None and pipeline.verdict(cost, x) == (pytest.approx(f), True)


def test_a_later_corridor_whose_start_costs_less_is_kept():
    """
    On a dense threat field the lattice's fifth class is the cheap route: it is kept.

    threat_field-00 of benchmarks/worlds.py: the reference (an independent DE) goes east
    round the threats at x = 103-116; of the lattice's classes that route is the fifth,
    and its start costs less than the dearest of the first four. Without the extra
    corridors the plan is 6 % over the reference, with them within 3 %.
    """
    from benchmarks import quality, references, worlds

    spec = {'name': 'threat_field-00', 'family': 'threat_field', 'index': 0, 'seed': 0}
    _, cost = references.make_cost(spec)
    init, n_corr, more = pipeline.corridor_seeds(cost, 30, 0)
    assert n_corr > pipeline.CORRIDORS
    east = [w for w in init[:n_corr] if w.reshape(-1, 3)[:, 0].max() > 105.0]
    assert east, 'no start goes east of the threats'
    sc = worlds.scenario(spec)
    ref = quality.load_references()['threat_field-00']['cost']
    r = plan(sc, seed=0, waypoints=5, samples=100)
    assert r.feasible and r.cost < 1.03 * ref


def test_the_finalists_are_distinct_routes(monkeypatch):
    """Of two screened starts on one route, only the cheaper is refined in full."""
    cost, line = _flat_line_past_a_threat(90.0)
    a = line + np.tile([0.0, 20.0, 0.0], 5)  # north of the line
    b = a + 0.01  # a's route: screened a little dearer
    c = line - np.tile([0.0, 20.0, 0.0], 5)  # south: another route, dearer still
    screened = {0: 1.0, 1: 1.01, 2: 1.05}
    starts = [a, b, c]

    def fake_refine(cost, x0, **kwargs):
        i = next(i for i, s in enumerate(starts) if np.array_equal(s, x0))
        return x0, screened[i], None, False, 1

    full = []

    def fake_refine_one(cost, x0, should_stop, polish=True):
        full.append(next(i for i, s in enumerate(starts) if np.array_equal(s, x0)))
        return None, np.inf, 1, False, {}

    monkeypatch.setattr(pipeline, 'refine', fake_refine)
    monkeypatch.setattr(pipeline, '_refine_one', fake_refine_one)
    monkeypatch.setattr(pipeline, 'FINALISTS', 2)
    pipeline.refine_candidates(cost, line, starts)
    assert full == [0, 2]
    monkeypatch.setattr(pipeline, 'FINALIST_SEPARATION', -1.0)  # no test: a and b
    full.clear()
    pipeline.refine_candidates(cost, line, starts)
    assert full == [0, 1]


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
@pytest.mark.parametrize('options', [{}, {'power': 3}, {'samples': 40}, {'strict': True}])
def test_the_compiled_objective_agrees_with_the_numpy_one(options):
    # Same formulas, other order of the sums: equal to rounding, on forests with and
    # without threats and a ceiling, at random points and at the paper's plan.
    forests = [COMPLEX, Scenario.from_yaml(config_path('simple_forest.yaml'))]
    forests.append(
        Scenario.from_yaml(os.path.join(ROOT, 'benchmarks', 'forests', 'dense_threats.yaml'))
    )
    forests.append(COMPLEX.replace(max_height_agl=160.0))
    rng = np.random.default_rng(3)
    for sc in forests:
        cost = PathCost(sc, sc.start, sc.goal, 5, 100)
        ours = SmoothObjective(cost, compiled=False, **options)
        compiled = SmoothObjective(cost, compiled=True, **options)
        assert ours._kernel is None and compiled._kernel is not None
        points = [cost.lb + rng.random(cost.dimension) * (cost.ub - cost.lb) for _ in range(10)]
        points.append(plan(sc, seed=0, **PAPER).waypoints.ravel())
        for w in points:
            f, g = ours.value_and_grad(w)
            fc, gc = compiled.value_and_grad(w)
            assert abs(fc - f) <= 1e-10 * max(abs(f), 1.0), (f, fc)
            assert np.abs(gc - g).max() <= 1e-9 * max(np.abs(g).max(), 1.0)


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
def test_the_compiled_objective_passes_the_finite_difference_check():
    cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100)
    obj = SmoothObjective(cost, compiled=True)
    w = plan(COMPLEX, seed=0, **PAPER).waypoints.copy()
    for d in (8.5, 10.0, 6.5):  # waypoint 2 in threat 0's band, and inside it
        near = w.copy()
        near[2, :2] = [COMPLEX.threats_x[0] + d, COMPLEX.threats_y[0]]
        assert _fd_check(obj, near.ravel()) < 1e-5
    ground = COMPLEX.terrain_height(w[:, 0], w[:, 1])
    low = w.copy()
    low[:, 2] = ground + 1.0  # the terrain penalty active
    assert _fd_check(obj, low.ravel()) < 1e-5


def _cost_worlds():
    """Forests for the compiled cost: threats, none, many, a ceiling, hill threats, km-size."""
    from benchmarks import worlds

    out = [COMPLEX, Scenario.from_yaml(config_path('simple_forest.yaml'))]
    out.append(
        Scenario.from_yaml(os.path.join(ROOT, 'benchmarks', 'forests', 'dense_threats.yaml'))
    )
    out.append(COMPLEX.replace(max_height_agl=160.0))
    out.append(Scenario.from_yaml(config_path('complex_forest_paper_threats.yaml')))
    out.append(worlds.scenario({'family': 'mixed_scale', 'index': 3}))
    out.append(worlds.scenario({'family': 'ridge', 'index': 2}))
    return out


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
@pytest.mark.parametrize('spacing', [None, 0.3])
def test_the_compiled_cost_agrees_with_the_numpy_one(spacing):
    # The pipeline's PathCost.terms (local margins) compiled: the same counts of
    # violations, the same sums to rounding, on rows inside the box and leaving it, near
    # a plan (the terrain's margins and check points busy) and at random.
    rng = np.random.default_rng(11)
    options = {} if spacing is None else {'check_spacing': spacing}
    for sc in _cost_worlds():
        numpy_cost = PathCost(sc, sc.start, sc.goal, 5, 100, local_margin=True, **options)
        compiled = PathCost(
            sc,
            sc.start,
            sc.goal,
            5,
            100,
            local_margin=True,
            compiled=kernels.path_terms,
            **options,
        )
        span = numpy_cost.ub - numpy_cost.lb
        w = plan(sc, seed=0, **PAPER).waypoints.ravel()
        X = np.concatenate(
            [
                numpy_cost.lb + rng.random((40, w.size)) * span,
                w + rng.normal(0.0, 0.02, (40, w.size)) * span,
                numpy_cost.lb - 0.05 * span + rng.random((10, w.size)) * 1.1 * span,
                w[None],
            ]
        )
        a, b = numpy_cost.terms(X), compiled.terms(X)
        assert compiled._compiled is not None and numpy_cost._compiled is None
        assert np.array_equal(a.violations, b.violations), (sc.bounds_max, spacing)
        assert (a.violations > 0).any() and (a.violations == 0).any()
        for name in ('length', 'threat', 'penalty', 'cost'):
            u, v = getattr(a, name), getattr(b, name)
            assert np.allclose(v, u, rtol=1e-10, atol=1e-9), (name, np.abs(u - v).max())
    # A row that is not a number costs no number, as in numpy; it neither crashes nor loops.
    bad = np.vstack([w, w])
    bad[1, 4] = np.nan
    with np.errstate(invalid='ignore'):
        plain = numpy_cost(bad)
    assert np.isnan(plain[1]) and np.isnan(compiled(bad)[1])
    assert compiled(bad)[0] == pytest.approx(plain[0], rel=1e-10)


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
def test_the_compiled_lattice_has_numpys_edges_bit_for_bit(monkeypatch):
    from grkoa_planner.planning.corridors import _lattice

    for sc in _cost_worlds():
        cost = PathCost(sc, sc.start, sc.goal, 5, 100, local_margin=True)
        fast = _lattice(cost, 28, 14, 1.0, 0.3, True)
        assert kernels.compiled_graph() is not None
        with monkeypatch.context() as m:
            m.setattr(kernels, 'compiled_graph', lambda: None)
            slow = _lattice(cost, 28, 14, 1.0, 0.3, True)
        assert fast.graph.nnz > 10_000
        for part in ('indptr', 'indices', 'data'):  # the same edges, in the same order
            assert np.array_equal(getattr(fast.graph, part), getattr(slow.graph, part))
        assert np.array_equal(fast.coords, slow.coords)


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
def test_the_compiled_corridor_tests_and_fits_agree_with_numpy(monkeypatch):
    # The deformation tests' segments and the fits' repair, compiled: the same verdicts and
    # costs to rounding on random segments, and the same fits, corridor by corridor.
    from grkoa_planner.planning.corridors import _FreeSpace

    rng = np.random.default_rng(5)
    for sc in _cost_worlds():
        lo, hi = sc.bounds_min, sc.bounds_max
        A = lo + rng.random((300, 3)) * (hi - lo)
        B = A + rng.normal(0.0, 0.2, (300, 3)) * (hi - lo)
        for room in (_FreeSpace(sc, 5.0), _FreeSpace(sc, -1.0, 0.3, 1.0, 0.4)):
            assert room._kernel is not None
            ok, c = room.costs(A, B, 2.0)
            ok_free, none = room._segments(A, B, 2.0, False)
            room._kernel = None
            ok_np, c_np = room.costs(A, B, 2.0)
            assert np.array_equal(ok, ok_np) and np.array_equal(ok_free, ok_np) and none is None
            assert ok.any() and not ok.all()
            np.testing.assert_allclose(c, c_np, rtol=1e-12)
        cost = PathCost(sc, sc.start, sc.goal, 5, 100, local_margin=True)
        corridors = find_corridors(cost, **pipeline.CORRIDOR_OPTIONS)
        fast = [corridor_waypoints(cost, c, bends=b) for c in corridors for b in (False, True)]
        with monkeypatch.context() as m:
            m.setattr(kernels, 'compiled_repair', lambda: None)
            slow = [corridor_waypoints(cost, c, bends=b) for c in corridors for b in (False, True)]
        assert corridors and len(fast) == len(slow)
        np.testing.assert_allclose(np.array(fast), np.array(slow), rtol=0, atol=1e-9)


@pytest.mark.skipif(
    not kernels.AVAILABLE, reason='numba is not installed (pip install numba), or GRKOA_NUMBA=0'
)
def test_the_compiled_cover_is_scipys_maximum_filter(monkeypatch):
    from grkoa_planner.planning.corridors import _cover

    rng = np.random.default_rng(2)
    shape = (28, 24, 14)
    n = int(np.prod(shape))
    fast, slow = np.zeros(shape, dtype=bool), np.zeros(shape, dtype=bool)
    for size in (1, 5, 30, 0):
        path = [n] + list(rng.integers(0, n, size)) + [n + 1]  # the start, nodes, the goal
        _cover(fast, path, n)
        with monkeypatch.context() as m:
            m.setattr(kernels, 'compiled_cover', lambda: None)  # scipy's maximum_filter
            _cover(slow, path, n)
        assert np.array_equal(fast, slow) and fast.any() and not fast.all()


def test_the_paper_modes_cost_is_never_compiled():
    from grkoa_planner.planning.planner import build_problem, resolve_settings

    paper = build_problem(COMPLEX, settings=resolve_settings(COMPLEX, **PAPER)).cost
    paper(paper.lb[None])
    assert paper._compile is None and paper._compiled is None
    default = build_problem(COMPLEX, settings=resolve_settings(COMPLEX)).cost
    assert default._compile is kernels.path_terms
    default(default.lb[None])
    assert (default._compiled is not None) == kernels.AVAILABLE


def test_a_numba_that_fails_leaves_the_numpy_objective_with_a_warning(monkeypatch):
    numba = pytest.importorskip('numba')

    def broken(*args):
        raise RuntimeError('no LLVM here')

    monkeypatch.setattr(kernels, 'AVAILABLE', True)
    monkeypatch.setattr(kernels, '_kernel', None)
    monkeypatch.setattr(numba, 'njit', lambda **options: lambda f: broken)
    cost = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100)
    with pytest.warns(UserWarning, match=r'not used \(numpy instead\): no LLVM here'):
        obj = SmoothObjective(cost)
    assert obj._kernel is None
    w = plan(COMPLEX, seed=0, **PAPER).waypoints.ravel()
    assert np.isfinite(obj.value_and_grad(w)[0])
    # The pipeline's cost too: its numpy terms, the same as a cost never compiled.
    pipeline_cost = PathCost(
        COMPLEX,
        COMPLEX.start,
        COMPLEX.goal,
        5,
        100,
        local_margin=True,
        compiled=kernels.path_terms,
    )
    plain = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, 5, 100, local_margin=True)
    assert np.array_equal(pipeline_cost(w[None]), plain(w[None]))
    assert pipeline_cost._compiled is None
    # And the corridor search its numpy lattice, deformation tests and fit repairs.
    assert kernels.compiled_graph() is None and kernels.compiled_segments() is None
    assert kernels.compiled_repair() is None and kernels.compiled_cover() is None
    assert find_corridors(plain)
