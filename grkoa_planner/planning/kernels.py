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

The sums run in another order, so the values agree with numpy's to rounding, not bit for
bit (the tests find the same violation counts; a point exactly at a limit could fall
either way): the kernels are used by the default pipeline only, never by the paper's
modes, whose results stay as they were.

numba is optional, and imported only when the pipeline first asks for a kernel
(``compiled``, ``path_terms``): importing it costs about 0.8 s of CPU, and the kernels'
first calls in a process as much again to load them from numba's disk cache
(``cache=True``; the first process on a machine compiles them, several seconds). So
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
from typing import Any
import warnings

import numpy as np

from ..world.hills import MAP_CELLS

AVAILABLE = (
    os.environ.get('GRKOA_NUMBA', '1').strip() != '0'
    and importlib.util.find_spec('numba') is not None
)
_lock = threading.Lock()
_kernel: Any = None  # _loaded()'s verdict, once: the two dispatchers, or False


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


def compiled() -> Any:
    """
    Return the compiled ``_smooth_objective``, or None when the refinement is not to use it.

    None without numba or with ``GRKOA_NUMBA=0``, and also when numba is there but its
    import or the kernels' first calls fail (a numba too old or broken): then a warning
    says why, and the numpy code runs in this process. The first call imports numba and
    loads (or compiles) the kernels; a concurrent one waits for it.
    """
    return _loaded()[0]


def compiled_terms() -> Any:
    """Return the compiled ``_path_terms``, or None: the same verdict as ``compiled``."""
    return _loaded()[1]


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


def _loaded():
    """Return (the refinement's kernel, the cost's kernel), each a dispatcher or None."""
    global _kernel
    with _lock:
        if _kernel is None:
            _kernel = _first_load() if AVAILABLE else False
        return _kernel or (None, None)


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
    except Exception as exc:  # noqa: BLE001 - any failure: the numpy code instead
        warnings.warn(f'the compiled kernels are not used (numpy instead): {exc}')
        return False
    return smooth, terms
