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


"""The terrain kinds (world/): exact segment checks against dense sampling, the ceiling."""

from grkoa_planner import plan
from grkoa_planner.path.cost import check_path, PathCost
from grkoa_planner.resources import config_path
from grkoa_planner.world import GridTerrain, HillTerrain, TOLERANCE
from grkoa_planner.world.scenario import Scenario
from hypothesis import given, settings, strategies as st
import numpy as np
import pytest

COMPLEX = Scenario.from_yaml(config_path('complex_forest.yaml'))


def dense_agl(terrain, A, B, n=20001):
    """Return z - ground at n even points of each segment A-B (S, 3): (S, n)."""
    t = np.linspace(0.0, 1.0, n)
    P = A[:, None] + t[None, :, None] * (B - A)[:, None]
    return P[..., 2] - terrain.height(P[..., 0], P[..., 1])


def random_grid(seed, nx=9, ny=7):
    rng = np.random.default_rng(seed)
    return GridTerrain(rng.uniform(0.0, 10.0, (ny, nx)), (2.0, -1.0), (1.5, 0.7)), rng


def test_grid_is_bilinear_between_cell_centres():
    g, _ = random_grid(0)
    j, i = np.arange(g.nx), np.arange(g.ny)
    np.testing.assert_allclose(g.height(2.0 + 1.5 * j[None], -1.0 + 0.7 * i[:, None]), g.Z)
    # Half way between four centres: their mean; held flat beyond the outer centres.
    assert g.height(2.75, -0.65) == pytest.approx(g.Z[:2, :2].mean())
    x0, x1, y0, y1 = g.extent
    assert g.height(x0, y0) == pytest.approx(g.Z[0, 0])
    assert g.height(x1, y1) == pytest.approx(g.Z[-1, -1])
    z, gx, gy = g.height_gradient(2.3, -0.8)
    eps = 1e-6
    assert gx == pytest.approx((g.height(2.3 + eps, -0.8) - g.height(2.3 - eps, -0.8)) / (2 * eps))
    assert gy == pytest.approx((g.height(2.3, -0.8 + eps) - g.height(2.3, -0.8 - eps)) / (2 * eps))


def special_segments(g, rng, S):
    """Random segments, plus vertical ones, along lines of centres, and through corners."""
    x0, x1, y0, y1 = g.extent
    A = np.stack([rng.uniform(x0, x1, S), rng.uniform(y0, y1, S), rng.uniform(0, 12, S)], 1)
    B = np.stack([rng.uniform(x0, x1, S), rng.uniform(y0, y1, S), rng.uniform(0, 12, S)], 1)
    k = S // 6
    B[:k, :2] = A[:k, :2]  # vertical
    col = g.x0 + g.dx * rng.integers(0, g.nx, k)  # along x = centre
    b1, b2, b3, b4 = (slice(m * k, (m + 1) * k) for m in range(1, 5))
    A[b1, 0] = B[b1, 0] = col
    row = g.y0 + g.dy * rng.integers(0, g.ny, k)  # along y = centre
    A[b2, 1] = B[b2, 1] = row
    # Diagonals from corner to corner of the centre lattice: they graze every corner.
    i, j = rng.integers(0, 3, k), rng.integers(0, 3, k)
    A[b3, 0], A[b3, 1] = g.x0 + g.dx * j, g.y0 + g.dy * i
    B[b3, 0], B[b3, 1] = g.x0 + g.dx * (j + 3), g.y0 + g.dy * (i + 3)
    # Segments that start exactly on a corner and leave in a random direction.
    A[b4, 0] = g.x0 + g.dx * rng.integers(0, g.nx, k)
    A[b4, 1] = g.y0 + g.dy * rng.integers(0, g.ny, k)
    return A, B


