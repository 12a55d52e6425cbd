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
An informed start: topologically distinct free-space corridors from a coarse graph search.

A lattice of ``cells`` x ``cells`` columns (over the box's x-y extent) and ``layers``
altitudes covers the box. A node is free when it is at least clearance + margin above the
terrain (the terrain's ``lattice_heights``: for a grid the highest ground of the node's
tile), under the ceiling if there is one, and farther than R_k + D + threat_margin from
every threat axis; an edge of the 26-neighbour lattice is kept when both its ends and its
midpoint are free. Its weight is its length times one plus the threat band (ends and
midpoint), as in the path cost; so are the links of start and goal to the lattice. The
layers are absolute altitudes, or heights above the ground (``follow_terrain``), or both
lattices searched side by side (``'both'``).

Dijkstra's algorithm runs twice (scipy.sparse.csgraph), from the start's and the goal's
lattice nodes; every node v then has the length ``d_s(v) + d_g(v)`` of the shortest path
through it, start -> v -> goal along the two shortest-path trees. The candidates are these
via paths, shortest first, up to ``stretch`` times the shortest: first the nodes on a
*plateau* (the edge from v towards the goal is in both trees, so the via path does not
kink at v: the classic choice-routing test), then the others; a via path that runs to v
and back along the same nodes is dropped, and every node near a path already looked at is
skipped. A candidate becomes a new corridor unless it can be *deformed* into one already
kept (Zhou et al. 2020, Fast-Planner's topological paths: both paths resampled at equal
fractions of their length, the straight segment between each pair of points free of the
terrain, the threats and the ceiling); so the corridors pass on different sides of hills
and threats, or over rather than around a ridge, and not twice through the same gap.

Each corridor is turned into the spline's n waypoints by least squares with the
corridor's bends tied to the waypoints (``corridor_waypoints``): the spline's parameter is
mapped onto the corridor so that each bend falls on a waypoint's Greville abscissa, where
that control point pulls hardest, and the rest of the waypoints are spread along the legs.
A fit of few waypoints cuts the corridor's corners, into the ridge it climbs over or the
hills either side of a gap; so the fit is pushed clear (``repair_fit``: the samples that
cut in move their targets out along the terrain's normal or away from the threat, and the
spline is fitted again), and a corridor that hugs the terrain is not lost to the search
because its start is deep in a penalty.
"""

from dataclasses import dataclass
import heapq
import math
from typing import List, NamedTuple, Tuple

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

from . import kernels
from ..path.cost import PathCost
from ..path.trajectory import clamped_knots
from ..world.geometry import _segment_distance


@dataclass(frozen=True)
class Corridor:
    """One corridor: its lattice polyline (start to goal) and its length."""

    points: np.ndarray  # (p, 3) start, lattice nodes, goal
    length: float
    fill: bool = False  # not a class of its own: one more of a class already picked


def _offsets():
    """Return the 13 offsets of a 26-neighbourhood that point 'forward' (each edge once)."""
    out = []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                if (dx, dy, dz) > (0, 0, 0):
                    out.append((dx, dy, dz))
    return np.array(out)


OFFSETS = _offsets()
# The deformation test's step, in half lattice cells.
STEP = 2.0
# Fewer distinct classes than wanted: fill up with corridors of the same classes that are
# this far (a fraction of the start-goal distance) from every corridor picked.
FILL = True
FILL_SEPARATION = 0.12
# The corridors picked are pulled taut (_FreeSpace.shortcut) before they are fitted; if
# that takes one into another class, it is pulled SHORTCUT_WINDOW vertices at a time.
SHORTCUT_WINDOW = 6
# The pulling takes a short cut only if it costs no more than the corridor it replaces,
# threat band included (1), or whenever it is free (0). 1 was better on 5 threat worlds of
# the population by 1-2 points but kept the lattice's zigzags in the band as bends, and so
# lost a threat field's best corridor (+1.2 -> +19.8 %, docs/RESULTS.md): off.
BAND_SHORTCUT = 0.0
# Via paths looked at (built and tested) at most, per lattice.
EXAMINE = 12
# Lattice nodes within this many steps (each axis) of a path looked at are not via nodes.
COVER = 2


class Lattice(NamedTuple):
    """The corridor graph: CSR weights, node coordinates (start, goal last), its shape."""

    graph: object
    coords: np.ndarray  # (nodes + 2, 3)
    shape: Tuple[int, int, int]
    cell: float  # the larger horizontal step


def find_corridors(
    cost: PathCost,
    count: int = 4,
    cells: int = 28,
    layers: int = 14,
    margin: float = 1.0,
    threat_margin: float = 0.3,
    stretch: float = 1.6,
    follow_terrain=False,
    examine: int = EXAMINE,
    shortcut: bool = True,
) -> List[Corridor]:
    """
    Up to ``count`` topologically distinct corridors from cost.start to cost.goal; [] if none.

    ``stretch`` bounds a corridor's lattice length against the shortest one. With
    ``follow_terrain`` True the layers are heights above the ground instead of absolute
    altitudes: layer k of a column is at ``g + (top - g) (k / (layers - 1))^2``, g the
    column's ground + clearance + margin, so the lowest layer follows the terrain through
    passes and valleys and the layers are densest near the ground; ``'both'`` searches both
    lattices and pools their candidates (the shortest of each class is kept). ``examine``
    bounds the via paths built and tested per lattice.
    """
    modes = (False, True) if follow_terrain == 'both' else (bool(follow_terrain),)
    lattices = [_lattice(cost, cells, layers, margin, threat_margin, mode) for mode in modes]
    lo, hi = cost.scenario.bounds_min, cost.scenario.bounds_max
    free = _FreeSpace(cost.scenario, (hi[2] - lo[2]) / max(int(layers) - 1, 1))
    step = min(lat.cell for lat in lattices) / 2.0 * STEP
    # Candidates of every lattice, shortest first (heapq.merge of the lazy streams).
    streams = [
        (
            (group, length, i, path, lat)
            for group, length, path in _candidates(lat, stretch, examine)
        )
        for i, lat in enumerate(lattices)
    ]
    picked: List[Corridor] = []
    spare: List[Corridor] = []
    for _, length, _, path, lat in heapq.merge(*streams, key=lambda t: t[:3]):
        if len(picked) >= count:
            break
        c = Corridor(points=lat.coords[path], length=float(length))
        if any(free.deformable(c.points, p.points, step) for p in picked):
            spare.append(c)
        else:
            picked.append(c)
    # Fewer classes than count: the rest from the same class, far enough from the others.
    sep = FILL_SEPARATION * float(np.linalg.norm(cost.goal - cost.start))
    for c in sorted(spare, key=lambda c: c.length) if FILL else ():
        if len(picked) >= count:
            break
        if all(_apart(c.points, p.points, step, free.cache) > sep for p in picked):
            picked.append(Corridor(points=c.points, length=c.length, fill=True))
    if not shortcut:
        return picked
    room = _FreeSpace(
        cost.scenario, -margin, threat_margin, margin, BAND_SHORTCUT * cost.threat_weight
    )
    taut: List[Corridor] = []
    for c in picked:
        P = room.shortcut(c.points, step)
        if not free.deformable(P, c.points, step):  # pulled into another class: again,
            P = room.shortcut(c.points, step, window=SHORTCUT_WINDOW)  # a little at a time
            if not free.deformable(P, c.points, step):
                P = c.points
        if not any(_apart(P, t.points, step, free.cache) < step for t in taut):  # into one
            taut.append(Corridor(points=P, length=_length(P), fill=c.fill))
    return taut


def _apart(P, Q, step, cache=None) -> float:
    """
    Return the largest distance between points of P and Q at equal length fractions.

    ``cache``: _resample's, shared with the deformation tests (a polyline is compared with
    several others).
    """
    k = _pairs(P, Q, step)
    return float(np.linalg.norm(_resample(P, k, cache) - _resample(Q, k, cache), axis=1).max())


def _pairs(P, Q, step) -> int:
    """Return the points at equal fractions for comparing P and Q: a multiple of 16."""
    k = int(np.ceil(max(_length(P), _length(Q)) / step)) + 1
    return -(-k // 16) * 16


def _candidates(lat: Lattice, stretch: float, examine: int):
    """Yield the lattice's via paths worth testing: (group, length, node path), in order."""
    graph, coords = lat.graph, lat.coords
    n_nodes = coords.shape[0] - 2
    S, G = n_nodes, n_nodes + 1
    dist, pred = dijkstra(graph, directed=True, indices=[S, G], return_predecessors=True)
    total = dist[0] + dist[1]
    best = total[G]
    if not np.isfinite(best):
        return
    yield 0, float(best), _chain(pred[0], S, G)
    within = np.flatnonzero(total[:n_nodes] <= stretch * best)
    nxt = pred[1][within]  # each node's next node towards the goal
    ok = nxt >= 0
    plateau = np.zeros(within.size, dtype=bool)
    plateau[ok] = pred[0][nxt[ok]] == within[ok]
    # Plateau nodes (their via paths run straight through them), then the rest; each group
    # by length, and the group first in the key that orders the streams of two lattices.
    covered = np.zeros(lat.shape, dtype=bool)
    _cover(covered, _chain(pred[0], S, G), n_nodes)
    built = 0
    for group, g in enumerate((within[plateau], within[~plateau])):
        g = g[np.argsort(total[g], kind='stable')]
        while built < examine:
            g = g[~covered.ravel()[g]]
            if not g.size:
                break
            v = int(g[0])
            built += 1
            a = _chain(pred[0], S, v)
            b = _chain(pred[1], G, v)
            _cover(covered, a + b, n_nodes)
            if not set(a[:-1]) & set(b[:-1]):  # not out to v and back the same way
                yield group, float(total[v]), a + b[::-1][1:]


