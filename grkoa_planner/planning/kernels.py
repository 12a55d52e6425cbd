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
overhead; here one evaluation is one call. The sums run in another order, so the values
agree with numpy's to rounding, not bit for bit: the kernel is used by the default
pipeline's refinement only, never by the paper's modes, whose results stay as they were.

numba is optional, and imported only when a refinement first asks for the kernel
(``compiled``): importing it costs about 0.8 s of CPU, and the kernel's first call
in a process as much again to load it from numba's disk cache (``cache=True``; the first
process on a machine compiles it, a few seconds). So programs that never refine (the
paper's experiment) never pay it; a long-lived process (the node, the tests' fork server)
calls ``warm`` at its start. Whether the kernel is used depends only on the installation:
``AVAILABLE`` is whether numba can be imported and ``GRKOA_NUMBA=0`` is not set; the
first call waits for the load, so a plan never falls back to numpy because it came early.
"""

import importlib.util
import math
import os
import threading
from typing import Any
import warnings

import numpy as np

AVAILABLE = (
    os.environ.get('GRKOA_NUMBA', '1').strip() != '0'
    and importlib.util.find_spec('numba') is not None
)
_lock = threading.Lock()
_kernel: Any = None  # compiled()'s verdict, once: the dispatcher, or False


# A hill whose exponent at a point is below FAR is left out of the sums there: it would
# add less than e^-40 (4e-18) of its height, against the path's metres.
FAR = -40.0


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


def compiled() -> Any:
    """
    Return the compiled ``_smooth_objective``, or None when the refinement is not to use it.

    None without numba or with ``GRKOA_NUMBA=0``, and also when numba is there but its
    import or the kernel's first call fails (a numba too old or broken): then a warning
    says why, and the numpy code runs in this process. The first call imports numba and
    loads (or compiles) the kernel; a concurrent one waits for it.
    """
    global _kernel
    with _lock:
        if _kernel is None:
            _kernel = _first_load() if AVAILABLE else False
        return _kernel or None


def warm() -> None:
    """Import numba and load the kernel now (``compiled``), if it is to be used at all."""
    compiled()


def _first_load() -> Any:
    e = np.zeros(0)
    try:
        import numba

        kernel = numba.njit(cache=True, nogil=True)(_smooth_objective)
        kernel(  # the types of refine.SmoothObjective's call: one signature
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
    except Exception as exc:  # noqa: BLE001 - any failure: the numpy code instead
        warnings.warn(f'the compiled refinement kernel is not used (numpy instead): {exc}')
        return False
    return kernel
