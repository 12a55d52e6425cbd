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

"""Cost: length, threat band, violations; and the exact verdict of check_path."""

from grkoa_planner.path.cost import check_path, PathCost, segment_axis_distance
from grkoa_planner.resources import config_path
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest

COMPLEX = Scenario.from_yaml(config_path('complex_forest.yaml'))
SIMPLE = Scenario.from_yaml(config_path('simple_forest.yaml'))


def flat_world(**kw):
    """Return a 100 x 100 x 100 box with one low, wide hill and one threat at (50, 50)."""
    base = {
        'hills_x': [20.0],
        'hills_y': [80.0],
        'hills_height': [30.0],
        'hills_spread_x': [10.0],
        'hills_spread_y': [10.0],
        'threats_x': [50.0],
        'threats_y': [50.0],
        'threats_radius': [5.0],
        'bounds_max': (100.0, 100.0, 100.0),
        'uav_diameter': 1.0,
        'safety_margin': 4.0,
        'clearance': 2.0,
        'start': (5.0, 50.0, 40.0),
        'goal': (95.0, 50.0, 40.0),
    }
    base.update(kw)
    return Scenario(**base)


def straight(start, goal, n):
    return np.linspace(start, goal, n + 2)[1:-1].reshape(1, -1)


def test_clear_straight_path_in_simple_forest_is_feasible_and_costs_its_length():
    c = PathCost(SIMPLE, SIMPLE.start, SIMPLE.goal)
    t = c.terms(straight(SIMPLE.start, SIMPLE.goal, 5))
    assert t.length[0] == pytest.approx(152.6335, abs=1e-3)
    assert t.violations[0] == 0 and t.threat[0] == 0.0
    assert t.cost[0] == pytest.approx(t.length[0])
    assert check_path(SIMPLE, c.path(straight(SIMPLE.start, SIMPLE.goal, 5)[0])).feasible


def test_straight_line_in_complex_forest_hits_terrain_where_expected():
    c = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal)
    x = straight(COMPLEX.start, COMPLEX.goal, 5)
    t = c.terms(x)
    assert t.violations[0] > 0 and t.penalty[0] >= 1e3 * t.violations[0]
    check = check_path(COMPLEX, c.path(x[0]))
    assert not check.feasible
    # It dives into the ridge of hills 3-4 (centres (38,40) and (52,52)), not elsewhere.
    pts = check.terrain_points
    assert len(pts) > 0
    assert pts[:, 0].min() > 25.0 and pts[:, 0].max() < 80.0
    assert np.all(
        COMPLEX.terrain_height(pts[:, 0], pts[:, 1]) + COMPLEX.clearance > pts[:, 2] - 0.1
    )


def test_path_through_a_threat_is_a_violation_at_that_threat():
    s = flat_world()
    c = PathCost(s, s.start, s.goal, n_waypoints=3)
    x = straight(s.start, s.goal, 3)  # y = 50: straight through the threat axis
    t = c.terms(x)
    assert t.violations[0] > 0
    check = check_path(s, c.path(x[0]))
    assert not check.feasible and check.threat_hits
    assert {k for _, k in check.threat_hits} == {0}
    assert check.min_threat_distance == pytest.approx(0.0, abs=1e-9)
    assert len(check.terrain_points) == 0


def test_threat_band_cost_is_the_integral_of_phung_cost():
    # A polyline parallel to the x axis at y = 50 + 8: distance 8 from the axis, inside
    # the band (R + D = 6, R + D + S = 10), so T = (10 - 8) * (length within the band).
    lifted = flat_world(start=(5.0, 58.0, 40.0), goal=(95.0, 58.0, 40.0))
    c = PathCost(lifted, lifted.start, lifted.goal, n_waypoints=3, samples=2001)
    t = c.terms(straight(lifted.start, lifted.goal, 3))
    # Along the line, d(x) = sqrt((x-50)^2 + 64); T_k = 10 - d for d < 10, i.e. |x-50| < 6.
    xs = np.linspace(44, 56, 200001)
    expected = (
        np.trapz(10 - np.sqrt((xs - 50) ** 2 + 64), xs)
        if hasattr(np, 'trapz')
        else np.trapezoid(10 - np.sqrt((xs - 50) ** 2 + 64), xs)
    )
    # Each segment is charged at its nearest point, so the sum over-estimates the integral,
    # by at most (segment length / 2) x (total variation of T_k = 4): here ~0.07 of 15.6.
    assert expected <= t.threat[0] <= expected + 0.1
    assert t.violations[0] == 0
    assert t.cost[0] == pytest.approx(t.length[0] + t.threat[0])