def _cover(covered, path, n_nodes):
    """Mark the lattice nodes within COVER steps (each axis) of a path's nodes."""
    p = np.asarray([v for v in path if v < n_nodes], dtype=np.intp)
    if not p.size:
        return
    kernel = kernels.compiled_cover()
    if kernel is not None:  # the same nodes, for a path's few dozen instead of the lattice
        kernel(covered, p, COVER)
        return
    mark = np.zeros(covered.shape, dtype=bool)
    mark.ravel()[p] = True
    covered |= maximum_filter(mark, size=2 * COVER + 1, mode='constant')


class _FreeSpace:
    """
    The deformation test's world: the threats (R + D), the terrain, the ceiling.

    Above a height field without threats every path deforms into every other (lift it),
    so the terrain counts as an obstacle only where a segment runs deeper than ``depth``
    under terrain + clearance: two ways up the same slope are one corridor, while over a
    hill and around it, or two passes of a ridge, are two. ``depth`` is one layer of the
    lattice.
    """

    def __init__(
        self,
        scenario,
        depth: float,
        threat_margin: float = 0.0,
        ceiling_margin: float = 0.0,
        band_weight: float = 0.0,
    ):
        self.s = scenario
        self.depth = float(depth)
        self.ceiling = (
            scenario.max_height_agl - ceiling_margin if scenario.max_height_agl > 0 else None
        )
        self.C = np.stack([scenario.effective_threats_x, scenario.effective_threats_y])[
            :, :, None
        ]  # (2, K, 1)
        self.reach = scenario.effective_threats_radius + scenario.uav_diameter + threat_margin
        # The threat band of the cost (costs): its outer edge R + D + S, and its weight.
        self.band_edge = (
            scenario.effective_threats_radius + scenario.uav_diameter + scenario.safety_margin
        )
        self.band_weight = float(band_weight)
        self.cache = {}  # resampled polylines: one is compared with several
        self.heights = scenario.terrain.height_function()
        # _segments compiled (kernels.compiled_segments), on hill terrain: its arguments.
        self._kernel = kernels.compiled_segments() if scenario.terrain_source == 'hills' else None
        if self._kernel is not None:
            expo, moments = scenario.terrain.product_form()
            self._args = (
                np.ascontiguousarray(self.C[0, :, 0]),
                np.ascontiguousarray(self.C[1, :, 0]),
                np.asarray(self.reach, dtype=float),
                np.ascontiguousarray(expo),
                np.ascontiguousarray(moments[:, 0]),
                self.s.clearance - self.depth,
                math.inf if self.ceiling is None else float(self.ceiling),
                np.asarray(self.band_edge, dtype=float),
                float(self.s.safety_margin),
            )

    def deformable(self, P: np.ndarray, Q: np.ndarray, step: float) -> bool:
        """
        Tell whether polyline P deforms into Q (uniform visibility deformation).

        It does when the segments between points at equal fractions of their lengths are
        all free.
        """
        k = _pairs(P, Q, step)
        return bool(
            self.free(_resample(P, k, self.cache), _resample(Q, k, self.cache), step).all()
        )

    def free(self, A: np.ndarray, B: np.ndarray, step: float) -> np.ndarray:
        """Tell which segments A_i B_i (k, 3) are free, each sampled every ``step``: (k,)."""
        return self._segments(A, B, step, False)[0]

    def costs(self, A: np.ndarray, B: np.ndarray, step: float):
        """
        Tell which segments A_i B_i are free, and their costs: two (k,).

        A segment's cost is its length times one plus the threat band (``band_weight``
        times the band's depth, summed over the threats) averaged over its samples, as the
        lattice's edges are weighted.
        """
        return self._segments(A, B, step, True)

    def _segments(self, A, B, step, with_cost):
        if self._kernel is not None:
            weight = self.band_weight if with_cost and self.C.size else 0.0
            ok, cost = self._kernel(
                np.ascontiguousarray(A, dtype=float),
                np.ascontiguousarray(B, dtype=float),
                float(step),
                *self._args,
                weight,
            )
            return ok, (cost if with_cost else None)
        ok = np.ones(len(A), dtype=bool)
        D = B - A
        if self.C.size:
            d = _segment_distance(A[:, :2].T[:, None], D[:, :2].T[:, None], self.C)  # (K, k)
            ok &= np.all(d > self.reach[:, None], axis=0)
        m = np.maximum(np.ceil(np.sqrt((D * D).sum(axis=1)) / step).astype(np.intp), 1)
        owner = np.repeat(np.arange(len(A)), m + 1)  # m pieces: m + 1
        frac = np.arange(owner.size) - np.repeat(np.cumsum(m + 1) - (m + 1), m + 1)
        frac = frac / np.repeat(m, m + 1)
        X = (A[owner] + D[owner] * frac[:, None]).T  # (3, T)
        z = self.heights(np.ascontiguousarray(X[:2]))
        bad = X[2] < z + (self.s.clearance - self.depth)
        if self.ceiling is not None:
            bad |= X[2] > z + self.ceiling
        ok &= np.bincount(owner, weights=bad, minlength=len(A)) == 0
        if not with_cost:
            return ok, None
        length = np.sqrt((D * D).sum(axis=1))
        if not self.C.size or not self.band_weight:
            return ok, length
        d = np.hypot(X[0][:, None] - self.C[0, :, 0], X[1][:, None] - self.C[1, :, 0])
        band = np.clip(self.band_edge - d, 0.0, self.s.safety_margin).sum(axis=1)
        mean = np.bincount(owner, weights=band, minlength=len(A)) / (m + 1)
        return ok, length * (1.0 + self.band_weight * mean)

    def shortcut(self, P: np.ndarray, step: float, window: int = 0) -> np.ndarray:
        """
        Pull polyline P taut: from each kept vertex straight to the farthest free one.

        The lattice's staircase goes, and the vertices left are the corridor's real bends
        (around a hill, a threat, through a pass). A step of P itself always counts as
        free (the lattice checked it, with its margins). ``window`` > 0 looks at most that
        many vertices ahead.
        """
        keep = [0]
        i, last = 0, len(P) - 1
        # The cost of P from its start to each vertex: a short cut must not cost more.
        along = np.concatenate([[0.0], np.cumsum(self.costs(P[:-1], P[1:], step)[1])])
        while i < last:
            js = np.arange(min(last, i + window) if window else last, i + 1, -1)  # far first
            if js.size:
                ok, c = self.costs(np.broadcast_to(P[i], (js.size, 3)), P[js], step)
                ok &= c <= (along[js] - along[i]) * (1.0 + 1e-9)
            else:
                ok = np.zeros(0, dtype=bool)
            i = int(js[np.argmax(ok)]) if ok.any() else i + 1
            keep.append(i)
        return P[keep]