@pytest.mark.parametrize('seed', range(4))
def test_grid_least_clearance_is_exact_against_dense_sampling(seed):
    g, rng = random_grid(seed)
    A, B = special_segments(g, rng, 600)
    lo, t_lo, hi, t_hi = g.clearance_extremes(A, B)
    agl = dense_agl(g, A, B)
    # Never above what dense sampling finds (no point is missed) ...
    assert np.all(lo <= agl.min(axis=1) + 1e-9)
    assert np.all(hi >= agl.max(axis=1) - 1e-9)
    # ... and attained: the witness lies on the segment at that clearance.
    P = A + t_lo[:, None] * (B - A)
    np.testing.assert_allclose(P[:, 2] - g.height(P[:, 0], P[:, 1]), lo, atol=1e-9)
    Q = A + t_hi[:, None] * (B - A)
    np.testing.assert_allclose(Q[:, 2] - g.height(Q[:, 0], Q[:, 1]), hi, atol=1e-9)
    # Dense sampling converges to it: the sampling error of a piecewise quadratic is small.
    assert np.all(agl.min(axis=1) - lo < 5e-3)


def test_grid_catches_a_dip_between_two_clear_ends():
    # A single sharp peak in the middle cell: both ends far above, the middle under it.
    Z = np.zeros((5, 5))
    Z[2, 2] = 100.0
    g = GridTerrain(Z, (0.0, 0.0), (10.0, 10.0))
    A, B = np.array([[0.0, 20.0, 60.0]]), np.array([[40.0, 20.0, 60.0]])
    ext = g.segment_extremes(A, B, floor=2.0)
    assert ext.floor_bad[0] and ext.min_clearance[0] == pytest.approx(-40.0)
    np.testing.assert_allclose(ext.floor_points, [[20.0, 20.0, 60.0]])
    # Grazing the peak's corner diagonally: exact there too.
    ext = g.segment_extremes(
        np.array([[10.0, 10.0, 60.0]]), np.array([[30.0, 30.0, 60.0]]), floor=2.0
    )
    assert ext.min_clearance[0] == pytest.approx(-40.0)


def test_grid_lattice_heights_bound_the_tiles():
    g, rng = random_grid(5, nx=40, ny=30)
    x0, x1, y0, y1 = g.extent
    hx, hy = np.linspace(x0, x1, 13), np.linspace(y0, y1, 9)
    high, low = g.lattice_heights(hx, hy)
    sx, sy = (hx[1] - hx[0]) / 2, (hy[1] - hy[0]) / 2
    for a in range(hx.size):
        for b in range(hy.size):
            X, Y = np.meshgrid(
                np.linspace(hx[a] - sx, hx[a] + sx, 15), np.linspace(hy[b] - sy, hy[b] + sy, 15)
            )
            z = g.height(X, Y)
            assert z.max() <= high[a, b] + 1e-12 and z.min() >= low[a, b] - 1e-12


# ---- hills: the bisection proves every point, the end segments included ----------------
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.01, 0.5),
    height=st.floats(0.5, 30.0),
    offset=st.floats(-0.3, 0.3),
    length=st.floats(0.001, 0.05),
    lift=st.floats(-0.2, 0.5),
)
def test_hills_check_path_matches_dense_sampling_on_short_end_segments(
    seed, spread, height, offset, length, lift
):
    """
    A short first segment (below the old verdict spacing) from a start at clearance exactly.

    The narrow hill sits beside or under it; check_path must find every dip that dense
    sampling finds, and accept the segment when dense sampling shows it clear.
    """
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, 2 * np.pi)
    u = np.array([np.cos(theta), np.sin(theta)])
    start_xy = np.array([50.0, 50.0])
    mid = start_xy + u * length / 2 + offset * np.array([-u[1], u[0]])  # beside the segment
    sc = Scenario(
        hills_x=[mid[0], 20.0],
        hills_y=[mid[1], 80.0],
        hills_height=[height, 40.0],
        hills_spread_x=[spread, 10.0],
        hills_spread_y=[spread * rng.uniform(1.0, 2.0), 12.0],
        start=(50.0, 50.0, 200.0),
        goal=(90.0, 90.0, 200.0),
    )
    ground = float(sc.terrain_height(*start_xy))
    start = np.array([*start_xy, ground + sc.clearance])  # at clearance exactly
    end_xy = start_xy + u * length
    second = np.array([*end_xy, float(sc.terrain_height(*end_xy)) + sc.clearance + lift])
    path = np.array([start, second, second + [1.0, 1.0, 5.0]])
    check = check_path(sc, path)
    agl = dense_agl(sc.terrain, path[:-1], path[1:], n=4001)
    if agl.min() < sc.clearance - TOLERANCE:  # dense sampling finds a dip: so must it
        assert not check.feasible
    if not check.feasible:  # and it never cries wolf: a real dip
        w = check.terrain_points
        assert np.min(w[:, 2] - sc.terrain_height(w[:, 0], w[:, 1])) < sc.clearance