def test_segment_that_dips_into_a_hill_between_samples_is_infeasible():
    # A narrow, tall hill; a two-point polyline whose end points clear it easily but whose
    # straight segment passes through its peak.
    s = Scenario(
        hills_x=[50.0],
        hills_y=[50.0],
        hills_height=[60.0],
        hills_spread_x=[3.0],
        hills_spread_y=[3.0],
        bounds_max=(100.0, 100.0, 100.0),
        start=(40.0, 50.0, 30.0),
        goal=(60.0, 50.0, 30.0),
    )
    path = np.array([s.start, s.goal])
    ends = s.terrain_height(path[:, 0], path[:, 1])
    assert np.all(path[:, 2] > ends + s.clearance)  # both samples are clear
    check = check_path(s, path)
    assert not check.feasible
    assert np.all(np.abs(check.terrain_points[:, 0] - 50.0) < 3.0)
    # The cost sees it too: it checks points along the segment, not only its ends.
    c = PathCost(s, s.start, s.goal, n_waypoints=1, samples=2)
    assert c.terms(np.array([[50.0, 50.0, 30.0]])).violations[0] > 0


def test_margin_makes_the_segment_check_exact_near_a_grazing_point():
    # A segment that clears the terrain by 1 mm at its lowest point passes; one that misses
    # by 1 mm fails, however far apart its end points are.
    s = Scenario(
        hills_x=[50.0],
        hills_y=[50.0],
        hills_height=[60.0],
        hills_spread_x=[10.0],
        hills_spread_y=[10.0],
        bounds_max=(100.0, 100.0, 100.0),
        clearance=0.0,
        start=(10.0, 50.0, 70.0),
        goal=(90.0, 50.0, 70.0),
    )
    ok = np.array([[0.0, 50.0, 60.5], [100.0, 50.0, 60.5]])
    bad = np.array([[0.0, 50.0, 59.95], [100.0, 50.0, 59.95]])
    assert check_path(s, ok).feasible
    assert not check_path(s, bad).feasible


def test_out_of_bounds_waypoint_is_a_violation():
    s = flat_world()
    c = PathCost(s, s.start, s.goal, n_waypoints=3)
    x = np.array([[30.0, 20.0, 40.0, 50.0, 20.0, 400.0, 70.0, 20.0, 40.0]])
    assert c.terms(x).violations[0] > 0
    assert check_path(s, c.path(x[0])).out_of_bounds


def test_vectorised_cost_equals_row_by_row():
    c = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal)
    X = np.random.default_rng(7).uniform(c.lb, c.ub, (30, 15))
    full = c(X)
    rows = np.array([c(X[[i]])[0] for i in range(30)])
    np.testing.assert_allclose(full, rows, rtol=1e-12)
    assert full.shape == (30,) and np.all(np.isfinite(full))


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(2)
    A, B = rng.uniform(0, 10, (50, 2)), rng.uniform(0, 10, (50, 2))
    C = rng.uniform(0, 10, (3, 2))
    d = segment_axis_distance(A, B, C)  # (3, 50)
    t = np.linspace(0, 1, 20001)
    for k in range(3):
        for i in range(50):
            pts = A[i] + t[:, None] * (B[i] - A[i])
            assert d[k, i] == pytest.approx(np.hypot(*(pts - C[k]).T).min(), abs=1e-3)


def brute_threat_terms(c, X):
    """Threat exposure, hits and depth from every segment and threat, no prefilter."""
    s = c.scenario
    P = c.paths(X)  # (N, M, 3)
    C = np.stack([s.threats_x, s.threats_y], axis=-1)
    reach = s.threats_radius + s.uav_diameter
    out = []
    for path in P:
        d = segment_axis_distance(path[:-1, :2], path[1:, :2], C)  # (Kt, M-1)
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
        band = np.clip(reach[:, None] + s.safety_margin - d, 0.0, s.safety_margin)
        inside = reach[:, None] - d
        out.append(((band * seg).sum(), (inside >= 0).sum(), ((inside + 1) * (inside >= 0)).sum()))
    return np.array(out).T


