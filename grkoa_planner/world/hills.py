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
Gaussian-hill terrain (docs/ALGORITHMS.md, the seed's form).

The ground is::

    z(x, y) = sum_i h_i exp(-((x - x_i) / sx_i)^2 - ((y - y_i) / sy_i)^2)

The curvature of one hill along any horizontal line is bounded by its height, its spread
and the distance from its centre (``_psi_envelope``), so a bound on |d^2 z / ds^2| over a
region is the sum over the hills of each one's bound at its nearest distance to the
region. Two such bounds are used:

- ``curvature_bound``: one number over the whole box (a lattice of cells, each hill taken
  at its nearest possible distance to each cell): the paper mode's objective keeps it, so
  that its results stay those of the published experiment;
- ``local_curvature(A, D)``: one number per segment, each hill taken at its exact nearest
  distance to the segment. A narrow hill then costs only the segments near it.

``segment_extremes`` proves every point of every segment clear (or finds a point that is
not) by bisection: on a piece of a segment, the deficit g (ground + floor - z, or
z - ground - ceiling) is bounded from above by three quadratics, the chord bound
``max(g0, g1) + K w^2 / 8`` and a Taylor bound from each end ``g0 + g0' t + K t^2 / 2``
(K the piece's local curvature bound in the segment's parameter). The Taylor bound proves
the pieces next to a start or goal validated at clearance exactly (g0 = 0), which no chord
bound can; a piece neither proven nor violated is split in two.
"""

import math
from typing import Dict, Tuple

import numpy as np

from .geometry import terrain_deficits
from .terrain import SegmentExtremes, Terrain, TOLERANCE
from ..limits import CURVATURE_WORK

# The work of the curvature bound is bounded by limits.CURVATURE_WORK (cell-hill pairs);
# its chunks (elements per array) keep it in memory whatever the box and the hills; the
# node's resource budget charges the same work (ros/requests.py).
CURVATURE_CHUNK = 1 << 20
# The curvature lattice: cells of max(MIN_STEP, smallest spread / SPREAD_CELLS), widened
# while cells x hills exceed CURVATURE_WORK.
MIN_STEP = 0.5
SPREAD_CELLS = 16.0
# Spacing of the paper mode's verdict points, whose margin its objective adds (cost.py).
PAPER_VERDICT_SPACING = 0.05
# Bisection of segment_extremes: at most this many rounds (pieces of 2^-60 of a segment)
# and this many open pieces at once; a piece still open is a violation (fail closed).
MAX_ROUNDS = 60
MAX_PIECES = 1 << 20
# The least clearance (and, with a ceiling, the greatest height) that segment_extremes
# reports: to this much (the verdict itself is not affected).
REPORT_TOLERANCE = 1e-3
# Cells per side of the coarse curvature map of the objective's local margins.
MAP_CELLS = 64
# Points per block of the fast height function.
HEIGHT_CHUNK = 1024


class HillTerrain(Terrain):
    """A sum of Gaussian hills over a box; the arrays are (Kh,) and validated by Scenario."""

    kind = 'hills'

    def __init__(self, x, y, height, spread_x, spread_y, bounds_min, bounds_max):
        self.x, self.y, self.h = x, y, height
        self.sx, self.sy = spread_x, spread_y
        self.bounds_min = np.asarray(bounds_min, dtype=float)
        self.bounds_max = np.asarray(bounds_max, dtype=float)
        self._curvature = None
        self._map = None
        smin = np.minimum(spread_x, spread_y)
        self._weight = height / smin**2  # (Kh,) h c
        self._smin = smin

    @property
    def n_hills(self) -> int:
        return int(self.x.size)

    # ---- points -------------------------------------------------------------------------
    def height(self, x, y) -> np.ndarray:
        """Ground z at points (x, y) of any matching shape; vectorised over hills."""
        x = np.asarray(x, dtype=float)[..., None]
        y = np.asarray(y, dtype=float)[..., None]
        u = (x - self.x) / self.sx
        v = (y - self.y) / self.sy
        return np.exp(-(u * u) - v * v) @ self.h

    def height_gradient(self, x, y):
        """
        Ground z and its x, y derivatives at points (x, y): three arrays of their shape.

        From the differences (x - x0) / sx, as ``height``: the product form of the hot path
        (``height_function``) loses digits to cancellation for a narrow hill far from the
        origin (its x^2 / sx^2 terms), which a verdict at 1e-9 cannot afford.
        """
        x = np.asarray(x, dtype=float)[..., None]
        y = np.asarray(y, dtype=float)[..., None]
        u = (x - self.x) / self.sx
        v = (y - self.y) / self.sy
        g = np.exp(-(u * u) - v * v)  # (..., Kh)
        return (
            g @ self.h,
            (g * u) @ (-2.0 * self.h / self.sx),
            (g * v) @ (-2.0 * self.h / self.sy),
        )

    def product_form(self):
        """
        Return (expo (5, Kh), moments (Kh, 5)): the hills as two small matrices.

        Hill j at (x, y) is exp(F expo[:, j]) with F = (x^2, x, y^2, y, 1); the height is
        the sum of these times moments[:, 0], and with moments' other columns, the
        gradient is 2 (S_2 - x S_1, S_4 - y S_3) (``gradient_function``).
        """
        ax, ay = 1.0 / self.sx**2, 1.0 / self.sy**2
        hx, hy, hh = self.x, self.y, self.h
        expo = np.stack(
            [-ax, 2 * ax * hx, -ay, 2 * ay * hy, -(ax * hx**2 + ay * hy**2)]
        )  # (5, Kh)
        moments = np.stack([hh, hh * ax, hh * ax * hx, hh * ay, hh * ay * hy], axis=1)
        return expo, moments

    def gradient_function(self):
        """
        Return the product form of heights and gradients (the refinement's hot loop).

        Each hill's exponent is linear in (x^2, x, y^2, y, 1), and its x-derivative is
        -2 a (x - x0) times the hill: so heights and both gradients are two small matrix
        products, (p, 5) @ (5, Kh) and (p, Kh) @ (Kh, 5). Faster than height_gradient, but
        it loses digits for a narrow hill far from the origin: for proposals, not verdicts.
        The features (x^2, x, y^2, y, 1) go into a buffer of the returned function's own,
        so the function is not to be shared between threads (each objective makes its own).
        """
        expo, moments = self.product_form()
        features: Dict[int, np.ndarray] = {}  # (p, 5) buffers by p, last column ones: its own

        def gradient(x, y):
            F = features.get(x.shape[0])
            if F is None:
                F = features[x.shape[0]] = np.ones((x.shape[0], 5))
            np.multiply(x, x, out=F[:, 0])
            F[:, 1] = x
            np.multiply(y, y, out=F[:, 2])
            F[:, 3] = y
            E = F @ expo  # (p, Kh)
            np.exp(E, out=E)
            S = E @ moments  # (p, 5)
            return S[:, 0], 2.0 * (S[:, 2] - x * S[:, 1]), 2.0 * (S[:, 4] - y * S[:, 3])

        return gradient

    def height_function(self):
        """Return the product form of the heights, with its own buffers (_HillHeights)."""
        return _HillHeights(self)

    # ---- curvature ----------------------------------------------------------------------
    @property
    def curvature_bound(self) -> float:
        """
        Upper bound on |d^2 z / ds^2| along any horizontal line, over the whole box.

        For one hill h g(u, v), g = exp(-(u^2 + v^2)), u = (x - x0)/sx, v = (y - y0)/sy, the
        second derivative along a unit direction is h c g (4 (u a + v b)^2 - 2 c') with
        a^2 + b^2 = c' <= c = 1 / min(sx, sy)^2, so its size is at most h c psi(r), where
        psi(r) = exp(-r^2) max(2, 4 r^2 - 2) and r^2 = u^2 + v^2. The bound of the sum is
        the maximum over the box of sum_i h_i c_i psi_hat(r_i), where psi_hat is psi's
        non-increasing envelope; it is taken over grid cells, each hill evaluated at the
        cell's nearest possible distance (centre distance minus the cell's half-diagonal),
        so it is a true upper bound and not a sampled estimate.

        The cells are ``curvature_step`` wide; the rows of cells are taken in chunks of at
        most CURVATURE_CHUNK cell-hill pairs, so that time and memory stay bounded.
        """
        if self._curvature is None:
            self._curvature = self._compute_curvature()
        return self._curvature

    def curvature_step(self) -> float:
        """
        Return the curvature lattice's cell width: from the hills' spreads, widened.

        max(MIN_STEP, smallest spread / SPREAD_CELLS), times 1.25 until cells x hills fit
        in CURVATURE_WORK (a looser bound, still an upper one).
        """
        smallest = float(self._smin.min()) if self.n_hills else 0.0
        return curvature_step(self.bounds_min, self.bounds_max, smallest, self.n_hills)

    def setup_work(self, bounds_min=None, bounds_max=None) -> float:
        """Cell-hill pairs of the curvature bound (at most CURVATURE_WORK)."""
        return _cells(self.bounds_min, self.bounds_max, self.curvature_step()) * self.n_hills

    def _compute_curvature(self) -> float:
        if not self.n_hills:
            return 0.0
        lo, hi = self.bounds_min, self.bounds_max
        step = self.curvature_step()
        gx = np.arange(lo[0] + step / 2, hi[0] + step, step)
        gy = np.arange(lo[1] + step / 2, hi[1] + step, step)
        smin = self._smin  # (Kh,)
        weight = self.h / smin**2  # (Kh,)
        rows = max(1, CURVATURE_CHUNK // (gx.size * self.n_hills))
        best = -np.inf
        for a in range(0, gy.size, rows):
            X, Y = np.meshgrid(gx, gy[a:][:rows])  # cell centres
            r = np.sqrt(
                ((X[..., None] - self.x) / self.sx) ** 2 + ((Y[..., None] - self.y) / self.sy) ** 2
            )
            r = np.maximum(r - (step / np.sqrt(2)) / smin, 0.0)  # nearest in the cell
            best = max(best, float((_psi_envelope(r) @ weight).max()))
        return best

    def local_curvature(self, A: np.ndarray, D: np.ndarray) -> np.ndarray:
        """
        Bound on |d^2 z / ds^2| along each segment A + t D, t in [0, 1]: (S,).

        A, D are (2, S) (x and y planes). Each hill is taken at its exact nearest distance
        to the segment in its own scaled coordinates (u, v), where the segment is still a
        segment; the hills are summed in blocks so that memory stays bounded.
        """
        S = A.shape[1]
        out = np.zeros(S)
        if not self.n_hills or not S:
            return out
        block = max(1, CURVATURE_CHUNK // S)
        for a in range(0, self.n_hills, block):
            k = slice(a, a + block)
            sx, sy = self.sx[k, None], self.sy[k, None]
            u = (A[0] - self.x[k, None]) / sx  # (k, S): the start, scaled per hill
            v = (A[1] - self.y[k, None]) / sy
            du, dv = D[0] / sx, D[1] / sy  # (k, S): the step
            DD = du * du
            DD += dv * dv
            t = u * du
            t += v * dv
            np.negative(t, out=t)
            t /= np.maximum(DD, 1e-300)
            np.maximum(t, 0.0, out=t)  # clipped to [0, 1]
            np.minimum(t, 1.0, out=t)
            du *= t
            u += du
            dv *= t
            v += dv
            r = np.hypot(u, v, out=u)  # (k, S)
            out += self._weight[k] @ _psi_envelope(r)
        return out

    def path_curvature(self, P: np.ndarray) -> float:
        """Return the largest local curvature bound over the segments of P (M, 3)."""
        P = np.asarray(P, dtype=float)
        if len(P) < 2:
            return 0.0
        return float(self.local_curvature(P[:-1, :2].T, np.diff(P[:, :2], axis=0).T).max())

    # ---- the objective ------------------------------------------------------------------
    def cost_deficits(
        self, heights, Q, dQ, h2, seg_len, floor, spacing, ceiling=0.0, paper=False, kappa=None
    ):
        """
        Margin-proven deficits (geometry.terrain_deficits) for the floor and the ceiling.

        ``paper``: the whole box's curvature bound on every segment, and ``floor`` raised
        by the margin of the paper mode's verdict (its points 0.05 apart), exactly as the
        published experiment ran. Otherwise each segment that the global bound cannot prove
        clear gets its own local bound. The start and the goal carry no margin (they are
        validated on their own); segment_extremes is exact there too.
        """
        kappa = self.curvature_bound if kappa is None else kappa
        local = None if paper else self._local_for(Q, dQ)
        if paper:
            floor = floor + kappa * PAPER_VERDICT_SPACING**2 / 8.0
        f, rows, fi = terrain_deficits(
            heights, Q, dQ, h2, seg_len, floor, spacing, kappa, local_kappa=local
        )
        if ceiling > 0:
            flip = np.array([1.0, 1.0, -1.0])[:, None, None]
            Qc, dQc = Q * flip, dQ * flip
            fc, rc, fic = terrain_deficits(
                lambda XY: -heights(XY),
                Qc,
                dQc,
                h2,
                seg_len,
                -ceiling,
                spacing,
                kappa,
                local_kappa=self._local_for(Qc, dQc),
            )
            f = np.maximum(f, fc)
            rows, fi = np.concatenate([rows, rc]), np.concatenate([fi, fic])
        return f, rows, fi

    def _local_for(self, Q, dQ):
        """
        Return the objective's local bound: the coarse map first, each hill if needed.

        ``map_curvature`` (four look-ups a segment) proves most segments; the ones it
        cannot, with room for a margin, get ``local_curvature`` (each hill's distance).
        """
        M = Q.shape[2]

        def local(idx, room):
            row = idx // (M - 1)
            A = Q[:2].reshape(2, -1)[:, idx + row]
            D = dQ[:2].reshape(2, -1)[:, idx]
            k = self.map_curvature(A, D)
            h2 = D[0] * D[0] + D[1] * D[1]
            need = (room > 0) & (h2 * (k / 8.0) > room)
            if need.any():
                k[need] = self.local_curvature(A[:, need], D[:, need])
            return k

        return local

    def map_curvature(self, A: np.ndarray, D: np.ndarray) -> np.ndarray:
        """
        Bound on |d^2 z / ds^2| along segments A + t D (2, S), from a coarse map: (S,).

        The box is cut into MAP_CELLS x MAP_CELLS cells, each holding the lattice bound of
        curvature_bound over that cell (every hill at its nearest possible distance); a
        pyramid of block maxima gives the bound over a segment's bounding box in four
        look-ups. Looser than local_curvature, far cheaper; still an upper bound.
        """
        flat, offset, width, rows, (ox, oy, cx, cy) = self.curvature_map()
        j = []
        for a, (o, c) in enumerate(((ox, cx), (oy, cy))):
            lo = np.minimum(A[a], A[a] + D[a])
            hi = np.maximum(A[a], A[a] + D[a])
            j.append((_cell(lo, o, c), _cell(hi, o, c)))
        (x0, x1), (y0, y1) = j
        span = np.maximum(x1 - x0, y1 - y0)
        # The level: the least k with 2^k >= span (0 for span 0 or 1), all levels at once.
        k = np.frexp(np.maximum(span, 1) - 1)[1].astype(np.intp)
        w, base = width[k], offset[k]
        a0, a1 = x0 >> k, np.minimum(x1 >> k, w - 1)
        b0, b1 = (y0 >> k) * w + base, np.minimum(y1 >> k, rows[k] - 1) * w + base
        return np.maximum(
            np.maximum(flat[b0 + a0], flat[b0 + a1]), np.maximum(flat[b1 + a0], flat[b1 + a1])
        )

    def curvature_map(self):
        """
        Return the coarse curvature map of ``map_curvature``, built at the first call.

        (flat, offset, width, rows, (ox, oy, cx, cy)): every level of the pyramid in one
        flat array, row-major, with each level's offset, width and rows (intp), and the
        finest level's origin and cell size; MAP_CELLS cells a side at the finest.
        """
        if self._map is None:
            self._map = self._build_map()
        return self._map

    def curvature_weights(self) -> np.ndarray:
        """Return each hill's h / min(sx, sy)^2 (Kh,): its weight in ``local_curvature``."""
        return self._weight

    def _build_map(self):
        lo, hi = self.bounds_min, self.bounds_max
        cx, cy = (hi[0] - lo[0]) / MAP_CELLS, (hi[1] - lo[1]) / MAP_CELLS
        X, Y = np.meshgrid(
            lo[0] + (np.arange(MAP_CELLS) + 0.5) * cx, lo[1] + (np.arange(MAP_CELLS) + 0.5) * cy
        )  # rows = y
        cell = np.zeros(X.shape)
        half = 0.5 * float(np.hypot(cx, cy))
        for a in range(0, self.n_hills, 64):
            k = slice(a, a + 64)
            r = np.sqrt(
                ((X[..., None] - self.x[k]) / self.sx[k]) ** 2
                + ((Y[..., None] - self.y[k]) / self.sy[k]) ** 2
            )
            r = np.maximum(r - half / self._smin[k], 0.0)  # nearest in it
            cell += _psi_envelope(r) @ self._weight[k]
        levels = [cell]
        while max(cell.shape) > 1:
            h, w = cell.shape
            if h % 2 or w % 2:
                pad = np.zeros((h + h % 2, w + w % 2))
                pad[:h, :w] = cell
                cell = pad
            cell = np.maximum(
                np.maximum(cell[0::2, 0::2], cell[0::2, 1::2]),
                np.maximum(cell[1::2, 0::2], cell[1::2, 1::2]),
            )
            levels.append(cell)
        # One flat array of every level, row-major, with each level's offset and shape.
        offset = np.cumsum([0] + [L.size for L in levels[:-1]]).astype(np.intp)
        width = np.array([L.shape[1] for L in levels], dtype=np.intp)
        rows = np.array([L.shape[0] for L in levels], dtype=np.intp)
        flat = np.concatenate([L.ravel() for L in levels])
        return flat, offset, width, rows, (lo[0], lo[1], cx, cy)

    # ---- the verdict --------------------------------------------------------------------
    def segment_extremes(self, A, B, floor, ceiling=0.0, report=True) -> SegmentExtremes:
        """Prove every point of segments A-B (S, 3) clear, by bisection (module doc)."""
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        S = A.shape[0]
        lo = np.full(S, np.inf)
        hi = np.full(S, -np.inf)
        floor_bad, w_floor = self._prove(A, B, 1.0, float(floor), lo, hi)
        ceiling_bad, w_ceiling = np.zeros(S, dtype=bool), np.zeros((0, 3))
        if ceiling > 0:
            ceiling_bad, w_ceiling = self._prove(A, B, -1.0, -float(ceiling), lo, hi)
        # The least clearance (and greatest height) to within REPORT_TOLERANCE: the same
        # bounds, now pruning every piece that cannot beat the best point found. With no
        # ceiling the greatest height is the greatest found.
        if report:
            lo = -self._extreme(A, B, 1.0)
            if ceiling > 0:
                hi = self._extreme(A, B, -1.0)
        return SegmentExtremes(
            min_clearance=lo,
            max_agl=hi,
            floor_bad=floor_bad,
            ceiling_bad=ceiling_bad,
            floor_points=w_floor,
            ceiling_points=w_ceiling,
        )

    def _deficit(self, A, D, seg, t, sign, c, lo, hi):
        """Return g = sign (ground - z) + c and dg/dt at t of segments seg (and P)."""
        P = A[seg] + t[:, None] * D[seg]  # (p, 3)
        z, gx, gy = self.height_gradient(P[:, 0], P[:, 1])
        agl = P[:, 2] - z
        np.minimum.at(lo, seg, agl)
        np.maximum.at(hi, seg, agl)
        slope = gx * D[seg, 0] + gy * D[seg, 1] - D[seg, 2]
        return sign * (-agl) + c, sign * slope, P

    def _prove(self, A, B, sign, c, lo, hi):
        """Bisect until every piece is proven (g <= TOLERANCE) or violated: (bad (S,), w)."""
        S = A.shape[0]
        D = B - A
        H2 = D[:, 0] ** 2 + D[:, 1] ** 2  # (S,)
        seg = np.arange(S)
        t0, t1 = np.zeros(S), np.ones(S)
        g0, d0, _ = self._deficit(A, D, seg, t0, sign, c, lo, hi)
        g1, d1, _ = self._deficit(A, D, seg, t1, sign, c, lo, hi)
        bad = np.zeros(S, dtype=bool)
        witnesses = []
        for _ in range(MAX_ROUNDS):
            end_bad = (g0 > TOLERANCE) | (g1 > TOLERANCE)
            if end_bad.any():
                bad[seg[end_bad]] = True
                witnesses.append(
                    np.where(
                        (g0[end_bad] > TOLERANCE)[:, None],
                        A[seg[end_bad]] + t0[end_bad, None] * D[seg[end_bad]],
                        A[seg[end_bad]] + t1[end_bad, None] * D[seg[end_bad]],
                    )
                )
            w = t1 - t0
            ub = self._piece_bound(A, D, H2, seg, t0, w, g0, g1, d0, d1)
            keep = ~(end_bad | (ub <= TOLERANCE) | bad[seg])
            if not keep.any():
                break
            seg, t0, t1, g0, g1, d0, d1 = (a[keep] for a in (seg, t0, t1, g0, g1, d0, d1))
            if 2 * seg.size > MAX_PIECES:
                keep = np.ones(seg.size, dtype=bool)
                break
            tm = 0.5 * (t0 + t1)
            gm, dm, _ = self._deficit(A, D, seg, tm, sign, c, lo, hi)
            seg = np.concatenate([seg, seg])
            t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
            g0, g1 = np.concatenate([g0, gm]), np.concatenate([gm, g1])
            d0, d1 = np.concatenate([d0, dm]), np.concatenate([dm, d1])
        else:
            keep = np.ones(seg.size, dtype=bool)
        open_ = keep & ~bad[seg] if seg.size else keep
        if open_.any():  # undecided after MAX_ROUNDS: fail closed
            bad[seg[open_]] = True
            tm = 0.5 * (t0[open_] + t1[open_])
            witnesses.append(A[seg[open_]] + tm[:, None] * D[seg[open_]])
        return bad, (np.vstack(witnesses) if witnesses else np.zeros((0, 3)))

    def _extreme(self, A, B, sign):
        """
        Return max over each segment of g = sign (ground - z) to within REPORT_TOLERANCE.

        Branch and bound on the pieces: a piece whose upper bound (chord or Taylor, as in
        _prove) is within REPORT_TOLERANCE of the best value found is dropped.
        """
        D = B - A
        H2 = D[:, 0] ** 2 + D[:, 1] ** 2
        S = A.shape[0]
        scratch = (np.full(S, np.inf), np.full(S, -np.inf))
        seg = np.arange(S)
        t0, t1 = np.zeros(S), np.ones(S)
        g0, d0, _ = self._deficit(A, D, seg, t0, sign, 0.0, *scratch)
        g1, d1, _ = self._deficit(A, D, seg, t1, sign, 0.0, *scratch)
        best = np.maximum(g0, g1)
        for _ in range(MAX_ROUNDS):
            w = t1 - t0
            ub = self._piece_bound(A, D, H2, seg, t0, w, g0, g1, d0, d1)
            keep = ub > best[seg] + REPORT_TOLERANCE
            if not keep.any() or 2 * keep.sum() > MAX_PIECES:
                break
            seg, t0, t1, g0, g1, d0, d1 = (a[keep] for a in (seg, t0, t1, g0, g1, d0, d1))
            tm = 0.5 * (t0 + t1)
            gm, dm, _ = self._deficit(A, D, seg, tm, sign, 0.0, *scratch)
            np.maximum.at(best, seg, gm)
            seg = np.concatenate([seg, seg])
            t0, t1 = np.concatenate([t0, tm]), np.concatenate([tm, t1])
            g0, g1 = np.concatenate([g0, gm]), np.concatenate([gm, g1])
            d0, d1 = np.concatenate([d0, dm]), np.concatenate([dm, d1])
        return best

    # ---- the lattice and the box --------------------------------------------------------
    def lattice_heights(self, hx, hy):
        """Return the heights at the lattice nodes, twice (smooth at the lattice's scale)."""
        HX, HY = np.meshgrid(hx, hy, indexing='ij')
        z = self.height(HX, HY)
        return z, z

    def height_range(self) -> Tuple[float, float]:
        """0 .. the sum of the heights (a bound; hills are >= 0)."""
        return 0.0, float(self.h.sum())

    def _piece_bound(self, A, D, H2, seg, t0, w, g0, g1, d0, d1):
        """
        Return an upper bound of the deficit on each piece [t0, t0 + w] of ``seg``: (k,).

        The ends' deficits g0, g1 and slopes d0, d1, and the hills' local curvature over the
        piece, K = kappa |D_xy|^2 w^2: the deficit is at most max(g0, g1) + K / 8, and at
        most each end's tangent line plus K / 2.
        """
        K = (
            self.local_curvature(
                (A[seg, :2] + t0[:, None] * D[seg, :2]).T, (w[:, None] * D[seg, :2]).T
            )
            * H2[seg]
            * w
            * w
        )
        return np.minimum(
            np.maximum(g0, g1) + K / 8.0,
            np.minimum(
                np.maximum(g0, g0 + d0 * w + K / 2.0), np.maximum(g1, g1 - d1 * w + K / 2.0)
            ),
        )

    def describe(self) -> str:
        return f'{self.n_hills} hills'


class _HillHeights:
    """
    Terrain height at points XY (2, ...) (x and y planes, contiguous) -> (...).

    Each hill's exponent -((x-x0)/sx)^2 - ((y-y0)/sy)^2 is a linear form in the features
    (x^2, x, y^2, y, 1), so the exponents of all points and hills are one small matrix
    product, (Kh, 5) @ (5, T); then one exp and one vector-matrix product with the
    heights. This is the hottest step of the planner: the product form is about three
    times faster than broadcasting (Kh, T) differences, and the point axis last (rows
    of length T) is faster than first. Its buffers are its own: one per user, not shared
    between threads.
    """

    def __init__(self, terrain: HillTerrain):
        s = terrain
        ax, ay = 1.0 / s.sx**2, 1.0 / s.sy**2
        self._exponent_T = np.ascontiguousarray(
            np.stack([-ax, 2 * ax * s.x, -ay, 2 * ay * s.y, -(ax * s.x**2 + ay * s.y**2)]).T
        )  # (Kh, 5)
        self._heights = s.h
        self._work = None

    def __call__(self, XY: np.ndarray) -> np.ndarray:
        shape = XY.shape[1:]
        XY = XY.reshape(2, -1)
        T = XY.shape[1]
        if self._work is None:
            # Reused between calls, and small: chunks of HEIGHT_CHUNK points keep the
            # planner's working set in the core's cache (a whole batch at once touched
            # ~0.4 MB here, and the optimiser's own steps ran slower after it).
            F = np.empty((5, HEIGHT_CHUNK))
            F[4] = 1.0  # the constant feature, once
            self._work = (F, np.empty((self._exponent_T.shape[0], HEIGHT_CHUNK)))
        out = np.empty(T)
        for a in range(0, T, HEIGHT_CHUNK):
            b = min(a + HEIGHT_CHUNK, T)
            F, E = self._work[0][:, : b - a], self._work[1][:, : b - a]  # (5, t), (Kh, t)
            np.multiply(XY[:, a:b], XY[:, a:b], out=F[0:4:2])  # rows 0, 2: x^2, y^2
            F[1:4:2] = XY[:, a:b]  # rows 1, 3: x, y
            np.matmul(self._exponent_T, F, out=E)
            np.exp(E, out=E)
            np.matmul(self._heights, E, out=out[a:b])
        return out.reshape(shape)


def curvature_step(lo, hi, smallest_spread: float, n_hills: int) -> float:
    """
    Return the curvature lattice's cell width for a box and hills (HillTerrain's rule).

    max(MIN_STEP, smallest spread / SPREAD_CELLS), times 1.25 until cells x hills fit in
    CURVATURE_WORK. Plain arithmetic: the node's budget check uses it before any work.
    """
    step = max(MIN_STEP, float(smallest_spread) / SPREAD_CELLS)
    while _cells(lo, hi, step) * n_hills > CURVATURE_WORK:
        step *= 1.25
    return step


def curvature_work(lo, hi, smallest_spread: float, n_hills: int) -> float:
    """Return the cell-hill pairs the curvature bound computes (<= CURVATURE_WORK)."""
    if not n_hills:
        return 0.0
    return _cells(lo, hi, curvature_step(lo, hi, smallest_spread, n_hills)) * n_hills


def _cells(lo, hi, step) -> float:
    """Count the curvature-grid cells over the box for a cell width ``step``."""
    return (math.floor((hi[0] - lo[0]) / step) + 2.0) * (math.floor((hi[1] - lo[1]) / step) + 2.0)


def _cell(x: np.ndarray, origin: float, width: float) -> np.ndarray:
    """Return the map cells (intp) of coordinates x: floor((x - origin) / width), clipped."""
    j = x - origin
    j /= width
    np.floor(j, out=j)
    np.maximum(j, 0, out=j)
    np.minimum(j, MAP_CELLS - 1, out=j)
    return j.astype(np.intp)


def _psi_envelope(r: np.ndarray) -> np.ndarray:
    """
    Non-increasing envelope of psi(r) = exp(-r^2) max(2, 4 r^2 - 2), r >= 0.

    psi falls from 2 at r = 0, rises to its second maximum 4 exp(-1.5) at r^2 = 1.5, then
    falls for good; the envelope holds that second maximum flat where psi dips below it.
    """
    r2 = r * r
    psi = np.negative(r2)
    np.exp(psi, out=psi)
    rise = r2 * 4.0
    rise -= 2.0
    psi *= np.maximum(rise, 2.0, out=rise)
    np.maximum(psi, 4.0 * math.exp(-1.5), out=psi, where=r2 < 1.5)
    return psi