def _length(P) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def _resample(P: np.ndarray, k: int, cache=None) -> np.ndarray:
    """Return k points of polyline P (p, 3) at equal fractions of its length."""
    key = (id(P), k)
    if cache is not None and key in cache and cache[key][0] is P:
        return cache[key][1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], k)
    out = np.stack([np.interp(u, s, P[:, j]) for j in range(3)], axis=1)
    if cache is not None:
        cache[key] = (P, out)  # P held too, so that its id is not reused meanwhile
    return out


def _lattice(
    cost: PathCost,
    cells: int,
    layers: int,
    margin: float,
    threat_margin: float,
    follow_terrain: bool,
) -> Lattice:
    """Build the corridor graph of one lattice (absolute or terrain-following layers)."""
    s = cost.scenario
    lo, hi = s.bounds_min, s.bounds_max
    nx = ny = int(cells)
    nz = int(layers)
    xs = np.linspace(lo[0], hi[0], nx)
    ys = np.linspace(lo[1], hi[1], ny)
    zs = np.linspace(lo[2], hi[2], nz)
    # Terrain on the half-step grid: lattice columns at even indices, edge midpoints between.
    hx = np.linspace(lo[0], hi[0], 2 * nx - 1)
    hy = np.linspace(lo[1], hi[1], 2 * ny - 1)
    HX, HY = np.meshgrid(hx, hy, indexing='ij')
    # The ground the lattice must clear (world/: for a grid the highest on each tile).
    high, low = s.terrain.lattice_heights(hx, hy)  # (2nx-1, 2ny-1) x 2
    ground = high + s.clearance + margin
    band = np.zeros(HX.shape)  # threat-band cost
    if s.n_effective_threats:
        dd = np.hypot(HX[..., None] - s.effective_threats_x, HY[..., None] - s.effective_threats_y)
        reach = s.effective_threats_radius + s.uav_diameter
        blocked2 = np.any(dd <= reach + threat_margin, axis=-1)
        band = np.clip(reach + s.safety_margin - dd, 0.0, s.safety_margin).sum(axis=-1)
        band *= cost.threat_weight
    else:
        blocked2 = np.zeros(HX.shape, dtype=bool)
    # free at half-grid (i2, j2, zk): z above ground and outside threats
    if follow_terrain:
        g = ground[::2, ::2]  # (nx, ny)
        frac = (np.arange(nz) / (nz - 1)) ** 2
        Z = g[..., None] + (hi[2] - g)[..., None] * frac  # (nx, ny, nz)
        free = (Z <= hi[2]) & ~blocked2[::2, ::2][..., None]
        if s.max_height_agl > 0:  # and stay under the ceiling
            free &= Z <= (low[::2, ::2] + s.max_height_agl - margin)[..., None]
    else:
        zfree = zs[None, None, :] >= ground[..., None]  # (2nx-1, 2ny-1, nz)
        if s.max_height_agl > 0:  # and stay under the ceiling
            zfree &= zs[None, None, :] <= (low + s.max_height_agl - margin)[..., None]
        zfree &= ~blocked2[..., None]
        free = zfree[::2, ::2]  # (nx, ny, nz)
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    step = np.array([xs[1] - xs[0], ys[1] - ys[0], zs[1] - zs[0]])
    rows, cols, wts = [], [], []
    # The loop below and the graph's assembly in one compiled pass (kernels.compiled_graph):
    # the same graph, bit for bit.
    compiled = kernels.compiled_graph() if follow_terrain else None
    for dx, dy, dz in OFFSETS if compiled is None else ():
        sx = slice(max(0, -dx), nx - max(0, dx))
        sy = slice(max(0, -dy), ny - max(0, dy))
        sz = slice(max(0, -dz), nz - max(0, dz))
        tx = slice(sx.start + dx, sx.stop + dx)
        ty = slice(sy.start + dy, sy.stop + dy)
        tz = slice(sz.start + dz, sz.stop + dz)
        ok = free[sx, sy, sz] & free[tx, ty, tz]
        # midpoint column on the half grid; midpoint altitude between two layers: both
        # layers must clear the midpoint's ground (conservative).
        mx = slice(2 * sx.start + dx, 2 * sx.stop + dx - 1, 2)
        my = slice(2 * sy.start + dy, 2 * sy.stop + dy - 1, 2)
        if follow_terrain:
            Za, Zb = Z[sx, sy, sz], Z[tx, ty, tz]
            ok &= np.minimum(Za, Zb) >= ground[mx, my][..., None]
            ok &= ~blocked2[mx, my][..., None]
            h = np.hypot(step[0] * dx, step[1] * dy)
            length = np.sqrt(h * h + (Zb - Za) ** 2)[ok]
        else:
            mid = zfree[mx, my]  # (.., .., nz)
            ok &= mid[:, :, sz] & mid[:, :, tz]
            length = float(np.linalg.norm(step * (dx, dy, dz)))
        a = idx[sx, sy, sz][ok]
        b = idx[tx, ty, tz][ok]
        rows.append(a)
        cols.append(b)
        # Length times (1 + the threat band, averaged over ends and midpoint), as the cost.
        expo = (band[::2, ::2][sx, sy] + 2.0 * band[mx, my] + band[::2, ::2][tx, ty]) / 4.0
        expo = np.broadcast_to(expo[..., None], ok.shape)[ok]
        wts.append(length * (1.0 + expo))
    n_nodes = nx * ny * nz
    start, goal = cost.start, cost.goal
    # Start and goal join the lattice through straight links to the free nodes of the
    # nearest columns (within one cell) whose link clears the ground at its midpoint.
    S, G = n_nodes, n_nodes + 1
    if follow_terrain:
        XX, YY = np.meshgrid(xs, ys, indexing='ij')
        coords = np.stack(
            [np.broadcast_to(XX[..., None], Z.shape), np.broadcast_to(YY[..., None], Z.shape), Z],
            axis=-1,
        ).reshape(-1, 3)
        # A node's vertical reach: the spacing of its layer (it grows upwards).
        dZ = np.diff(Z, axis=-1)
        reach_z = np.concatenate([dZ, dZ[..., -1:]], axis=-1).ravel()
    else:
        coords = np.stack(np.meshgrid(xs, ys, zs, indexing='ij'), axis=-1).reshape(-1, 3)
        reach_z = None
    for node, p in ((S, start), (G, goal)):
        near = _near(coords, p, step, 1.0001, reach_z) & free.ravel()
        near = np.flatnonzero(near)
        if not near.size:
            near = np.flatnonzero(_near(coords, p, step, 2.0001, reach_z) & free.ravel())
        if near.size:
            m = (coords[near] + p) / 2
            okm = m[:, 2] >= s.terrain_height(m[:, 0], m[:, 1]) + s.clearance
            near = near[okm]
        rows.append(np.full(near.size, node))
        cols.append(near)
        # Length times (1 + the band at the ends and the midpoint), as the lattice's edges.
        ends = (
            _band(s, cost.threat_weight, coords[near]) + _band(s, cost.threat_weight, p[None])
        ) / 4.0
        mids = _band(s, cost.threat_weight, (coords[near] + p) / 2) / 2.0
        wts.append(np.linalg.norm(coords[near] - p, axis=1) * (1.0 + ends + mids))
    if compiled is not None:
        # The 26 directions in the order of their index offsets: each row's columns sorted.
        delta = OFFSETS @ np.array([ny * nz, nz, 1])
        order = np.argsort(np.concatenate([delta, -delta]), kind='stable').astype(np.intp)
        hs = np.array([np.hypot(step[0] * dx, step[1] * dy) for dx, dy, _ in OFFSETS])
        links = []
        for k in (-2, -1):  # the start's links, then the goal's: (n_nodes,), NaN for none
            link = np.full(n_nodes, np.nan)
            link[cols[k]] = wts[k]
            links.append(link)
        indptr, indices, data = compiled(
            free,
            Z,
            ground,
            blocked2,
            band,
            np.ascontiguousarray(OFFSETS, dtype=np.intp),
            hs,
            order,
            *links,
        )
        graph = csr_matrix((data, indices, indptr), shape=(n_nodes + 2, n_nodes + 2))
    else:
        r = np.concatenate(rows)
        c = np.concatenate(cols)
        w = np.concatenate(wts)
        graph = coo_matrix(
            (np.concatenate([w, w]), (np.concatenate([r, c]), np.concatenate([c, r]))),
            shape=(n_nodes + 2, n_nodes + 2),
        ).tocsr()  # both directions
    return Lattice(
        graph=graph,
        coords=np.vstack([coords, start, goal]),
        shape=(nx, ny, nz),
        cell=float(max(step[0], step[1])),
    )