def test_a_short_first_segment_over_a_needle_is_caught():
    """
    The case the old verdict missed: 0.04 long, from a start at clearance exactly.

    Both ends carried no margin (start and goal) and it was too short to split: it passed.
    """
    sc = Scenario(
        hills_x=[50.02],
        hills_y=[50.0],
        hills_height=[5.0],
        hills_spread_x=[0.02],
        hills_spread_y=[0.02],
        start=(50.0, 50.0, 200.0),
        goal=(90.0, 90.0, 200.0),
    )
    start = np.array([50.0, 50.0, float(sc.terrain_height(50.0, 50.0)) + sc.clearance])
    end = np.array([50.04, 50.0, float(sc.terrain_height(50.04, 50.0)) + sc.clearance + 0.02])
    path = np.array([start, end])
    assert dense_agl(sc.terrain, path[:-1], path[1:]).min() < sc.clearance - 0.1
    assert not check_path(sc, path).feasible


def test_hills_bisection_agrees_with_dense_sampling_on_random_segments():
    rng = np.random.default_rng(2)
    K = 6
    ht = HillTerrain(
        rng.uniform(0, 10, K),
        rng.uniform(0, 10, K),
        rng.uniform(1, 20, K),
        rng.uniform(0.05, 2, K),
        rng.uniform(0.05, 2, K),
        (0, 0, 0),
        (10, 10, 50),
    )
    S = 1500
    A = np.stack([rng.uniform(0, 10, S), rng.uniform(0, 10, S), np.zeros(S)], 1)
    B = A + np.concatenate([rng.normal(0, 0.3, (S, 2)), np.zeros((S, 1))], 1)
    A[:, 2] = ht.height(A[:, 0], A[:, 1]) + 2 + rng.uniform(-0.5, 1, S) * (rng.random(S) < 0.5)
    B[:, 2] = ht.height(B[:, 0], B[:, 1]) + 2 + rng.uniform(-0.2, 3, S)
    ext = ht.segment_extremes(A, B, 2.0)
    agl = dense_agl(ht, A, B, n=4001).min(axis=1)
    assert np.array_equal(ext.floor_bad, agl < 2.0 - TOLERANCE) or (
        np.all(ext.floor_bad[agl < 2.0 - TOLERANCE])
        and np.all(agl[ext.floor_bad & (agl >= 2.0 - TOLERANCE)] < 2.0 + 1e-6)
    )


def test_a_narrow_hill_far_away_costs_nothing_near_the_path():
    """The objective's margin is local: a pole in a far corner leaves a path's cost alone."""
    r = plan(COMPLEX, seed=0)
    assert r.feasible
    pole = COMPLEX.replace(
        hills_x=[*COMPLEX.hills_x, 98.0],
        hills_y=[*COMPLEX.hills_y, 2.0],
        hills_height=[*COMPLEX.hills_height, 20.0],
        hills_spread_x=[*COMPLEX.hills_spread_x, 0.2],
        hills_spread_y=[*COMPLEX.hills_spread_y, 0.2],
    )
    assert pole.curvature_bound > 50 * COMPLEX.curvature_bound
    x = r.waypoints.ravel()
    for sc in (COMPLEX, pole):
        cost = PathCost(
            sc, COMPLEX.start, COMPLEX.goal, n_waypoints=r.waypoints.shape[0], local_margin=True
        )
        assert cost.terms(x[None]).violations[0] == 0
        assert check_path(sc, cost.path(x)).feasible
    # The paper mode keeps the whole box's bound: there the pole is felt everywhere.
    paper = PathCost(pole, COMPLEX.start, COMPLEX.goal, n_waypoints=r.waypoints.shape[0])
    assert paper.terms(x[None]).violations[0] > 0


