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
Local refinement of a path: a gradient method on the spline's waypoints.

The objective is the planner's own length + threat-band cost, plus smooth quadratic
penalties that keep the path off the terrain and out of the threat cylinders, all with
analytic gradients (no finite differences)::

    J_s(W) = L + w_T T + mu (sum_p max(0, g_p)^2 + max(0, c_p)^2 + sum_sk max(0, e_sk)^2)

- ``L``: length of the sampled polyline, ``T``: the threat band of the cost (Phung's
  ``T_k(d) = (R_k + D + S) - d`` in the band, times each segment's length), both exactly as
  ``PathCost`` computes them for a path that violates nothing;
- ``g_p = terrain(x_p, y_p) + clearance + margin - z_p`` at the samples and at ``dense - 1``
  points inside every segment; the margin covers the terrain's bend between two such
  points (from the terrain's curvature bound along the starting path) plus a small
  reserve for the penalty's give; with a ceiling ``uav.max_height_agl`` H, likewise
  ``c_p = z_p - terrain(x_p, y_p) - H + margin``;
- ``e_sk = R_k + D + threat_margin - d_sk``, d_sk the exact horizontal distance from threat
  axis k to segment s;
- the box: the waypoints are box-bounded (L-BFGS-B bounds), and a B-spline stays in its
  control points' convex hull, so the whole path stays in the box.

A refined path is only a proposal: the caller accepts it only if ``check_path`` does
(pipeline.py), so a path that cuts a hill between the checked points is never published.
"""

import math
from typing import Any, Callable, Optional

import numpy as np
from scipy.optimize import minimize

from . import kernels
from .stoppable import Stopped
from ..path.cost import PathCost
from ..path.trajectory import basis_matrix

# L-BFGS-B stops when an iteration lowers J_s by less than this fraction of it.
FTOL = 1e-7


class SmoothObjective:
    """J_s and its gradient for one ``PathCost`` (scenario, start, goal, n, M)."""

    def __init__(
        self,
        cost: PathCost,
        dense: int = 3,
        terrain_margin: Optional[float] = None,
        threat_margin: float = 0.2,
        mu: float = 10.0,
        step_hint: float = None,
        band_eps: float = 0.5,
        power: int = 2,
        strict: bool = False,
        samples: Optional[int] = None,
        kappa: Optional[float] = None,
        compiled: Optional[bool] = None,
    ):
        s = cost.scenario
        self.cost = cost
        self.mu = float(mu)
        self.n = cost.trajectory.n
        maps = _maps(cost, samples, dense)
        M = maps['samples']
        # The terrain's bend: near the starting path (refine()), else over the whole box.
        kappa = s.curvature_bound if kappa is None else float(kappa)
        if terrain_margin is None:
            # The terrain's bend between two check points here, plus a reserve for the
            # give of the penalty; ``strict`` adds the margin that the objective itself
            # asks of its own check points (pieces of at most check_spacing).
            h = (
                step_hint
                if step_hint is not None
                else np.linalg.norm(cost.goal - cost.start) / (M - 1) * 2.0
            ) / dense
            piece = min(cost.check_spacing, h * dense) if strict else 0.0
            terrain_margin = kappa * (h * h + piece * piece) / 8.0 + 0.05
        self.terrain_margin = float(terrain_margin)
        self.threat_margin = float(threat_margin)
        self._floor = s.clearance + self.terrain_margin
        # The ceiling's margin: the same, but never more than a quarter of the band.
        self._ceiling = (
            s.max_height_agl - min(self.terrain_margin, 0.25 * (s.max_height_agl - s.clearance))
            if s.max_height_agl > 0
            else None
        )
        self._gradient = s.terrain.gradient_function()
        # Every threat the cost sees: the explicit cylinders, then the hills' own.
        self._reach = s.effective_threats_radius + s.uav_diameter  # (Kt,)
        self._band = self._reach + s.safety_margin
        self._reach_col, self._band_col = self._reach[:, None], self._band[:, None]
        self._S = s.safety_margin
        self.threat_weight = cost.threat_weight
        self.band_eps = float(band_eps)
        self.power = int(power)
        self.evaluations = 0
        # The hot loop's constants (value_and_grad): the stacked maps of the samples and
        # the check points, the threat axes as x + iy, the band's pieces.
        self._M = M
        self._map, self._map_T, self._map_off = maps['map'], maps['map_T'], maps['map_off']
        self._C = (s.effective_threats_x + 1j * s.effective_threats_y)[:, None]  # (Kt, 1)
        self._guard = self._reach_col + self.threat_margin
        self._inv_eps = 1.0 / self.band_eps
        self._cap = self._S - self.band_eps / 2
        # The compiled kernel (kernels.compiled), on hill terrain when numba works, unless
        # compiled is False; its arguments, in its order.
        product_form = getattr(s.terrain, 'product_form', None)
        self._kernel: Any = None
        self._kernel_args: tuple = ()
        if compiled is not False and product_form is not None:
            self._kernel = kernels.compiled()
        if self._kernel is not None and product_form is not None:  # (both: for mypy)
            expo, moments = product_form()

            def own(a):  # a writable C-ordered copy: one numba signature for every call
                return np.array(a, dtype=np.float64, order='C')

            self._kernel_args = (
                own(self._map),
                own(self._map_off),
                int(M),
                own(s.effective_threats_x),
                own(s.effective_threats_y),
                own(self._band),
                own(self._reach + self.threat_margin),
                float(self._S),
                float(self.band_eps),
                float(self._cap),
                float(self.threat_weight),
                float(self.mu),
                own(expo),
                own(moments),
                float(self._floor),
                math.inf if self._ceiling is None else float(self._ceiling),
                int(self.power),
            )

    def value_and_grad(self, w: np.ndarray):
        """
        J_s(w) and dJ_s/dw for one decision vector w (3n,).

        Overhead-bound (arrays of a few hundred numbers): the samples and the check points
        come from one product with the stacked maps, and go back through its transpose;
        the threats' horizontal geometry is in complex numbers (x + iy), one array where
        the x and y planes took two.
        """
        self.evaluations += 1
        if self._kernel is not None:
            W = np.ascontiguousarray(w, dtype=float).reshape(self.n, 3)
            J, grad = self._kernel(W, *self._kernel_args)
            return float(J), grad.ravel()
        add = np.add.reduce  # ndarray.sum's own reduction, without its wrapper
        W = np.asarray(w, dtype=float).reshape(self.n, 3)
        X = self._map @ W  # (M + p, 3): the samples, then the check points
        X += self._map_off
        M = self._M
        Q, P = X[:M], X[M:]
        GX = np.empty_like(X)  # dJ / dX
        G = GX[:M]
        dQ = Q[1:] - Q[:-1]  # (S, 3), S = M - 1
        sq = dQ * dQ
        h2 = sq[:, 0] + sq[:, 1]  # horizontal length^2
        seg = h2 + sq[:, 2]
        np.sqrt(seg, out=seg)  # (S,)
        J = add(seg)
        wl = None  # the weight of each segment's length, beyond 1
        if self._reach.size:
            # x + iy of the samples and of the steps: views of X and dQ, no copies.
            Z = Q[:, :2].view(complex)[:, 0]  # (M,)
            Dz = dQ[:, :2].view(complex)[:, 0]  # (S,)
            PC = self._C - Z[:-1]  # (Kt, S): C - A
            t = (PC * Dz.conj()).real
            t *= 1.0 / np.maximum(h2, 1e-300)
            np.maximum(t, 0.0, out=t)  # clipped to [0, 1]
            np.minimum(t, 1.0, out=t)
            R = PC - t * Dz  # C - p(t)
            d = np.abs(R)  # (Kt, S)
            # Band: b = clip(band - d, 0, S) times the segment's length, its corner at the
            # band's edge rounded over eps (b = x^2 / (2 eps) for x = band - d < eps):
            # with lo = max(x, 0) and m = min(lo, eps), b = m (lo - m / 2) / eps.
            bd = self._band_col - d
            lo = np.maximum(bd, 0.0)
            m = np.minimum(lo, self.band_eps)
            b = m * -0.5
            b += lo
            b *= m
            b *= self._inv_eps
            np.minimum(b, self._cap, out=b)
            bs = add(b, axis=0)  # (S,)
            tw = self.threat_weight
            J += tw * (bs @ seg)
            wl = tw * bs
            db = m * self._inv_eps  # -d b / d d
            db[bd > self._S] = 0.0
            # Collision penalty: mu max(0, reach + margin - d)^2.
            ep = self._guard - d
            np.maximum(ep, 0.0, out=ep)
            J += self.mu * np.vdot(ep, ep)
            # d J / d d, divided by d: d d / d A = -(1 - t) R / d, d d / d B = -t R / d.
            f = db * (tw * seg)
            f += (2.0 * self.mu) * ep
            f /= np.maximum(d, 1e-12)
            gz = (f * R).view(float).reshape(t.shape + (2,))  # d J / d p(t): (Kt, S, x y)
            tg = add(gz * t[:, :, None], axis=0)  # (S, 2): to the segment's end
            sg = add(gz, axis=0)
            sg -= tg  # to its start
            G[:-1, :2] = sg
            G[-1, :2] = 0.0
            G[1:, :2] += tg
            G[:, 2] = 0.0
        else:
            G[:] = 0.0
        # d len / dQ: +U to the segment's end, -U to its start, U = dQ / seg, times 1 + wl.
        k = 1.0 / np.maximum(seg, 1e-12)
        if wl is not None:
            wl += 1.0
            k *= wl
        WU = dQ * k[:, None]
        G[1:] += WU
        G[:-1] -= WU
        # Terrain penalty at the check points.
        h, hx, hy = self._gradient(P[:, 0], P[:, 1])
        g = h - P[:, 2]
        g += self._floor
        gp = np.maximum(g, 0.0)
        GP = GX[M:]
        if self.power == 3:
            gq = gp * gp
            J += self.mu * (gq @ gp)
            c = (3.0 * self.mu) * gq
        else:
            J += self.mu * np.vdot(gp, gp)
            c = (2.0 * self.mu) * gp
        if self._ceiling is not None:  # above ground + H: down
            q = P[:, 2] - h
            q -= self._ceiling
            np.maximum(q, 0.0, out=q)
            J += self.mu * np.vdot(q, q)
            c -= (2.0 * self.mu) * q
        np.multiply(c, hx, out=GP[:, 0])
        np.multiply(c, hy, out=GP[:, 1])
        np.negative(c, out=GP[:, 2])
        grad = self._map_T @ GX  # (n, 3)
        return float(J), grad.ravel()


def _maps(cost: PathCost, samples: Optional[int], dense: int) -> dict:
    """
    Return the maps from the waypoints of ``cost`` to a curve's samples and check points.

    ``samples`` other than the cost's (None): a coarser curve, for a cheap first look. The
    terrain check points are the samples and ``dense - 1`` points inside each segment, all
    linear in the samples: P = A Q, so P = (A Bi) W + A off. Read-only arrays, kept in
    ``cost.cache`` and shared by every SmoothObjective of the same cost and curve: a plan
    refines from several starts on one cost, each run needing the same maps.
    """
    per_cost = cost.cache.setdefault('refine.maps', {})
    key = (samples, int(dense))
    if key not in per_cost:
        n = cost.trajectory.n
        B = cost.trajectory.B if samples is None else basis_matrix(n, samples)
        Bi = B[:, 1:-1]  # (M, n)
        off = np.outer(B[:, 0], cost.start) + np.outer(B[:, -1], cost.goal)  # (M, 3)
        Bt, offt = _check_point_maps(Bi, off, dense)  # (P, n), (P, 3)
        stacked = np.vstack([Bi, Bt])  # (M + P, n): the samples, then the check points
        maps = {
            'samples': Bi.shape[0],
            'map': stacked,
            'map_T': np.ascontiguousarray(stacked.T),
            'map_off': np.vstack([off, offt]),
        }
        for v in (maps['map'], maps['map_T'], maps['map_off']):
            v.flags.writeable = False
        per_cost[key] = maps
    return per_cost[key]


# Segments per block of the check-point map (_check_point_maps).
SEGMENT_BLOCK = 64


def _check_point_maps(Bi: np.ndarray, off: np.ndarray, dense: int):
    """
    Return A Bi (P, n) and A off (P, 3): the terrain check points as linear maps.

    A (P, M) takes the M samples to the inner samples and ``dense - 1`` points inside each
    segment, (1 - f) Q_r + f Q_{r+1}. Each row of A has two non-zeros, so the product is
    taken in blocks of SEGMENT_BLOCK segments against the samples they touch: O(M) time
    and memory instead of the O(M^2) of the whole matrix (2.4 GB at 10,000 samples).
    Each entry is the same two-term sum either way (here, at 100 samples, the same bits).
    """
    M = Bi.shape[0]
    f = np.arange(1, dense) / dense  # (dense-1,)
    rb = SEGMENT_BLOCK
    A = np.zeros((rb * (dense - 1), rb + 1))  # one block of A
    r = np.arange(rb)
    for j, fj in enumerate(f):
        A[r * (dense - 1) + j, r] = 1.0 - fj
        A[r * (dense - 1) + j, r + 1] = fj
    maps, offsets = [Bi[1:-1]], [off[1:-1]]  # start, goal fixed and valid
    for r0 in range(0, M - 1, rb):
        k = min(rb, M - 1 - r0)  # segments r0 .. r0 + k - 1
        Ab = A[: k * (dense - 1), : k + 1]
        r1 = r0 + k + 1
        maps.append(Ab @ Bi[r0:r1])
        offsets.append(Ab @ off[r0:r1])
    return np.vstack(maps), np.vstack(offsets)


def refine(
    cost: PathCost,
    x0: np.ndarray,
    max_iter: int = 60,
    should_stop: Optional[Callable[[], bool]] = None,
    **options,
):
    """
    L-BFGS-B from x0 (3n,) on J_s; return (x, J_s(x), iterations, stopped, evaluations).

    ``should_stop`` is polled at every evaluation of J_s; when it turns true the run ends
    at once and the best point evaluated so far is returned. ``options`` go to
    ``SmoothObjective``.
    """
    Q = cost.path(np.asarray(x0, dtype=float))
    if 'step_hint' not in options:  # the terrain margin: from x0's longest step
        options['step_hint'] = 1.25 * float(np.hypot(*np.diff(Q[:, :2], axis=0).T).max())
    if 'kappa' not in options and cost.local_margin:  # and the terrain's bend near x0
        options['kappa'] = cost.scenario.terrain.path_curvature(Q)
    obj = SmoothObjective(cost, **options)
    best = {'f': math.inf, 'x': np.array(x0, dtype=float)}
    last: dict = {'x': b'', 'g': None}  # fun's last point (its bytes) and gradient, for jac

    def fun(w):
        if should_stop is not None and should_stop():
            raise Stopped()
        w = np.array(w, dtype=float)
        f, g = obj.value_and_grad(w)
        last['x'], last['g'] = w.tobytes(), g
        if f < best['f']:
            best['f'], best['x'] = f, w
        return f

    def jac(w):
        # L-BFGS-B asks for the gradient where it has just asked for the value: the one
        # computed with it, for the same bits. (scipy's jac=True wrapper does the same,
        # with more overhead.)
        w = np.asarray(w, dtype=float)
        if w.tobytes() == last['x']:
            return last['g']
        return obj.value_and_grad(w)[1]

    bounds = list(zip(cost.lb, cost.ub))
    x0 = np.minimum(np.maximum(np.asarray(x0, dtype=float), cost.lb), cost.ub)
    try:
        res = minimize(
            fun,
            x0,
            jac=jac,
            method='L-BFGS-B',
            bounds=bounds,
            options={'maxiter': int(max_iter), 'ftol': FTOL, 'gtol': 1e-5, 'maxcor': 10},
        )
    except Stopped:
        return best['x'], best['f'], 0, True, obj.evaluations
    return best['x'], best['f'], int(res.nit), False, obj.evaluations
