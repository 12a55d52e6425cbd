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
Compiled kernels (numba) for the default pipeline's hot loops, with numpy as the fallback.

``compiled()``: the refinement's J_s and its gradient (``refine.SmoothObjective``)
on hill terrain, in one pass of plain loops. The numpy code computes the same formulas
with about 95 calls on arrays of a few hundred numbers, so its time is the calls'
overhead; here one evaluation is one call.

``path_terms(cost)``: the terms of the pipeline's PathCost (``local_margin``: each segment
that the box's curvature bound cannot prove clear takes the bound of the hills near it) on
hill terrain, one path at a time, for ``PathCost(compiled=path_terms)``: the global
search's batches, the corridor fits, the verdicts on refined paths. The numpy code's
batches spend their time in the hills' exponentials at every sample and check point (a
hill far from a point, exponent below FAR, is skipped here) and in many small calls.

``compiled_graph()``: the corridor lattice's graph (``corridors._lattice``, layers above
the ground), about 10,000 nodes and 200,000 entries, in one pass that writes the sparse
matrix's arrays directly, where numpy spends some 15 masked array operations on each of
the 13 offsets and scipy then sorts 400,000 pairs into a matrix. It computes the same
values in the same order, so its graph is numpy's bit for bit, and the corridors found
are the same.

The other two kernels' sums run in another order, so the values agree with numpy's to
rounding, not bit for bit (the tests find the same violation counts; a point exactly at a
limit could fall either way). The kernels are used by the default pipeline only, never by
the paper's modes, whose results stay as they were.