def _band(s, weight: float, X: np.ndarray) -> np.ndarray:
    """Return the threat band (its depth summed over the threats, times weight) at X (k, 3)."""
    if not s.n_effective_threats:
        return np.zeros(len(X))
    d = np.hypot(X[:, 0, None] - s.effective_threats_x, X[:, 1, None] - s.effective_threats_y)
    reach = s.effective_threats_radius + s.uav_diameter
    return weight * np.clip(reach + s.safety_margin - d, 0.0, s.safety_margin).sum(axis=1)


def _near(coords, p, step, k, reach_z):
    """Nodes within k cells of p: (nodes,) bool; vertically within k layer steps."""
    d = np.abs(coords - p)
    ok = (d[:, 0] <= step[0] * k) & (d[:, 1] <= step[1] * k)
    return ok & (d[:, 2] <= (step[2] if reach_z is None else reach_z) * k)


def _chain(pred, src, v) -> list:
    """Nodes from src to v along a predecessor array."""
    out = [int(v)]
    while out[-1] != src:
        out.append(int(pred[out[-1]]))
    return out[::-1]


def corridor_waypoints(
    cost: PathCost, corridor: Corridor, bends: bool = True, repair: bool = True
) -> np.ndarray:
    """
    Return the waypoints (3n,) whose spline is closest (least squares) to the corridor.

    The spline's M samples are matched to points of the corridor: with ``bends`` (the
    default) through the piecewise-linear map of ``bend_anchors``, which puts each bend of
    the corridor at the parameter where one waypoint pulls hardest, so that the spline
    turns where the corridor does (a narrow diagonal gap stays within its reach); without,
    evenly by arc length. With ``repair`` (the default) the fit is then pushed clear of
    what it cuts into (``repair_fit``): a spline of few waypoints cuts the corridor's
    corners, and a corridor that hugs a ridge or threads a gap between hills is lost to the
    search if its fit starts deep in the terrain.
    """
    traj = cost.trajectory
    P = corridor.points
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.linspace(0.0, 1.0, traj.samples)
    if bends:
        knots_u, knots_s = bend_anchors(P, traj.n, _cell(cost))
        su = np.interp(u, knots_u, knots_s)
    else:
        su = u * s[-1]
    Qc = np.stack([np.interp(su, s, P[:, j]) for j in range(3)], axis=1)  # (M, 3)
    W, *_ = np.linalg.lstsq(traj.inner_basis, Qc - traj.offset, rcond=None)
    W = np.minimum(np.maximum(W.ravel(), cost.lb), cost.ub)
    return repair_fit(cost, W, Qc) if repair else W


