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
An informed start: several distinct free-space corridors from a coarse graph search.

A lattice of ``cells`` x ``cells`` columns (over the box's x-y extent) and ``layers``
altitudes covers the box. A node is free when it is at least clearance + margin above the
terrain (the terrain's ``lattice_heights``: for a grid the highest ground of the node's
tile), under the ceiling if there is one, and farther than R_k + D + threat_margin from
every threat axis; an edge of the 26-neighbour lattice is kept when both its ends and its
midpoint are free. Its weight is its length times one plus the threat band (ends and
midpoint), as in the path cost.
Dijkstra's algorithm runs twice (scipy.sparse.csgraph), from the start's and the goal's
lattice nodes; every node v then has the length ``d_s(v) + d_g(v)`` of the shortest path
through it. Corridors are picked greedily by that length (the first is the shortest path):
a node becomes the via point of a new corridor when it is farther than ``separation`` from
every corridor already picked, and its path at most ``stretch`` times the shortest. So the
corridors pass on different sides of hills and threats, or over rather than around.

Each corridor is turned into the spline's n waypoints by least squares: the control
points whose sampled spline is closest to the corridor resampled evenly by arc length.
"""

from dataclasses import dataclass
from typing import List, Tuple

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ..path.cost import PathCost


@dataclass(frozen=True)
class Corridor:
    """One corridor: its lattice polyline (start to goal) and its length."""

    points: np.ndarray     # (p, 3) start, lattice nodes, goal
    length: float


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


def find_corridors(cost: PathCost, count: int = 4, cells: int = 28, layers: int = 14,
                   margin: float = 1.0, threat_margin: float = 0.3, separation: float = 0.12,
                   stretch: float = 1.6, follow_terrain: bool = False) -> List[Corridor]:
    """
    Up to ``count`` distinct corridors from cost.start to cost.goal; [] if boxed in.

    ``separation`` is a fraction of the start-goal distance; ``stretch`` bounds a
    corridor's length against the shortest one. With ``follow_terrain`` the layers are
    heights above the ground instead of absolute altitudes: layer k of a column is at
    ``g + (top - g) (k / (layers - 1))^2``, g the column's ground + clearance + margin, so
    the lowest layer follows the terrain through passes and valleys and the layers are
    densest near the ground.
    """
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
    high, low = s.terrain.lattice_heights(hx, hy)                    # (2nx-1, 2ny-1) x 2
    ground = high + s.clearance + margin
    band = np.zeros(HX.shape)                                        # threat-band cost
    if s.n_effective_threats:
        dd = np.hypot(HX[..., None] - s.effective_threats_x,
                      HY[..., None] - s.effective_threats_y)
        reach = s.effective_threats_radius + s.uav_diameter
        blocked2 = np.any(dd <= reach + threat_margin, axis=-1)
        band = np.clip(reach + s.safety_margin - dd, 0.0, s.safety_margin).sum(axis=-1)
        band *= cost.threat_weight
    else:
        blocked2 = np.zeros(HX.shape, dtype=bool)
    # free at half-grid (i2, j2, zk): z above ground and outside threats
    if follow_terrain:
        g = ground[::2, ::2]                                         # (nx, ny)
        frac = (np.arange(nz) / (nz - 1)) ** 2
        Z = g[..., None] + (hi[2] - g)[..., None] * frac             # (nx, ny, nz)
        free = (Z <= hi[2]) & ~blocked2[::2, ::2][..., None]
        if s.max_height_agl > 0:                 # and stay under the ceiling
            free &= Z <= (low[::2, ::2] + s.max_height_agl - margin)[..., None]
    else:
        zfree = zs[None, None, :] >= ground[..., None]               # (2nx-1, 2ny-1, nz)
        if s.max_height_agl > 0:                 # and stay under the ceiling
            zfree &= zs[None, None, :] <= (low + s.max_height_agl - margin)[..., None]
        zfree &= ~blocked2[..., None]
        free = zfree[::2, ::2]                                       # (nx, ny, nz)
    idx = np.arange(nx * ny * nz).reshape(nx, ny, nz)
    step = np.array([xs[1] - xs[0], ys[1] - ys[0], zs[1] - zs[0]])
    rows, cols, wts = [], [], []
    for dx, dy, dz in OFFSETS:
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
            mid = zfree[mx, my]                                      # (.., .., nz)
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
        coords = np.stack([np.broadcast_to(XX[..., None], Z.shape),
                           np.broadcast_to(YY[..., None], Z.shape), Z], axis=-1).reshape(-1, 3)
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
        wts.append(np.linalg.norm(coords[near] - p, axis=1))
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    w = np.concatenate(wts)
    graph = coo_matrix((w, (r, c)), shape=(n_nodes + 2, n_nodes + 2)).tocsr()
    dist, pred = dijkstra(graph, directed=False, indices=[S, G], return_predecessors=True)
    total = dist[0] + dist[1]
    best = total[G]
    if not np.isfinite(best):
        return []
    allc = np.vstack([coords, start, goal])
    sep = separation * float(np.linalg.norm(goal - start))
    order = np.argsort(total[:n_nodes], kind='stable')
    order = order[total[order] <= stretch * best]
    picked: List[Tuple[np.ndarray, float]] = []
    taken = np.zeros((0, 3))
    for v in np.concatenate([[G], order]):
        if len(picked) >= count:
            break
        if taken.size and np.min(np.linalg.norm(taken - allc[v], axis=1)) <= sep:
            continue
        path = _chain(pred[0], S, v)
        if v != G:
            path = path + _chain(pred[1], G, v)[::-1][1:]
        pts = allc[path]
        picked.append((pts, float(total[v])))
        taken = np.vstack([taken, _densify(pts, sep / 2)])
    return [Corridor(points=p, length=L) for p, L in picked]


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


def _densify(P, step):
    """Points along polyline P at most ``step`` apart (its vertices included)."""
    out = [P[:1]]
    for a, b in zip(P[:-1], P[1:]):
        k = max(int(np.ceil(np.linalg.norm(b - a) / max(step, 1e-9))), 1)
        out.append(a + (b - a) * (np.arange(1, k + 1) / k)[:, None])
    return np.vstack(out)


def corridor_waypoints(cost: PathCost, corridor: Corridor) -> np.ndarray:
    """Return the waypoints (3n,) whose spline is closest (least squares) to the corridor."""
    traj = cost.trajectory
    P = corridor.points
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.linspace(0.0, s[-1], traj.samples)
    Qc = np.stack([np.interp(u, s, P[:, j]) for j in range(3)], axis=1)   # (M, 3)
    Bi = traj.B[:, 1:-1]
    off = np.outer(traj.B[:, 0], cost.start) + np.outer(traj.B[:, -1], cost.goal)
    W, *_ = np.linalg.lstsq(Bi, Qc - off, rcond=None)
    return np.minimum(np.maximum(W.ravel(), cost.lb), cost.ub)


# planner.waypoints: 0 picks n = clip(2 + turns, AUTO_MIN, AUTO_MAX) (route_waypoints).
AUTO_MIN, AUTO_MAX = 5, 15
TURN_DEGREES = 20.0


def route_waypoints(cost: PathCost) -> int:
    """
    Return the number of waypoints that fits the route: 2 + the shortest corridor's turns.

    The shortest corridor of the lattice search is simplified (Ramer-Douglas-Peucker, one
    lattice cell of tolerance, so that the lattice's staircase is not counted), and each
    vertex where its direction turns by more than TURN_DEGREES counts once; a spline needs
    about one waypoint per turn plus one at each end to follow it. Clipped to
    [AUTO_MIN, AUTO_MAX]; AUTO_MIN when no corridor is found.
    """
    corridors = find_corridors(cost, count=1)
    if not corridors:
        return AUTO_MIN
    P = corridors[0].points
    lo, hi = cost.scenario.bounds_min, cost.scenario.bounds_max
    tol = float(np.max((hi - lo)[:2])) / 27.0                    # one lattice cell
    keep = _simplify(P, tol)
    V = np.diff(P[keep], axis=0)
    V = V[np.linalg.norm(V, axis=1) > 0]
    if len(V) < 2:
        return AUTO_MIN
    U = V / np.linalg.norm(V, axis=1)[:, None]
    cos = np.clip((U[:-1] * U[1:]).sum(axis=1), -1.0, 1.0)
    turns = int(np.sum(np.degrees(np.arccos(cos)) > TURN_DEGREES))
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
        rel = P[a + 1:b] - P[a]
        if n > 0:
            dist = np.linalg.norm(rel - np.outer(rel @ d / (n * n), d), axis=1)
        else:
            dist = np.linalg.norm(rel, axis=1)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            keep[a + 1 + k] = True
            stack += [(a, a + 1 + k), (a + 1 + k, b)]
    return np.flatnonzero(keep)
