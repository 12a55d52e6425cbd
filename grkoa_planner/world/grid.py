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
An elevation grid: heights at cell centres, bilinear between them.

Cell [i, j] (row i, column j) is centred at ``(x0 + j dx, y0 + i dy)``: the row index is y,
the column index x. Between four neighbouring centres the ground is bilinear,

    z = z00 + (z10 - z00) u + (z01 - z00) v + (z00 - z10 - z01 + z11) u v,

u, v in [0, 1] the position between the centres; in the half cell between the outermost
centres and the raster's edge the nearest centres' values are held (the coordinate is
clamped), so the ground is defined over the raster's whole extent.

Along a straight segment p(t) = A + t D, u and v are linear in t inside each patch, so the
ground is a quadratic in t there. ``segment_extremes`` splits every segment where it
crosses a line of centres (x = x0 + j dx or y = y0 + i dy), and takes on each piece the
least clearance and the greatest height above ground exactly: at the piece's ends and at
the vertex of its quadratic when the vertex lies inside. No sampling, no curvature bound.
A segment through a corner of four patches gives a piece of length zero; one along a line
of centres has u (or v) constant: the ground is continuous, so either patch gives it.
"""

from typing import Tuple

import numpy as np

from .terrain import SegmentExtremes, Terrain, TOLERANCE

# Pieces per block of the exact segment check (memory: some 30 arrays of this length).
PIECE_BLOCK = 1 << 18
# Up to this many cells, each patch's four bilinear coefficients are kept side by side (32
# bytes a cell): one gather per piece instead of four scattered ones.
COEFFICIENT_CELLS = 1 << 22


class GridTerrain(Terrain):
    """A bilinear elevation grid; Z (ny, nx) float, at least 2 x 2, finite."""

    kind = 'grid'

    def __init__(self, Z: np.ndarray, origin, resolution, source: str = '', digest: str = ''):
        Z = np.ascontiguousarray(Z, dtype=float)
        if Z.ndim != 2 or min(Z.shape) < 2:
            raise ValueError(f'a grid needs at least 2 x 2 cells, not {Z.shape}')
        Z.setflags(write=False)
        self.Z = Z
        self.ny, self.nx = Z.shape
        self.x0, self.y0 = (float(v) for v in origin)
        self.dx, self.dy = (float(v) for v in resolution)
        self.source, self.digest = source, digest
        self._curvature = None
        self._coefficients = None
        self._pyramid = None

    # ---- geometry of the raster ---------------------------------------------------------
    @property
    def extent(self) -> Tuple[float, float, float, float]:
        """x_min, x_max, y_min, y_max of the raster (cell edges)."""
        return (
            self.x0 - self.dx / 2,
            self.x0 + (self.nx - 0.5) * self.dx,
            self.y0 - self.dy / 2,
            self.y0 + (self.ny - 0.5) * self.dy,
        )

    def height_range(self) -> Tuple[float, float]:
        return float(self.Z.min()), float(self.Z.max())

    def setup_work(self, bounds_min=None, bounds_max=None) -> float:
        """Return the raster's cells (loaded, checked and summarised once)."""
        return float(self.Z.size)

    def describe(self) -> str:
        name = self.source or 'array'
        return f'grid {name} {self.nx} x {self.ny} cells of {self.dx:g} x {self.dy:g}' + (
            f' sha256 {self.digest[:12]}' if self.digest else ''
        )

    def _cell(self, x, y):
        """Patch indices and the position inside it: ix, iy, u, v (u, v in [0, 1])."""
        U = np.clip((np.asarray(x, dtype=float) - self.x0) / self.dx, 0.0, self.nx - 1.0)
        V = np.clip((np.asarray(y, dtype=float) - self.y0) / self.dy, 0.0, self.ny - 1.0)
        ix = np.minimum(U.astype(np.intp), self.nx - 2)
        iy = np.minimum(V.astype(np.intp), self.ny - 2)
        return ix, iy, U - ix, V - iy

    def prepare(self) -> 'GridTerrain':
        """Build the bilinear coefficients, the block pyramid and the curvature bound now."""
        self.curvature_bound
        self._coefficient_table()
        self._block_pyramid()
        return self

    def _coefficient_table(self):
        """Each patch's four coefficients side by side, (patches, 4); None for big rasters."""
        if self.Z.size > COEFFICIENT_CELLS:
            return None
        if self._coefficients is None:
            Z = self.Z
            z00, z10, z01, z11 = Z[:-1, :-1], Z[:-1, 1:], Z[1:, :-1], Z[1:, 1:]
            self._coefficients = np.stack(
                [z00, z10 - z00, z01 - z00, z00 - z10 - z01 + z11], axis=-1
            ).reshape(-1, 4)
        return self._coefficients

    def _block_pyramid(self):
        """Return the pyramid, its levels end to end (see ``_pyramid``), built once."""
        if self._pyramid is None:
            self._pyramid = _pyramid(self.Z)
        return self._pyramid

    def _corners(self, ix, iy):
        table = self._coefficient_table()
        if table is not None:
            # np.take on the flat index: several times faster than c[iy, ix] here.
            c = np.take(table, iy * (self.nx - 1) + ix, axis=0)  # (..., 4)
            return c[..., 0], c[..., 1], c[..., 2], c[..., 3]
        Z = self.Z
        z00 = Z[iy, ix]
        z10 = Z[iy, ix + 1]
        z01 = Z[iy + 1, ix]
        z11 = Z[iy + 1, ix + 1]
        return z00, z10 - z00, z01 - z00, z00 - z10 - z01 + z11

    # ---- points -------------------------------------------------------------------------
    def height(self, x, y) -> np.ndarray:
        """Bilinear ground z at points (x, y) of any matching shape."""
        ix, iy, u, v = self._cell(x, y)
        z00, a1, a2, e = self._corners(ix, iy)
        return z00 + a1 * u + a2 * v + e * u * v

    def height_gradient(self, x, y):
        """Ground z and its x, y derivatives (inside a patch; 0 across a clamped border)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        ix, iy, u, v = self._cell(x, y)
        z00, a1, a2, e = self._corners(ix, iy)
        U = (x - self.x0) / self.dx
        V = (y - self.y0) / self.dy
        inx = (U >= 0) & (U <= self.nx - 1)
        iny = (V >= 0) & (V <= self.ny - 1)
        gx = np.where(inx, (a1 + e * v) / self.dx, 0.0)
        gy = np.where(iny, (a2 + e * u) / self.dy, 0.0)
        return z00 + a1 * u + a2 * v + e * u * v, gx, gy

    @property
    def curvature_bound(self) -> float:
        """
        Bound |d^2 z / ds^2| inside the patches: |e| / (dx dy) (the u v term).

        The slope also jumps across the lines of centres, which no curvature bound covers:
        this one only sizes the refinement's margins; every verdict is exact.
        """
        if self._curvature is None:
            Z = self.Z
            e = Z[:-1, :-1] - Z[:-1, 1:] - Z[1:, :-1] + Z[1:, 1:]
            self._curvature = float(np.abs(e).max()) / (self.dx * self.dy)
        return self._curvature

    def path_curvature(self, P: np.ndarray) -> float:
        """
        Return max |e| / (dx dy) over the patches under the samples of P and their midpoints.

        Only the refinement's margins use it (every verdict is exact); the slope's jumps
        across the lines of centres are not in it.
        """
        P = np.asarray(P, dtype=float)
        X = np.concatenate([P[:, 0], 0.5 * (P[1:, 0] + P[:-1, 0])])
        Y = np.concatenate([P[:, 1], 0.5 * (P[1:, 1] + P[:-1, 1])])
        ix, iy, _, _ = self._cell(X, Y)
        e = self._corners(ix, iy)[3]
        return float(np.abs(e).max()) / (self.dx * self.dy)

    # ---- the exact segment check --------------------------------------------------------
    def segment_extremes(self, A, B, floor, ceiling=0.0, report=True) -> SegmentExtremes:
        """Exact least clearance and greatest height above ground along segments A-B."""
        A = np.asarray(A, dtype=float).reshape(-1, 3)
        B = np.asarray(B, dtype=float).reshape(-1, 3)
        lo, t_lo, hi, t_hi = self.clearance_extremes(A, B)
        D = B - A
        floor_bad = lo < floor - TOLERANCE
        ceiling_bad = (hi > ceiling + TOLERANCE) if ceiling > 0 else np.zeros(lo.shape, bool)
        return SegmentExtremes(
            min_clearance=lo,
            max_agl=hi,
            floor_bad=floor_bad,
            ceiling_bad=ceiling_bad,
            floor_points=A[floor_bad] + t_lo[floor_bad, None] * D[floor_bad],
            ceiling_points=A[ceiling_bad] + t_hi[ceiling_bad, None] * D[ceiling_bad],
        )

    def clearance_extremes(self, A, B, where: bool = True):
        """
        Least and greatest z - ground along segments A-B (S, 3), and where: four (S,).

        Returns (min, t of the min, max, t of the max), t in [0, 1] along each segment;
        ``where`` False: the two t are not searched for (NaN), the extremes are the same.
        Segments are taken in blocks of about PIECE_BLOCK pieces.
        """
        S = A.shape[0]
        D = B - A
        n = self._crossings(A, D)[0]  # (S,)
        out = np.empty((4, S))
        a = 0
        while a < S:
            # As many segments as fit in the block (at least one).
            c = np.cumsum(n[a:] + 1)
            b = a + max(1, int(np.searchsorted(c, PIECE_BLOCK, side='right')))
            out[:, a:b] = self._extremes_block(A[a:b], D[a:b], where)
            a = b
        return out[0], out[1], out[2], out[3]

    def _crossings(self, A, D):
        """Lines of centres crossed: count (S,), and the per-axis ranges (first, count)."""
        ranges = []
        for j, (o, d, n) in enumerate(((self.x0, self.dx, self.nx), (self.y0, self.dy, self.ny))):
            ua = (A[:, j] - o) / d
            ub = (A[:, j] + D[:, j] - o) / d
            first = np.maximum(np.ceil(np.minimum(ua, ub)), 0.0)
            last = np.minimum(np.floor(np.maximum(ua, ub)), n - 1.0)
            count = np.where(D[:, j] != 0, np.maximum(last - first + 1.0, 0.0), 0.0)
            ranges.append((ua, first, count.astype(np.intp)))
        return ranges[0][2] + ranges[1][2], ranges

    def _extremes_block(self, A, D, where=True):
        S = A.shape[0]
        _, ranges = self._crossings(A, D)
        seg_parts, t_parts = [np.arange(S), np.arange(S)], [np.zeros(S), np.ones(S)]
        for j, (ua, first, count) in enumerate(ranges):
            total = int(count.sum())
            if not total:
                continue
            seg = np.repeat(np.arange(S), count)
            k = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
            line = first[seg] + k  # (T,) line index
            t = (line - ua[seg]) / (D[seg, j] / (self.dx if j == 0 else self.dy))
            seg_parts.append(seg)
            t_parts.append(np.clip(t, 0.0, 1.0))
        seg = np.concatenate(seg_parts)
        t = np.concatenate(t_parts)
        order = np.argsort(seg + 0.5 * t)  # by segment, then along it (t in [0, 1])
        seg, t = seg[order], t[order]
        same = seg[1:] == seg[:-1]
        ps, ta, tb = seg[:-1][same], t[:-1][same], t[1:][same]  # (P,) pieces
        # The patch of each piece, from its midpoint; u(t) = cu + bu t inside it.
        tm = 0.5 * (ta + tb)
        coef = []
        for j, (o, d, n) in enumerate(((self.x0, self.dx, self.nx), (self.y0, self.dy, self.ny))):
            U0 = ((A[:, j] - o) / d)[ps]
            dU = (D[:, j] / d)[ps]
            Um = U0 + tm * dU
            i = np.floor(Um)
            below, above = Um < 0, Um > n - 1
            if below.any() or above.any():  # beyond the outermost centres: flat
                np.clip(i, 0, n - 2, out=i)
                i = i.astype(np.intp)
                cu = np.where(below, 0.0, np.where(above, 1.0, U0 - i))
                bu = np.where(below | above, 0.0, dU)
            else:
                i = np.minimum(i, n - 2).astype(np.intp)  # Um = n - 1: the last patch
                cu, bu = U0 - i, dU
            coef.append((i, cu, bu))
        (ix, cu, bu), (iy, cv, bv) = coef
        z00, a1, a2, e = self._corners(ix, iy)
        # ground(t) = c0 + c1 t + c2 t^2; clearance g(t) = (Az - c0) + (Dz - c1) t - c2 t^2
        g0 = A[:, 2][ps] - (z00 + a1 * cu + a2 * cv + e * cu * cv)
        g1 = D[:, 2][ps] - (a1 * bu + a2 * bv + e * (cu * bv + cv * bu))
        g2 = -(e * bu * bv)
        with np.errstate(divide='ignore', invalid='ignore'):
            tv = np.where(g2 != 0, -g1 / (2.0 * g2), ta)
        tv = np.clip(tv, ta, tb)
        starts = np.flatnonzero(np.concatenate([[True], ps[1:] != ps[:-1]]))
        out = np.empty((4, S))
        if not where:
            # The extremes alone: the same candidates, the same values, no search for t.
            ga, gb, gv = (g0 + c * (g1 + c * g2) for c in (ta, tb, tv))
            out[0] = np.minimum.reduceat(np.minimum(np.minimum(ga, gb), gv), starts)
            out[2] = np.maximum.reduceat(np.maximum(np.maximum(ga, gb), gv), starts)
            out[1] = out[3] = np.nan
            return out
        cand_t = np.stack([ta, tb, tv])  # (3, P)
        cand_g = g0 + cand_t * (g1 + cand_t * g2)
        kmin = np.argmin(cand_g, axis=0)
        kmax = np.argmax(cand_g, axis=0)
        cols = np.arange(ps.size)
        pmin, pmax = cand_g[kmin, cols], cand_g[kmax, cols]
        # Reduce the pieces of each segment (every segment has at least one piece).
        for r, (vals, ts, fn) in enumerate(
            ((pmin, cand_t[kmin, cols], np.minimum), (pmax, cand_t[kmax, cols], np.maximum))
        ):
            best = fn.reduceat(vals, starts)
            out[2 * r] = best
            hit = vals == np.repeat(best, np.diff(np.append(starts, vals.size)))
            first_hit = np.minimum.reduceat(np.where(hit, cols, vals.size), starts)
            out[2 * r + 1] = ts[first_hit]
        return out

    # ---- the objective ------------------------------------------------------------------
    def cost_deficits(
        self, heights, Q, dQ, h2, seg_len, floor, spacing, ceiling=0.0, paper=False, kappa=None
    ):
        """
        Exact deficits: at the samples, and each segment's worst point.

        f (N, M) = max(ground + floor - z, z - ground - ceiling) at the samples; one extra
        check per violated segment, its deficit being the worst along it (exact, so a
        polyline with no positive deficit is one that segment_extremes accepts).
        """
        N, M = Q.shape[1:]
        ground = heights(Q[:2])
        f = ground + floor - Q[2]
        if ceiling > 0:
            f = np.maximum(f, Q[2] - ground - ceiling)
        # Only the segments whose two ends are clear need their inside checked (a violated
        # end already counts), and of those only the ones the block bounds cannot prove.
        ends_ok = ((f[:, :-1] <= 0) & (f[:, 1:] <= 0)).ravel()
        A = Q[:, :, :-1].reshape(3, -1).T
        D = dQ.reshape(3, -1).T
        idx = np.flatnonzero(ends_ok)
        idx = idx[~self.proven_clear(A[idx], A[idx] + D[idx], floor, ceiling)]
        if not idx.size:
            return f, np.zeros(0, dtype=np.intp), np.zeros(0)
        lo, _, hi, _ = self.clearance_extremes(A[idx], A[idx] + D[idx], where=False)
        fi = floor - lo
        if ceiling > 0:
            fi = np.maximum(fi, hi - ceiling)
        bad = fi > 0
        return f, idx[bad] // (M - 1), fi[bad]

    def proven_clear(self, A, B, floor, ceiling=0.0) -> np.ndarray:
        """
        Segments A-B (S, 3) proven clear by block bounds alone: (S,) bool (False: unknown).

        The ground over a segment's bounding box lies between the lowest and the highest
        centre of the patches it touches; those come from a pyramid of block minima and
        maxima (blocks of 2^k x 2^k patches, k chosen so that the box spans at most 2 x 2
        blocks): four look-ups a segment. A segment whose lowest end clears the highest
        ground by ``floor`` (and whose highest end stays within ``ceiling`` of the lowest
        ground) is clear on every point.
        """
        if not len(A):
            return np.zeros(0, dtype=bool)
        low_g, high_g = self._box_ground(
            np.minimum(A[:, :2], B[:, :2]), np.maximum(A[:, :2], B[:, :2])
        )
        ok = np.minimum(A[:, 2], B[:, 2]) - high_g >= floor
        if ceiling > 0:
            ok &= np.maximum(A[:, 2], B[:, 2]) - low_g <= ceiling
        return ok

    def _box_ground(self, lo, hi):
        """Lowest and highest centre of the patches under boxes lo-hi (S, 2): two (S,)."""
        mins, maxs, offsets, widths, heights = self._block_pyramid()
        j = []
        for a, (o, d, n) in enumerate(((self.x0, self.dx, self.nx), (self.y0, self.dy, self.ny))):
            j0 = np.clip(np.floor((lo[:, a] - o) / d), 0, n - 2).astype(np.intp)
            j1 = np.clip(np.floor((hi[:, a] - o) / d), 0, n - 2).astype(np.intp)
            j.append((j0, j1))
        (x0, x1), (y0, y1) = j
        span = np.maximum(x1 - x0, y1 - y0)
        # The level: the least k with 2^k >= span (span = m 2^e, m in [0.5, 1), exactly).
        m, e = np.frexp(span.astype(float))
        level = np.minimum(np.where(m == 0.5, e - 1, e), len(offsets) - 1).astype(np.intp)
        off, w = offsets[level], widths[level]
        a0, a1 = x0 >> level, np.minimum(x1 >> level, w - 1)
        b0, b1 = (y0 >> level) * w + off, np.minimum(y1 >> level, heights[level] - 1) * w + off
        i00, i01, i10, i11 = b0 + a0, b0 + a1, b1 + a0, b1 + a1
        high = np.maximum(np.maximum(maxs[i00], maxs[i01]), np.maximum(maxs[i10], maxs[i11]))
        low = np.minimum(np.minimum(mins[i00], mins[i01]), np.minimum(mins[i10], mins[i11]))
        return low.astype(float), high.astype(float)

    # ---- the lattice --------------------------------------------------------------------
    def lattice_heights(self, hx, hy):
        """
        Return the highest and the lowest ground on each node's tile: bounds, not samples.

        Tile k of a regular lattice hx spans half a step either side of hx[k]; the bilinear
        ground on it lies between the lowest and the highest centre of the patches it
        touches.
        """
        rows = self._tile_ranges(hy, self.y0, self.dy, self.ny)
        cols = self._tile_ranges(hx, self.x0, self.dx, self.nx)
        out = []
        for fn in (np.maximum, np.minimum):
            Zr = _window_reduce(fn, self.Z, rows, 0)  # (b, nx)
            out.append(_window_reduce(fn, Zr, cols, 1).T)  # (a, b)
        return out[0], out[1]

    @staticmethod
    def _tile_ranges(h, o, d, n):
        """Return reduceat windows [first, last + 1] of the centres on each tile of h."""
        half = (h[1] - h[0]) / 2 if h.size > 1 else d
        first = np.clip(np.floor((h - half - o) / d), 0, n - 1).astype(np.intp)
        last = np.clip(np.ceil((h + half - o) / d), 0, n - 1).astype(np.intp)
        return np.stack([first, last + 1], axis=1).ravel()


def _window_reduce(fn, a: np.ndarray, windows: np.ndarray, axis: int) -> np.ndarray:
    """
    Reduce ``a`` along ``axis`` over windows [first, end), given as [f0, e0, f1, e1, ...].

    ``fn.reduceat`` over the pairs, taking every other result; an end at the axis's length
    (not an index) is taken one short, and the last slice is folded in afterwards.
    """
    n = a.shape[axis]
    ends = windows[1::2]
    idx = windows.copy()
    idx[1::2] = np.minimum(ends, n - 1)
    out = np.take(fn.reduceat(a, idx, axis=axis), np.arange(0, idx.size, 2), axis=axis)
    tail = np.flatnonzero(ends == n)
    if tail.size:
        last = np.take(a, [n - 1], axis=axis)  # keeps the axis, length 1
        picked = np.take(out, tail, axis=axis)
        if axis == 0:
            out[tail] = fn(picked, last)
        else:
            out[:, tail] = fn(picked, last)
    return out


def _pyramid(Z: np.ndarray):
    """
    Block minima and maxima of the patches' corners, level k blocks of 2^k x 2^k patches.

    Held as float32 rounded outwards (maxima up, minima down): still bounds, at half the
    memory (a third of the raster's own for both pyramids). The levels lie end to end in
    two flat arrays: returns (mins, maxs, offsets, widths, heights), level k's block
    [b, a] at ``offsets[k] + b widths[k] + a``, so a look-up at any level is one gather.
    """
    shapes = [(Z.shape[0] - 1, Z.shape[1] - 1)]
    while max(shapes[-1]) > 1:
        h, w = shapes[-1]
        shapes.append(((h + 1) // 2, (w + 1) // 2))
    sizes = [h * w for h, w in shapes]
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.intp)
    mins, maxs = np.empty(sum(sizes), np.float32), np.empty(sum(sizes), np.float32)

    def level(flat, k):
        first, size = offsets[k], sizes[k]
        return flat[first:][:size].reshape(shapes[k])

    mx = np.maximum(np.maximum(Z[:-1, :-1], Z[:-1, 1:]), np.maximum(Z[1:, :-1], Z[1:, 1:]))
    level(maxs, 0)[...] = _outward(mx, np.inf)
    del mx
    mn = np.minimum(np.minimum(Z[:-1, :-1], Z[:-1, 1:]), np.minimum(Z[1:, :-1], Z[1:, 1:]))
    level(mins, 0)[...] = _outward(mn, -np.inf)
    del mn
    for k in range(1, len(shapes)):
        level(maxs, k)[...] = _halve(level(maxs, k - 1), np.maximum, -np.inf)
        level(mins, k)[...] = _halve(level(mins, k - 1), np.minimum, np.inf)
    return (
        mins,
        maxs,
        offsets,
        np.array([w for _, w in shapes], dtype=np.intp),
        np.array([h for h, _ in shapes], dtype=np.intp),
    )


def _halve(a: np.ndarray, fn, pad: float) -> np.ndarray:
    """Reduce 2 x 2 blocks with fn (odd sizes padded with ``pad``)."""
    h, w = a.shape
    if h % 2 or w % 2:
        b = np.full((h + h % 2, w + w % 2), pad, dtype=a.dtype)
        b[:h, :w] = a
        a = b
    return fn(fn(a[0::2, 0::2], a[0::2, 1::2]), fn(a[1::2, 0::2], a[1::2, 1::2]))


def _outward(a: np.ndarray, direction: float) -> np.ndarray:
    """Return a as float32, each value rounded towards ``direction`` where it was not exact."""
    b = a.astype(np.float32)
    off = (b < a) if direction > 0 else (b > a)
    b[off] = np.nextafter(b[off], np.float32(direction))
    return b