# repair_fit: at most this many refits; the clearance it aims for above the terrain +
# clearance and outside R + D, in lattice margins (find_corridors' ``margin``, 1.0).
REPAIR_ITERATIONS = 12
REPAIR_LIFT = 1.0


def repair_fit(cost: PathCost, W: np.ndarray, Qc: np.ndarray) -> np.ndarray:
    """
    Push a least-squares fit W (3n,) of targets Qc (M, 3) clear of terrain and threats.

    Each round samples the fit's spline, moves the target of every sample that is below
    terrain + clearance + REPAIR_LIFT up by its deficit, of one inside a threat's R + D +
    REPAIR_LIFT out radially by its deficit, of one above the ceiling down, and fits
    again; the targets keep what they were moved, so the fit is pushed out further where
    it still cuts in (a projection onto the free space, in the spline's few degrees of
    freedom). Returns the cheapest of the fits by ``cost`` (W itself if none is cheaper).
    """
    s = cost.scenario
    B = cost.trajectory.B
    pinv = cost.trajectory.inner_pinv
    off = cost.trajectory.offset
    reach = s.effective_threats_radius + s.uav_diameter + REPAIR_LIFT
    T = np.array(Qc, dtype=float)
    fits = [W]
    kernel = kernels.compiled_repair() if s.terrain_source == 'hills' else None
    if kernel is not None:  # the loop below compiled: the same fits, to rounding
        t = s.terrain
        out, k = kernel(
            B,
            np.asarray(cost.start, dtype=float),
            np.asarray(cost.goal, dtype=float),
            np.asarray(W, dtype=float),
            pinv,
            off,
            T,
            *(np.asarray(a, dtype=float) for a in (t.x, t.y, t.sx, t.sy, t.h)),
            s.clearance + REPAIR_LIFT,
            s.max_height_agl - REPAIR_LIFT if s.max_height_agl > 0 else math.inf,
            s.effective_threats_x,
            s.effective_threats_y,
            reach,
            cost.lb,
            cost.ub,
            REPAIR_ITERATIONS,
        )
        fits = list(out[:k])
    for _ in range(REPAIR_ITERATIONS if kernel is None else 0):
        Q = B @ np.vstack([cost.start, fits[-1].reshape(-1, 3), cost.goal])
        z, gx, gy = s.terrain.height_gradient(Q[:, 0], Q[:, 1])
        # Below the ground: out along the terrain's normal (-gx, -gy, 1), by the distance
        # to the surface at first order (deficit / (1 + |grad|^2) times the normal): up
        # over a gentle crest, sideways off a steep valley wall.
        deficit = np.maximum(z + s.clearance + REPAIR_LIFT - Q[:, 2], 0.0)
        deficit /= 1.0 + gx * gx + gy * gy
        push = np.stack([-gx * deficit, -gy * deficit, deficit], axis=1)
        if s.max_height_agl > 0:
            push[:, 2] -= np.maximum(Q[:, 2] - (z + s.max_height_agl - REPAIR_LIFT), 0.0)
        if s.n_effective_threats:
            dx = Q[:, 0, None] - s.effective_threats_x
            dy = Q[:, 1, None] - s.effective_threats_y
            d = np.hypot(dx, dy)
            out = np.maximum(reach - d, 0.0) / np.maximum(d, 1e-9)
            push[:, 0] += (out * dx).sum(axis=1)
            push[:, 1] += (out * dy).sum(axis=1)
        if not push.any():
            break
        T += push
        fits.append(np.minimum(np.maximum((pinv @ (T - off)).ravel(), cost.lb), cost.ub))
    if len(fits) == 1:
        return W
    return fits[int(np.argmin(cost(np.stack(fits))))]