@pytest.mark.parametrize('samples', [2, 3, 11, 12, 100, 101])
def test_prefiltered_threat_term_equals_every_segment_checked(samples):
    # The threat term looks only at segment groups whose bounding box is within the band;
    # it must give what checking every segment against every threat gives, for any M
    # (a short last group included), on candidates that pass near, by and through threats.
    s = flat_world(
        threats_x=COMPLEX.threats_x,
        threats_y=COMPLEX.threats_y,
        threats_radius=COMPLEX.threats_radius,
        start=(10.0, 10.0, 60.0),
        goal=(94.0, 89.0, 60.0),
    )  # the terrain never in the way
    c = PathCost(s, s.start, s.goal, samples=samples)
    rng = np.random.default_rng(samples)
    W = rng.uniform(c.lb, c.ub, (40, 15)).reshape(40, 5, 3)
    W[:, :, 2] = rng.uniform(50.0, 90.0, (40, 5))
    k = rng.integers(s.n_threats, size=(40, 5))
    W[20:, :, 0] = s.threats_x[k[20:]] + rng.normal(0, 8, (20, 5))
    W[20:, :, 1] = s.threats_y[k[20:]] + rng.normal(0, 8, (20, 5))
    X = np.clip(W.reshape(40, 15), c.lb, c.ub)
    terms = c.terms(X)
    threat, hits, depth = brute_threat_terms(c, X)
    assert hits.sum() > 0 and (threat > 0).sum() > 20  # the case is exercised
    np.testing.assert_allclose(terms.threat, threat, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(terms.violations, hits)  # only threats violated
    np.testing.assert_allclose(terms.penalty, c.penalty_weight * depth, rtol=1e-12)


def test_terrain_in_blocks_equals_the_scenario_formula():
    # PathCost evaluates the terrain as a matrix product in blocks of TERRAIN_CHUNK points;
    # it must equal Scenario.terrain_height's direct formula on a batch larger than a block.
    c = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal)
    XY = np.random.default_rng(4).uniform(0, 100, (2, 30, 100))
    np.testing.assert_allclose(
        c._terrain(XY), COMPLEX.terrain_height(XY[0], XY[1]), rtol=1e-12, atol=1e-10
    )


def narrow_hill(spread=0.05):
    """Return the simple forest's box with one narrow hill: segments near it are split."""
    return Scenario(
        hills_x=[50.0],
        hills_y=[50.0],
        hills_height=[60.0],
        hills_spread_x=[spread],
        hills_spread_y=[spread],
        bounds_max=SIMPLE.bounds_max,
        start=SIMPLE.start,
        goal=SIMPLE.goal,
    )


def test_check_points_in_groups_of_rows_give_the_same_terms(monkeypatch):
    # Many check points are evaluated in groups of rows (PathCost._terrain_terms); the
    # terms must not depend on the grouping.
    from grkoa_planner.path import cost as cost_module

    sc = narrow_hill(spread=3.0)
    c = PathCost(sc, sc.start, sc.goal, check_spacing=0.05)
    X = np.random.default_rng(2).uniform(c.lb, c.ub, (12, c.dimension))
    whole = c.terms(X)
    calls = []
    terrain = type(sc.terrain)

    def counted(self, heights, Q, *args, **kw):
        calls.append(Q.shape[1])  # rows in this call
        return deficits(self, heights, Q, *args, **kw)

    deficits = terrain.cost_deficits
    monkeypatch.setattr(terrain, 'cost_deficits', counted)
    monkeypatch.setattr(cost_module, 'CHECK_POINTS', 20000)  # two or three rows a group
    grouped = c.terms(X)
    assert len(calls) >= 4 and sum(calls) == 12
    assert grouped.violations.sum() > 10  # a path cuts the hill
    for name in ('length', 'threat', 'violations', 'penalty', 'cost'):
        np.testing.assert_allclose(
            getattr(grouped, name), getattr(whole, name), rtol=1e-12, err_msg=name
        )


def test_memory_of_the_check_points_stays_bounded(monkeypatch):
    # 20 paths at check_spacing 0.005 past a narrow hill have ~1.5e6 check points (about
    # 0.2 GB at once before the grouping); in groups, one evaluation stays far below.
    import tracemalloc

    points = []
    sc = narrow_hill()
    terrain = type(sc.terrain)

    def counted(*args, **kw):
        out = deficits(*args, **kw)
        points.append(out[2].size)
        return out

    deficits = terrain.cost_deficits
    monkeypatch.setattr(terrain, 'cost_deficits', counted)
    c = PathCost(sc, sc.start, sc.goal, check_spacing=0.005)
    X = np.random.default_rng(0).uniform(c.lb, c.ub, (20, c.dimension))
    c.terms(X[:1])
    points.clear()
    tracemalloc.start()
    try:
        c.terms(X)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert sum(points) > 1e6 and len(points) > 1
    assert peak < 60 * 2**20, f'{peak / 2**20:.0f} MB for {sum(points)} check points'


@pytest.mark.parametrize(
    'kw, field',
    [
        ({'check_spacing': 0.0}, 'cost.check_spacing'),
        ({'penalty': -1.0}, 'cost.penalty'),
        ({'threat_weight': float('nan')}, 'cost.threat_weight'),
    ],
)
def test_bad_cost_options_raise(kw, field):
    with pytest.raises(ValueError, match=field):
        PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal, **kw)