numba is optional, and imported only when the pipeline first asks for a kernel
(``compiled``, ``path_terms``, ``compiled_graph``): importing it costs about 0.8 s of
CPU, and the kernels' first calls in a process as much again to load them from numba's
disk cache (``cache=True``; the first process on a machine compiles them, several
seconds). So
programs that run only the paper's mode (its experiment) never pay it; a long-lived
process (the node, the tests' fork server) calls ``warm`` at its start. Whether the
kernels are used depends only on the installation: ``AVAILABLE`` is whether numba can be
imported and ``GRKOA_NUMBA=0`` is not set; the first call waits for the load, so a plan
never falls back to numpy because it came early.
"""

import importlib.util
import math
import os
import threading
from typing import Any, NamedTuple
import warnings

import numpy as np

from ..world.hills import MAP_CELLS

AVAILABLE = (
    os.environ.get('GRKOA_NUMBA', '1').strip() != '0'
    and importlib.util.find_spec('numba') is not None
)
_lock = threading.Lock()
_kernel: Any = None  # _loaded()'s verdict, once: the Kernels, or False


class Kernels(NamedTuple):
    """The compiled kernels (numba dispatchers), each None where numpy is to run."""

    smooth: Any = None  # _smooth_objective (compiled)
    terms: Any = None  # _path_terms (compiled_terms)
    graph: Any = None  # _lattice_graph (compiled_graph)
    repair: Any = None  # _repair_fits (compiled_repair)
    segments: Any = None  # _free_segments (compiled_segments)
    cover: Any = None  # _cover_nodes (compiled_cover)


# A hill whose exponent at a point is below FAR is left out of the sums there: it would
# add less than e^-40 (4e-18) of its height, against the path's metres.
FAR = -40.0
# psi's second maximum, 4 e^-1.5, the envelope's plateau (world/hills.py).
PSI_PLATEAU = 4.0 * math.exp(-1.5)


def _smooth_objective(
    W,
    MAP,
    OFF,
    M,
    Cx,
    Cy,
    band,
    guard,
    S,
    eps,
    cap,
    tw,
    mu,
    expo,
    moments,
    floor,
    ceiling,
    power,
):
    """
    Return (J_s, dJ_s/dW) for waypoints W (n, 3): ``refine.SmoothObjective.value_and_grad``.

    MAP (M + P, n), OFF (M + P, 3): the samples then the check points, from W; the
    gradient goes back through MAP's transpose.
    Cx, Cy, band, guard (Kt,): the threat axes, band edges (reach + S) and collision
    guards (reach + margin). expo (5, Kh), moments (Kh, 5): the hills' product form
    (``HillTerrain.product_form``). ceiling: inf for none. power: 2 or 3.
    """
    n = W.shape[0]
    rows = MAP.shape[0]
    X = np.empty((rows, 3))
    for r in range(rows):
        for c in range(3):
            acc = OFF[r, c]
            for j in range(n):
                acc += MAP[r, j] * W[j, c]
            X[r, c] = acc
    GX = np.zeros((rows, 3))
    nseg = M - 1
    seg = np.empty(nseg)
    h2 = np.empty(nseg)
    J = 0.0
    for s in range(nseg):
        dx = X[s + 1, 0] - X[s, 0]
        dy = X[s + 1, 1] - X[s, 1]
        dz = X[s + 1, 2] - X[s, 2]
        hh = dx * dx + dy * dy
        h2[s] = hh
        seg[s] = math.sqrt(hh + dz * dz)
        J += seg[s]
    inv_eps = 1.0 / eps
    Kt = Cx.shape[0]
    for s in range(nseg):
        ax = X[s, 0]
        ay = X[s, 1]
        dx = X[s + 1, 0] - ax
        dy = X[s + 1, 1] - ay
        inv_h2 = 1.0 / max(h2[s], 1e-300)
        bs = 0.0
        tgx = 0.0
        tgy = 0.0
        sgx = 0.0
        sgy = 0.0
        for k in range(Kt):
            pcx = Cx[k] - ax
            pcy = Cy[k] - ay
            t = (pcx * dx + pcy * dy) * inv_h2
            if t < 0.0:
                t = 0.0
            elif t > 1.0:
                t = 1.0
            rx = pcx - t * dx
            ry = pcy - t * dy
            d = math.hypot(rx, ry)
            bd = band[k] - d
            lo = bd if bd > 0.0 else 0.0
            m = lo if lo < eps else eps
            b = (lo - 0.5 * m) * m * inv_eps
            if b > cap:
                b = cap
            bs += b
            db = 0.0 if bd > S else m * inv_eps
            ep = guard[k] - d
            if ep < 0.0:
                ep = 0.0
            J += mu * ep * ep
            f = (db * (tw * seg[s]) + 2.0 * mu * ep) / max(d, 1e-12)
            gx = f * rx
            gy = f * ry
            tgx += gx * t
            tgy += gy * t
            sgx += gx
            sgy += gy
        J += tw * bs * seg[s]
        GX[s, 0] += sgx - tgx
        GX[s, 1] += sgy - tgy
        GX[s + 1, 0] += tgx
        GX[s + 1, 1] += tgy
        # d len / dQ, times 1 + the band's weight of this segment.
        kk = (1.0 + tw * bs) / max(seg[s], 1e-12)
        for c in range(3):
            u = (X[s + 1, c] - X[s, c]) * kk
            GX[s + 1, c] += u
            GX[s, c] -= u
    Kh = expo.shape[1]
    for r in range(M, rows):
        x = X[r, 0]
        y = X[r, 1]
        f0 = x * x
        f2 = y * y
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        s4 = 0.0
        for j in range(Kh):
            a = f0 * expo[0, j] + x * expo[1, j] + f2 * expo[2, j] + y * expo[3, j] + expo[4, j]
            if a < FAR:  # a hill this far adds less than e^FAR of its height: skipped
                continue
            e = math.exp(a)
            s0 += e * moments[j, 0]
            s1 += e * moments[j, 1]
            s2 += e * moments[j, 2]
            s3 += e * moments[j, 3]
            s4 += e * moments[j, 4]
        h = s0
        hx = 2.0 * (s2 - x * s1)
        hy = 2.0 * (s4 - y * s3)
        g = h - X[r, 2] + floor
        gp = g if g > 0.0 else 0.0
        if power == 3:
            J += mu * gp * gp * gp
            c = 3.0 * mu * gp * gp
        else:
            J += mu * gp * gp
            c = 2.0 * mu * gp
        q = X[r, 2] - h - ceiling  # -inf without a ceiling
        if q > 0.0:
            J += mu * q * q
            c -= 2.0 * mu * q
        GX[r, 0] = c * hx
        GX[r, 1] = c * hy
        GX[r, 2] = -c
    grad = np.zeros((n, 3))
    for j in range(n):
        for r in range(rows):
            w = MAP[r, j]
            grad[j, 0] += w * GX[r, 0]
            grad[j, 1] += w * GX[r, 1]
            grad[j, 2] += w * GX[r, 2]
    return J, grad


def _path_terms(
    X,
    B,
    OFF,
    expo,
    heights,
    hx,
    hy,
    hsx,
    hsy,
    weight,
    mflat,
    moff,
    mwidth,
    mrows,
    geo,
    cells,
    clearance,
    spacing,
    kappa,
    agl,
    bmin,
    bmax,
    lb,
    ub,
    Cx,
    Cy,
    reach,
    band,
    S,
):
    """
    Return the terms of the pipeline's cost for a population X (N, 3n): ``PathCost.terms``.

    (length, threat, violations, penalty sum) (N,) each, on hill terrain with the local
    margins (``local_margin``), the formulas of path/cost.py and world/geometry.py's
    ``terrain_deficits``, one path at a time. B (M, n) and OFF (M, 3): the samples from
    the waypoints. expo (5, Kh) and heights (Kh,): the hills' product form; hx .. weight
    (Kh,): their centres, spreads and curvature weights; mflat .. cells: the coarse
    curvature map (``HillTerrain.curvature_map``). agl: the ceiling above the ground, 0 for
    none. Cx, Cy, reach, band (Kt,): the threat axes, R + D and R + D + S.
    """

    def psi(r):  # world/hills.py's _psi_envelope, one r
        r2 = r * r
        rise = r2 * 4.0 - 2.0
        v = math.exp(-r2) * (rise if rise > 2.0 else 2.0)
        return PSI_PLATEAU if r2 < 1.5 and v < PSI_PLATEAU else v

    def cell(v, origin, width):  # world/hills.py's _cell, one v
        j = (v - origin) / width
        if not j >= 0.0:  # below the map (or not a number): its first cell
            return 0
        return int(cells - 1.0) if j >= cells - 1.0 else int(math.floor(j))

    def height(x, y):  # the product form, far hills skipped (FAR)
        f0 = x * x
        f2 = y * y
        acc = 0.0
        for j in range(heights.shape[0]):
            a = f0 * expo[0, j] + x * expo[1, j] + f2 * expo[2, j] + y * expo[3, j] + expo[4, j]
            if a >= FAR:
                acc += heights[j] * math.exp(a)
        return acc

    def curvature(ax, ay, dx, dy, room):
        # HillTerrain._local_for's bound of one segment A + t D: the coarse map's
        # (map_curvature); where it leaves no room for the margin and there is room,
        # each hill's at its nearest (local_curvature).
        bx = ax + dx
        by = ay + dy
        x0 = cell(min(ax, bx), geo[0], geo[2])
        x1 = cell(max(ax, bx), geo[0], geo[2])
        y0 = cell(min(ay, by), geo[1], geo[3])
        y1 = cell(max(ay, by), geo[1], geo[3])
        v = max(max(x1 - x0, y1 - y0), 1) - 1
        k = 0
        while v > 0:  # the least k with 2^k >= the span in cells
            v >>= 1
            k += 1
        w = mwidth[k]
        a0 = x0 >> k
        a1 = min(x1 >> k, w - 1)
        b0 = (y0 >> k) * w + moff[k]
        b1 = min(y1 >> k, mrows[k] - 1) * w + moff[k]
        kap = max(max(mflat[b0 + a0], mflat[b0 + a1]), max(mflat[b1 + a0], mflat[b1 + a1]))
        if not (room > 0.0 and (dx * dx + dy * dy) * (kap / 8.0) > room):
            return kap
        kap = 0.0
        for j in range(hx.shape[0]):
            u = (ax - hx[j]) / hsx[j]
            v2 = (ay - hy[j]) / hsy[j]
            du = dx / hsx[j]
            dv = dy / hsy[j]
            t = -(u * du + v2 * dv) / max(du * du + dv * dv, 1e-300)
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            kap += weight[j] * psi(math.hypot(u + du * t, v2 + dv * t))
        return kap

    N = X.shape[0]
    M, n = B.shape
    length = np.zeros(N)
    threat = np.zeros(N)
    violations = np.zeros(N, dtype=np.int64)
    pen = np.zeros(N)
    Q = np.empty((M, 3))
    H = np.empty(M)
    f = np.empty(M)
    fmax = np.empty(M)
    dq = np.empty((M - 1, 3))
    h2 = np.empty(M - 1)
    sl = np.empty(M - 1)
    mseg = np.empty(M - 1)
    pieces = np.empty(M - 1)
    Kt = Cx.shape[0]
    k8 = kappa / 8.0
    for i in range(N):
        finite = True
        for j in range(X.shape[1]):
            finite = finite and math.isfinite(X[i, j])
        if not finite:  # as numpy's terms of such a row: no number (and no loop on it)
            length[i] = threat[i] = pen[i] = math.nan
            continue
        for m in range(M):
            for c in range(3):
                acc = 0.0
                for j in range(n):
                    acc += B[m, j] * X[i, 3 * j + c]
                Q[m, c] = acc + OFF[m, c]
        L = 0.0
        for s in range(M - 1):
            for c in range(3):
                dq[s, c] = Q[s + 1, c] - Q[s, c]
            h2[s] = dq[s, 0] * dq[s, 0] + dq[s, 1] * dq[s, 1]
            sl[s] = math.sqrt(h2[s] + dq[s, 2] * dq[s, 2])
            L += sl[s]
        length[i] = L
        for m in range(M):
            H[m] = height(Q[m, 0], Q[m, 1])
        nv = 0
        p = 0.0
        # The floor (sign 1), then the ceiling (sign -1): deficits s h + c - s z.
        for sign in (1.0, -1.0):
            if sign < 0.0 and not agl > 0.0:
                break
            c0 = clearance if sign > 0.0 else -agl
            for m in range(M):
                f[m] = (sign * H[m] + c0) - sign * Q[m, 2]
            for s in range(M - 1):
                ends = max(f[s], f[s + 1])
                mf = h2[s] * k8
                pieces[s] = 1.0
                if ends + mf > 0.0:
                    kap = curvature(Q[s, 0], Q[s, 1], dq[s, 0], dq[s, 1], -ends)
                    mf = h2[s] * (kap / 8.0)
                    if ends + mf > 0.0:
                        ps = max(float(math.ceil(sl[s] / spacing)), 1.0)
                        pieces[s] = ps
                        mf = mf / (ps * ps)
                mseg[s] = mf
            for m in range(1, M - 1):
                f[m] += max(mseg[m - 1], mseg[m])
            for s in range(M - 1):
                ps = pieces[s]
                if ps > 1.0:
                    for q in range(1, int(ps)):
                        frac = q / ps
                        px = dq[s, 0] * frac + Q[s, 0]
                        py = dq[s, 1] * frac + Q[s, 1]
                        pz = sign * (dq[s, 2] * frac + Q[s, 2])
                        fi = (sign * height(px, py) + c0) - pz + mseg[s]
                        if fi > 0.0:
                            nv += 1
                            p += fi + 1.0
            for m in range(M):
                if sign > 0.0 or f[m] > fmax[m]:
                    fmax[m] = f[m]
        for m in range(M):
            if fmax[m] > 0.0:
                nv += 1
                p += fmax[m] + 1.0
        # The box: only a path whose waypoints leave it can leave it.
        leaves = False
        for j in range(lb.shape[0]):
            if X[i, j] < lb[j] or X[i, j] > ub[j]:
                leaves = True
        if leaves:
            for m in range(M):
                out = 0.0
                for c in range(3):
                    out += max(bmin[c] - Q[m, c], 0.0) + max(Q[m, c] - bmax[c], 0.0)
                if out > 0.0:
                    nv += 1
                    p += out + 1.0
        T = 0.0
        for s in range(M - 1):
            dx = dq[s, 0]
            dy = dq[s, 1]
            inv = 1.0 / max(dx * dx + dy * dy, 1e-300)
            for k in range(Kt):
                px = Cx[k] - Q[s, 0]
                py = Cy[k] - Q[s, 1]
                t = (px * dx + py * dy) * inv
                if t < 0.0:
                    t = 0.0
                elif t > 1.0:
                    t = 1.0
                px -= t * dx
                py -= t * dy
                d = math.sqrt(px * px + py * py)
                b = band[k] - d
                if b > 0.0:
                    T += (b if b < S else S) * sl[s]
                e = reach[k] - d
                if e >= 0.0:
                    nv += 1
                    p += e + 1.0
        threat[i] = T
        violations[i] = nv
        pen[i] = p
    return length, threat, violations, pen


def _lattice_graph(free, Z, ground, blocked2, band, offsets, hs, order, s_link, g_link):
    """
    Return the CSR arrays (indptr, indices, data) of the corridor lattice, both directions.

    Terrain-following layers (``corridors._lattice``): the edge between node a = (i, j, k)
    and a + offsets[o] exists where both are free, both clear the ground at the edge's
    midpoint column and that column is outside every threat; its weight is the edge's
    length times one plus the threat band of its ends and midpoint. Each row lists its
    neighbours in the order of ``order`` (the 26 directions by their index offset, 13
    offsets then their negatives, as 0..12 and 13..25), so its columns come sorted, then
    the start (column n) and the goal (n + 1) where ``s_link`` or ``g_link`` (n,) has a
    weight (not NaN); then the rows of the start and the goal. The same IEEE operations in
    the same order as numpy's code, and an edge's weight is computed from its lower end in
    both of its rows: numpy's graph (``coo_matrix(...).tocsr()``), bit for bit.
    """
    nx, ny, nz = free.shape
    n = nx * ny * nz
    n_off = offsets.shape[0]
    cap = 2 * n_off * n + 4 * n  # the 26 neighbours of each node, and its start and goal links
    indptr = np.zeros(n + 3, dtype=np.intp)
    indices = np.empty(cap, dtype=np.int32)
    data = np.empty(cap)
    m = 0
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                v = (i * ny + j) * nz + k
                for q in range(2 * n_off):
                    o = order[q]
                    f = o if o < n_off else o - n_off
                    dx, dy, dz = offsets[f, 0], offsets[f, 1], offsets[f, 2]
                    if o < n_off:  # this node is the edge's lower end a
                        ai, aj, ak = i, j, k
                    else:  # ... its upper end: a is back along the offset
                        ai, aj, ak = i - dx, j - dy, k - dz
                    bi, bj, bk = ai + dx, aj + dy, ak + dz
                    if min(ai, aj, ak, bi, bj, bk) < 0 or ai >= nx or bi >= nx:
                        continue
                    if aj >= ny or bj >= ny or ak >= nz or bk >= nz:
                        continue
                    mi, mj = 2 * ai + dx, 2 * aj + dy
                    if blocked2[mi, mj] or not (free[ai, aj, ak] and free[bi, bj, bk]):
                        continue
                    za, zb = Z[ai, aj, ak], Z[bi, bj, bk]
                    if min(za, zb) < ground[mi, mj]:
                        continue
                    expo = (band[2 * ai, 2 * aj] + 2.0 * band[mi, mj]) + band[2 * bi, 2 * bj]
                    d = zb - za
                    h = hs[f]
                    indices[m] = (
                        (bi * ny + bj) * nz + bk if o < n_off else (ai * ny + aj) * nz + ak
                    )
                    data[m] = math.sqrt(h * h + d * d) * (1.0 + expo / 4.0)
                    m += 1
                if not math.isnan(s_link[v]):
                    indices[m] = n
                    data[m] = s_link[v]
                    m += 1
                if not math.isnan(g_link[v]):
                    indices[m] = n + 1
                    data[m] = g_link[v]
                    m += 1
                indptr[v + 1] = m
    for link, row in ((s_link, n), (g_link, n + 1)):
        for v in range(n):
            if not math.isnan(link[v]):
                indices[m] = v
                data[m] = link[v]
                m += 1
        indptr[row + 1] = m
    return indptr, indices[:m], data[:m]


def _repair_fits(
    B, start, goal, W, pinv, off, T, hx, hy, hsx, hsy, hh, lift, agl, tx, ty, reach, lb, ub, rounds
):
    """
    Return the fits of ``corridors.repair_fit`` (rounds + 1, 3n) and how many there are.

    Its loop on hill terrain: each round samples the last fit's spline, pushes the
    targets T (M, 3; updated in place) of the samples below the ground + lift (clearance +
    REPAIR_LIFT), above the ground + agl (the ceiling less REPAIR_LIFT; inf for none) or
    inside a threat's reach out, and fits again (pinv, clipped to the box), until nothing
    is pushed. The same formulas as numpy's, summed in another order.
    """
    M, n2 = B.shape
    n = n2 - 2
    fits = np.empty((rounds + 1, 3 * n))
    fits[0] = W
    count = 1
    Q = np.empty((M, 3))
    for _ in range(rounds):
        w = fits[count - 1]
        for m in range(M):
            for d in range(3):
                q = B[m, 0] * start[d] + B[m, n + 1] * goal[d]
                for j in range(n):
                    q += B[m, j + 1] * w[3 * j + d]
                Q[m, d] = q
        pushed = False
        for m in range(M):
            x, y, z = Q[m, 0], Q[m, 1], Q[m, 2]
            g0 = 0.0
            gx = 0.0
            gy = 0.0
            for k in range(hx.size):
                u = (x - hx[k]) / hsx[k]
                v = (y - hy[k]) / hsy[k]
                e = math.exp(-(u * u) - v * v)
                g0 += e * hh[k]
                gx += e * u * (-2.0 * hh[k] / hsx[k])
                gy += e * v * (-2.0 * hh[k] / hsy[k])
            deficit = max(g0 + lift - z, 0.0) / (1.0 + gx * gx + gy * gy)
            px, py, pz = -gx * deficit, -gy * deficit, deficit
            pz -= max(z - (g0 + agl), 0.0)  # agl inf: no ceiling, no push
            for k in range(tx.size):
                dx, dy = x - tx[k], y - ty[k]
                dd = math.hypot(dx, dy)
                out = max(reach[k] - dd, 0.0) / max(dd, 1e-9)
                px += out * dx
                py += out * dy
            if px != 0.0 or py != 0.0 or pz != 0.0:
                pushed = True
            T[m, 0] += px
            T[m, 1] += py
            T[m, 2] += pz
        if not pushed:
            break
        for j in range(n):
            for d in range(3):
                f = 0.0
                for m in range(M):
                    f += pinv[j, m] * (T[m, d] - off[m, d])
                i = 3 * j + d
                fits[count, i] = min(max(f, lb[i]), ub[i])
        count += 1
    return fits, count


def _free_segments(A, B, step, tx, ty, reach, expo, hh, low, ceiling, band_edge, S, weight):
    """
    Return which segments A_i B_i (k, 3) are free, and their costs: two (k,).

    ``corridors._FreeSpace._segments`` on hill terrain: a segment is free if its 2-D
    distance to every threat's axis is above ``reach`` and none of its samples, every
    ``step`` along it, is below the ground + ``low`` or above the ground + ``ceiling``
    (inf: none); its cost is its length times one plus ``weight`` times the threat band
    (depth under ``band_edge``, at most S, summed over the threats) averaged over its
    samples (weight 0: the length). The same formulas as numpy's, summed in another order.
    """
    k = A.shape[0]
    ok = np.ones(k, dtype=np.bool_)
    cost = np.empty(k)
    for i in range(k):
        ax, ay, az = A[i, 0], A[i, 1], A[i, 2]
        dx, dy, dz = B[i, 0] - ax, B[i, 1] - ay, B[i, 2] - az
        inv = 1.0 / max(dx * dx + dy * dy, 1e-300)
        for t in range(tx.size):
            px, py = tx[t] - ax, ty[t] - ay
            f = min(max((px * dx + py * dy) * inv, 0.0), 1.0)
            px -= f * dx
            py -= f * dy
            if not math.sqrt(px * px + py * py) > reach[t]:
                ok[i] = False
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        m = max(int(math.ceil(length / step)), 1)
        band = 0.0
        for p in range(m + 1):
            f = p / m
            x, y, z = ax + dx * f, ay + dy * f, az + dz * f
            ground = 0.0
            for h in range(hh.size):
                e = x * x * expo[0, h] + x * expo[1, h] + y * y * expo[2, h] + y * expo[3, h]
                ground += hh[h] * math.exp(e + expo[4, h])
            if z < ground + low or z > ground + ceiling:
                ok[i] = False
            if weight != 0.0:
                for t in range(tx.size):
                    band += min(max(band_edge[t] - math.hypot(x - tx[t], y - ty[t]), 0.0), S)
        cost[i] = length * (1.0 + weight * (band / (m + 1))) if weight != 0.0 else length
    return ok, cost


def _cover_nodes(covered, nodes, reach):
    """
    Set ``covered`` (nx, ny, nz) within ``reach`` steps (each axis) of flat ``nodes``.

    ``corridors._cover``: scipy's ``maximum_filter`` of the marked nodes, size 2 reach + 1,
    zeros outside, or-ed into ``covered``, for the few dozen nodes of a path.
    """
    nx, ny, nz = covered.shape
    for v in nodes:
        i, rest = divmod(v, ny * nz)
        j, k = divmod(rest, nz)
        for a in range(max(0, i - reach), min(nx, i + reach + 1)):
            for b in range(max(0, j - reach), min(ny, j + reach + 1)):
                for c in range(max(0, k - reach), min(nz, k + reach + 1)):
                    covered[a, b, c] = True


def compiled() -> Any:
    """
    Return the compiled ``_smooth_objective``, or None when the refinement is not to use it.

    None without numba or with ``GRKOA_NUMBA=0``, and also when numba is there but its
    import or the kernels' first calls fail (a numba too old or broken): then a warning
    says why, and the numpy code runs in this process. The first call imports numba and
    loads (or compiles) the kernels; a concurrent one waits for it.
    """
    return _loaded().smooth


def compiled_terms() -> Any:
    """Return the compiled ``_path_terms``, or None: the same verdict as ``compiled``."""
    return _loaded().terms


def compiled_graph() -> Any:
    """Return the compiled ``_lattice_graph``, or None: the same verdict as ``compiled``."""
    return _loaded().graph


def compiled_repair() -> Any:
    """Return the compiled ``_repair_fits``, or None: the same verdict as ``compiled``."""
    return _loaded().repair


def compiled_segments() -> Any:
    """Return the compiled ``_free_segments``, or None: the same verdict as ``compiled``."""
    return _loaded().segments


def compiled_cover() -> Any:
    """Return the compiled ``_cover_nodes``, or None: the same verdict as ``compiled``."""
    return _loaded().cover


def path_terms(cost) -> Any:
    """
    Return the compiled terms of a pipeline's PathCost, X (N, 3n) -> four (N,), or None.

    For ``PathCost(compiled=path_terms)``: None where the kernel does not apply (the
    paper's global margin, grid terrain) or is not to be used (``compiled_terms``); else
    a function of a population that returns (length, threat, violations, penalty sum),
    the kernel's arguments taken from the cost and its world once, here.
    """
    s = cost.scenario
    t = s.terrain
    if not cost.local_margin or s.terrain_source != 'hills':
        return None
    kernel = compiled_terms()
    if kernel is None:
        return None
    expo, moments = t.product_form()
    flat, offset, width, rows, geo = t.curvature_map()
    reach = s.effective_threats_radius + s.uav_diameter
    traj = cost.trajectory

    def own(a, dtype=np.float64):  # a writable C-ordered copy: one numba signature
        return np.array(a, dtype=dtype, order='C')

    args = (
        own(traj.inner_basis),
        own(traj.offset),
        own(expo),
        own(moments[:, 0]),
        own(t.x),
        own(t.y),
        own(t.sx),
        own(t.sy),
        own(t.curvature_weights()),
        own(flat),
        own(offset, np.intp),
        own(width, np.intp),
        own(rows, np.intp),
        own(geo),
        float(MAP_CELLS),
        float(s.clearance),
        float(cost.check_spacing),
        float(s.curvature_bound),
        float(s.max_height_agl),
        own(s.bounds_min),
        own(s.bounds_max),
        own(cost.lb),
        own(cost.ub),
        own(s.effective_threats_x),
        own(s.effective_threats_y),
        own(reach),
        own(reach + s.safety_margin),
        float(s.safety_margin),
    )

    def terms(X):
        return kernel(np.array(X, dtype=np.float64, order='C').reshape(-1, cost.dimension), *args)

    return terms


def warm() -> None:
    """Import numba and load the kernels now (``compiled``), if they are to be used at all."""
    _loaded()


def _loaded() -> Kernels:
    """Return the kernels, each a dispatcher, or None where numpy is to run."""
    global _kernel
    with _lock:
        if _kernel is None:
            _kernel = _first_load() if AVAILABLE else False
        return _kernel or Kernels()


def _first_load() -> Any:
    e = np.zeros(0)
    try:
        import numba

        smooth = numba.njit(cache=True, nogil=True)(_smooth_objective)
        smooth(  # the types of refine.SmoothObjective's call: one signature
            np.zeros((2, 3)),
            np.zeros((3, 2)),
            np.zeros((3, 3)),
            2,
            e,
            e,
            e,
            e,
            1.0,
            0.5,
            0.75,
            1.0,
            10.0,
            np.zeros((5, 0)),
            np.zeros((0, 5)),
            2.0,
            math.inf,
            2,
        )
        terms = numba.njit(cache=True, nogil=True)(_path_terms)
        i0, i1 = np.zeros(1, dtype=np.intp), np.ones(1, dtype=np.intp)
        terms(  # the types of path_terms' call: one signature
            np.zeros((1, 3)),
            np.zeros((2, 1)),
            np.zeros((2, 3)),
            np.zeros((5, 0)),
            e,
            e,
            e,
            e,
            e,
            e,
            np.zeros(1),
            i0,
            i1,
            i1,
            np.ones(4),
            1.0,
            2.0,
            1.0,
            0.0,
            0.0,
            np.zeros(3),
            np.ones(3),
            np.zeros(3),
            np.ones(3),
            e,
            e,
            e,
            e,
            1.0,
        )
        graph = numba.njit(cache=True, nogil=True)(_lattice_graph)
        b = np.zeros((1, 1, 1), dtype=np.bool_)
        f = np.zeros((1, 1, 1))
        graph(  # the types of corridors._lattice's call: one signature
            b,
            f,
            f[0],
            b[0],
            f[0],
            np.zeros((1, 3), dtype=np.intp),
            np.ones(1),
            np.arange(2, dtype=np.intp),  # one offset and its negative
            f[0, 0],
            f[0, 0],
        )
        repair = numba.njit(cache=True, nogil=True)(_repair_fits)
        e2 = np.zeros((1, 3))
        repair(  # the types of corridors.repair_fit's call: one signature
            np.ones((1, 3)),
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            np.zeros((1, 1)),
            e2,
            e2.copy(),
            e,
            e,
            e,
            e,
            e,
            1.0,
            0.0,
            e,
            e,
            e,
            np.zeros(3),
            np.ones(3),
            1,
        )
        segments = numba.njit(cache=True, nogil=True)(_free_segments)
        segments(  # the types of corridors._FreeSpace's call: one signature
            np.zeros((1, 3)),
            np.ones((1, 3)),
            1.0,
            e,
            e,
            e,
            np.zeros((5, 0)),
            e,
            0.0,
            math.inf,
            e,
            1.0,
            0.0,
        )
        cover = numba.njit(cache=True, nogil=True)(_cover_nodes)
        cover(np.zeros((2, 2, 2), dtype=np.bool_), np.zeros(1, dtype=np.intp), 1)
    except Exception as exc:  # noqa: BLE001 - any failure: the numpy code instead
        warnings.warn(f'the compiled kernels are not used (numpy instead): {exc}')
        return False
    return Kernels(smooth, terms, graph, repair, segments, cover)