def greville(n_waypoints: int) -> np.ndarray:
    """Return the Greville abscissae (n + 2,) of the spline's control points in u."""
    n_ctrl = int(n_waypoints) + 2
    k = min(3, n_ctrl - 1)
    t = clamped_knots(n_ctrl, k)
    k1 = k + 1
    return np.array([t[j:][1:k1].mean() for j in range(n_ctrl)])


def bend_anchors(P: np.ndarray, n: int, tol: float):
    """
    Map the spline's parameter u onto the corridor's arc length s: knots (u, s), (n + 2,).

    The corridor's bends (``corridor_bends``; the sharpest n if there are more) are tied to
    waypoints, each bend to the waypoint whose Greville abscissa is nearest to the bend's
    share of the length, in order; between two tied points the map is linear, so that the
    waypoints that are not tied are spread along the legs in proportion, and with no bend
    the map is s = u L (even by arc length).
    """
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    L = float(s[-1])
    xi = greville(n)
    idx, turn = corridor_bends(P, tol)
    if len(idx) > n:  # keep the n sharpest, in order
        idx = np.sort(idx[np.argsort(-turn, kind='stable')[:n]])
    tied_u, tied_s = [0.0], [0.0]
    j = 0  # last waypoint index used
    m = len(idx)
    for i, v in enumerate(idx):
        share = s[v] / L if L > 0 else 0.0
        lo, hi = j + 1, n - (m - 1 - i)  # leave room for the bends after it
        cand = np.arange(lo, hi + 1)
        j = int(cand[np.argmin(np.abs(xi[cand] - share))])
        tied_u.append(float(xi[j]))
        tied_s.append(float(s[v]))
    tied_u.append(1.0)
    tied_s.append(L)
    return np.array(tied_u), np.array(tied_s)