def test_what_the_cost_finds_clear_check_path_accepts():
    # The optimiser must never believe in a path that the verdict rejects. Candidates with
    # waypoints on the box faces make long, fast spline segments, the case that once got
    # through a cost that checked only fixed points of each segment.
    c = PathCost(COMPLEX, COMPLEX.start, COMPLEX.goal)
    rng = np.random.default_rng(11)
    X = rng.uniform(c.lb, c.ub, (4000, 15))
    faces = rng.random(X.shape) < 0.3
    X[faces] = np.where(
        rng.random(faces.sum()) < 0.5, c.lb[np.nonzero(faces)[1]], c.ub[np.nonzero(faces)[1]]
    )
    X[:, 2::3] = np.maximum(X[:, 2::3], 150.0)  # high enough that some clear the hills
    t = c.terms(X)
    clear = np.flatnonzero(t.violations == 0)
    assert clear.size > 100
    for i in clear:
        check = check_path(COMPLEX, c.path(X[i]))
        assert check.feasible, (i, check.min_clearance)
    # And the other way: most of what the verdict rejects, the cost penalises.
    rejected = [i for i in range(300) if not check_path(COMPLEX, c.path(X[i])).feasible]
    assert all(t.violations[i] > 0 for i in rejected)


# ---- the paper's threat model: every hill is a threat (threats.from_hills) ------------------
def test_hill_threats_block_a_path_through_a_hills_footprint():
    # flat_world's hill at (20, 80), spreads 10: 30 high, so a path at z = 60 clears the
    # terrain. Without hill threats it is feasible; with them it crosses the hill's cylinder
    # (radius 1.0 x 10), and with radius 0.3 x 10 = 3 a path 6 away from the axis is clear.
    s = flat_world(
        threats_x=[],
        threats_y=[],
        threats_radius=[],
        start=(5.0, 80.0, 60.0),
        goal=(95.0, 80.0, 60.0),
    )
    x = straight(s.start, s.goal, 3)  # y = 80, over the hill's centre
    a, b = (5.0, 86.0, 60.0), (95.0, 86.0, 60.0)
    off = straight(a, b, 3)  # y = 86, 6 from the hill's axis
    plain = PathCost(s, s.start, s.goal, n_waypoints=3)
    assert plain.terms(x).violations[0] == 0
    assert check_path(s, plain.path(x[0])).feasible
    hills = s.replace(threats_from_hills=True)
    assert hills.n_threats == 0 and hills.n_effective_threats == 1
    assert hills.effective_threats_radius.tolist() == [10.0]
    c = PathCost(hills, hills.start, hills.goal, n_waypoints=3)
    t = c.terms(x)
    assert t.violations[0] > 0 and t.penalty[0] >= 1e3
    check = check_path(hills, c.path(x[0]))
    assert not check.feasible and {k for _, k in check.threat_hits} == {0}
    assert check.threat_names == ('hill threat 0',)
    assert check.min_threat_distance == pytest.approx(0.0, abs=1e-9)
    assert check_path(hills, PathCost(hills, a, b, n_waypoints=3).path(off[0])).threat_hits
    small = s.replace(threats_from_hills=True, hill_radius_scale=0.3)  # 6 > 3 + D
    cs = PathCost(small, a, b, n_waypoints=3)
    assert cs.terms(off).violations[0] == 0
    assert check_path(small, cs.path(off[0])).feasible


def test_hill_threats_come_after_the_explicit_threats():
    s = flat_world(threats_from_hills=True, hill_radius_scale=0.5)
    assert s.n_threats == 1 and s.n_effective_threats == 2
    np.testing.assert_array_equal(s.effective_threats_x, [50.0, 20.0])
    np.testing.assert_array_equal(s.effective_threats_radius, [5.0, 5.0])
    assert s.threats_x.tolist() == [50.0]  # explicit ones unchanged
    p = s.to_parameters()
    assert p['threats.x'] == [50.0] and p['threats.from_hills'] is True
    assert p['threats.hill_radius_scale'] == 0.5
    assert Scenario.from_dict(p).effective_threats_x.tolist() == [50.0, 20.0]
    c = PathCost(s, s.start, s.goal, n_waypoints=3)
    check = check_path(s, c.path(straight(s.start, s.goal, 3)[0]))
    assert check.threat_names == ('threat 0', 'hill threat 0')
    assert {k for _, k in check.threat_hits} == {0}


def test_paper_threat_configs_block_the_straight_line():
    for name, hills in (
        ('simple_forest_paper_threats.yaml', {2, 3, 4}),
        ('complex_forest_paper_threats.yaml', None),
    ):
        s = Scenario.from_yaml(config_path(name))
        assert s.threats_from_hills and s.n_threats == 0
        assert s.n_effective_threats == s.n_hills
        line = np.linspace(s.start, s.goal, 200)
        check = check_path(s, line)
        hit = {k for _, k in check.threat_hits}
        assert hit and (hills is None or hit == hills)