# ---- the ceiling -----------------------------------------------------------------------
def test_the_ceiling_holds_on_every_point_of_a_segment():
    # A valley between two ends at 50 m above ground: the middle is higher above ground.
    Z = np.full((5, 5), 100.0)
    Z[:, 2] = 0.0
    g_sc = _grid_scenario(Z, max_height_agl=60.0)
    path = np.array([[5.0, 20.0, 150.0], [45.0, 20.0, 150.0]])
    check = check_path(g_sc, path)
    assert not check.feasible and len(check.ceiling_points) == 1
    assert check.max_agl == pytest.approx(150.0)
    assert 'above the ceiling' in _reason(check)
    # Hills: a dip between two hills.
    sc = Scenario(
        hills_x=[30.0, 70.0],
        hills_y=[50.0, 50.0],
        hills_height=[80.0, 80.0],
        hills_spread_x=[8.0, 8.0],
        hills_spread_y=[30.0, 30.0],
        max_height_agl=60.0,
        start=(30.0, 50.0, 130.0),
        goal=(70.0, 50.0, 130.0),
    )
    bad = check_path(sc, np.array([sc.start, sc.goal]))
    assert not bad.feasible and len(bad.ceiling_points)
    low = np.array([sc.start, (50.0, 50.0, 40.0), sc.goal])
    assert check_path(sc, low).feasible == (
        dense_agl(sc.terrain, low[:-1], low[1:]).max() <= 60.0
        and dense_agl(sc.terrain, low[:-1], low[1:]).min() >= sc.clearance
    )


def test_a_point_above_the_ceiling_is_refused_naming_it():
    # The world accepts its default start wherever it is (the world is a fact); a start
    # above the ceiling is refused where it is planned from.
    sc = Scenario(
        hills_x=[50.0],
        hills_y=[50.0],
        hills_height=[10.0],
        hills_spread_x=[5.0],
        hills_spread_y=[5.0],
        max_height_agl=50.0,
        start=(10.0, 10.0, 80.0),
    )
    with pytest.raises(ValueError) as err:
        sc.check_point('start', sc.start)
    assert err.value.field == 'start' and 'uav.max_height_agl' in str(err.value)
    with pytest.raises(ValueError) as err:
        Scenario(
            hills_x=[50.0],
            hills_y=[50.0],
            hills_height=[10.0],
            hills_spread_x=[5.0],
            hills_spread_y=[5.0],
            max_height_agl=1.0,
        )
    assert err.value.field == 'uav.max_height_agl'


@pytest.mark.parametrize('refine', [True, False])
def test_plans_stay_under_the_ceiling(refine):
    sc = Scenario.from_yaml(config_path('site_grid_npy.yaml'))
    r = plan(sc, seed=0, refine=refine, seeding='corridors' if refine else 'random')
    assert r.feasible, r.reason
    agl = dense_agl(sc.terrain, r.path[:-1], r.path[1:], n=201)
    assert agl.max() <= sc.max_height_agl + 1e-9
    assert agl.min() >= sc.clearance - 1e-9


def _grid_scenario(Z, **kw):
    import os
    import tempfile

    d = tempfile.mkdtemp()
    f = os.path.join(d, 'z.npy')
    np.save(f, Z)
    ny, nx = Z.shape
    top = float(Z.max()) + 200.0
    return Scenario(
        terrain_source='grid',
        grid_file=f,
        grid_resolution=(10.0, 10.0),
        grid_origin=(5.0, 5.0),
        bounds_max=(10.0 * nx, 10.0 * ny, top),
        bounds_min=(0.0, 0.0, 0.0),
        start=(5.0, 5.0, float(Z[0, 0]) + 20.0),
        goal=(10.0 * nx - 5.0, 10.0 * ny - 5.0, float(Z[-1, -1]) + 20.0),
        **kw,
    )


def _reason(check):
    from grkoa_planner.planning.planner import PlanResult

    r = PlanResult(
        path=np.zeros((2, 3)),
        waypoints=np.zeros((1, 3)),
        length=0.0,
        cost=0.0,
        feasible=False,
        history=np.zeros(1),
        evaluations=0,
        seconds=0.0,
        check=check,
    )
    return r.reason