def corridor_bends(P: np.ndarray, tol: float):
    """
    Return the corridor's bends: vertex indices of P (b,) and their turns in degrees (b,).

    P is simplified (Ramer-Douglas-Peucker at ``tol``, about one lattice cell, so that the
    lattice's staircase does not count); a kept vertex is a bend where the direction
    turns by more than TURN_DEGREES.
    """
    keep = _simplify(P, tol)
    V = np.diff(P[keep], axis=0)
    good = np.linalg.norm(V, axis=1) > 0
    keep = np.concatenate([keep[:-1][good], keep[-1:]])
    V = V[good]
    if len(V) < 2:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    U = V / np.linalg.norm(V, axis=1)[:, None]
    turn = np.degrees(np.arccos(np.clip((U[:-1] * U[1:]).sum(axis=1), -1.0, 1.0)))
    bend = turn > TURN_DEGREES
    return keep[1:-1][bend], turn[bend]


def _cell(cost: PathCost) -> float:
    """Return one lattice cell of the default lattice: the bends' tolerance."""
    lo, hi = cost.scenario.bounds_min, cost.scenario.bounds_max
    return float(np.max((hi - lo)[:2])) / 27.0


# planner.waypoints: 0 picks n = clip(2 + turns, AUTO_MIN, AUTO_MAX) (route_waypoints).
AUTO_MIN, AUTO_MAX = 5, 15
TURN_DEGREES = 20.0


def route_waypoints(cost: PathCost) -> int:
    """
    Return the number of waypoints that fits the route: 2 + the shortest corridor's turns.

    The shortest corridor of the lattice search is simplified (Ramer-Douglas-Peucker, one
    lattice cell of tolerance, so that the lattice's staircase is not counted), and each
    vertex where its direction turns by more than TURN_DEGREES counts once
    (``corridor_bends``); a spline needs about one waypoint per turn plus one at each end
    to follow it. Clipped to [AUTO_MIN, AUTO_MAX]; AUTO_MIN when no corridor is found.
    """
    corridors = find_corridors(cost, count=1, examine=0)
    if not corridors:
        return AUTO_MIN
    turns = len(corridor_bends(corridors[0].points, _cell(cost))[0])
    return int(np.clip(2 + turns, AUTO_MIN, AUTO_MAX))


def _simplify(P: np.ndarray, tol: float) -> np.ndarray:
    """Return the vertices of P (p, 3) that Ramer-Douglas-Peucker keeps at ``tol``."""
    keep = np.zeros(len(P), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(P) - 1)]
    while stack:
        a, b = stack.pop()
        if b <= a + 1:
            continue
        d = P[b] - P[a]
        n = float(np.linalg.norm(d))
        a1 = a + 1
        rel = P[a1:b] - P[a]
        if n > 0:
            dist = np.linalg.norm(rel - np.outer(rel @ d / (n * n), d), axis=1)
        else:
            dist = np.linalg.norm(rel, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.flatnonzero(keep)