def test_grid_block_bounds_never_prove_a_violated_segment():
    """The objective's prefilter (a pyramid of block bounds) is sound, and proves some."""
    rng = np.random.default_rng(9)
    Z = np.cumsum(np.cumsum(rng.normal(0, 1, (120, 150)), axis=0), axis=1) * 0.05
    g = GridTerrain(Z, (0.0, 0.0), (2.0, 2.0))
    S = 4000
    A = np.stack([rng.uniform(0, 298, S), rng.uniform(0, 238, S), rng.uniform(-20, 60, S)], 1)
    B = A + rng.normal(0, [8.0, 8.0, 3.0], (S, 3))
    np.clip(B[:, :2], 0, [298, 238], out=B[:, :2])
    ok = g.proven_clear(A, B, 2.0, 30.0)
    lo, _, hi, _ = g.clearance_extremes(A, B)
    assert ok.sum() > 100
    assert not np.any(ok & ((lo < 2.0) | (hi > 30.0)))


def test_grid_block_bounds_hold_the_ground_of_every_box():
    """The pyramid's look-up (any level, one gather) bounds the centres under each box."""
    rng = np.random.default_rng(4)
    Z = rng.normal(0, 5, (37, 53))  # odd sizes: padded levels
    g = GridTerrain(Z, (0.5, 0.5), (1.0, 1.0))
    lo = rng.uniform(-3, 56, (3000, 2))
    hi = lo + rng.exponential([4.0, 4.0], (3000, 2)) * rng.integers(0, 12, (3000, 1))
    low, high = g._box_ground(lo, hi)
    for k in range(lo.shape[0]):
        c0, c1 = (
            np.clip(np.floor(v - 0.5), 0, n - 2).astype(int)
            for v, n in ((lo[k, 0], 53), (hi[k, 0], 53))
        )
        r0, r1 = (
            np.clip(np.floor(v - 0.5), 0, n - 2).astype(int)
            for v, n in ((lo[k, 1], 37), (hi[k, 1], 37))
        )
        r2, c2 = r1 + 2, c1 + 2
        under = Z[r0:r2, c0:c2]  # the corners of the patches touched
        assert low[k] <= under.min() and high[k] >= under.max()
    assert np.mean(high - low) < np.ptp(Z)  # and not the whole raster's range


def test_grid_extremes_alone_are_the_same_values():
    g, rng = random_grid(7, nx=30, ny=20)
    A, B = special_segments(g, rng, 900)
    lo, t_lo, hi, t_hi = g.clearance_extremes(A, B)
    lo2, t2, hi2, t3 = g.clearance_extremes(A, B, where=False)
    assert np.array_equal(lo, lo2) and np.array_equal(hi, hi2)
    assert np.isnan(t2).all() and np.isnan(t3).all()


def test_grid_lattice_heights_are_the_extremes_of_the_centres_on_each_tile():
    for seed, (nx, ny) in enumerate(((40, 30), (7, 5), (2, 2))):
        g, rng = random_grid(seed, nx=nx, ny=ny)
        x0, x1, y0, y1 = g.extent
        # Tiles that reach the raster's last row and column, and tiles beyond it.
        hx = np.linspace(x0 - 1.0, x1 + 1.0, int(rng.integers(2, 15)))
        hy = np.linspace(y0, y1, int(rng.integers(2, 11)))
        high, low = g.lattice_heights(hx, hy)
        cols = g._tile_ranges(hx, g.x0, g.dx, g.nx).reshape(-1, 2)
        rows = g._tile_ranges(hy, g.y0, g.dy, g.ny).reshape(-1, 2)
        assert cols[:, 1].max() == g.nx and rows[:, 1].max() == g.ny
        for a, (c0, c1) in enumerate(cols):
            for b, (r0, r1) in enumerate(rows):
                assert high[a, b] == g.Z[r0:r1, c0:c1].max()
                assert low[a, b] == g.Z[r0:r1, c0:c1].min()


def test_a_prepared_grid_has_its_tables():
    g, _ = random_grid(3)
    assert g.prepare() is g
    assert g._coefficients is not None and g._pyramid is not None
    assert g._curvature is not None
