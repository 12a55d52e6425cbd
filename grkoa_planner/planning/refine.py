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
from typing import Callable, Optional

import numpy as np
from scipy.optimize import minimize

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
    ):
        s = cost.scenario
        self.cost = cost
        self.mu = float(mu)
        self.n = cost.trajectory.n
        # ``samples`` other than the cost's: a coarser curve, for a cheap first look.
        B = cost.trajectory.B if samples is None else basis_matrix(self.n, samples)
        Bi = B[:, 1:-1]  # (M, n)
        off = np.outer(B[:, 0], cost.start) + np.outer(B[:, -1], cost.goal)  # (M, 3)
        M = Bi.shape[0]
        self.Bi, self.off = Bi, off
        # Terrain check points: the samples and dense - 1 points inside each segment, all
        # linear in the samples: P = A Q, so P = (A Bi) W + A off.
        self.Bt, self.offt = _check_point_maps(Bi, off, dense)  # (P, n), (P, 3)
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
        self._Cx = s.effective_threats_x[:, None]  # (Kt, 1)
        self._Cy = s.effective_threats_y[:, None]  # (Kt, 1)
        self._reach = s.effective_threats_radius + s.uav_diameter  # (Kt,)
        self._band = self._reach + s.safety_margin
        self._reach_col, self._band_col = self._reach[:, None], self._band[:, None]
        self._S = s.safety_margin
        self.threat_weight = cost.threat_weight
        self.band_eps = float(band_eps)
        self.power = int(power)
        self.evaluations = 0

    # ---- pieces -------------------------------------------------------------------------
    def _terrain_grad(self, P):
        """Terrain height and its x, y gradient at points P (p, 3): (p,), (p,), (p,)."""
        return self._gradient(P[:, 0], P[:, 1])

    def value_and_grad(self, w: np.ndarray):
        """J_s(w) and dJ_s/dw for one decision vector w (3n,)."""
        self.evaluations += 1
        W = np.asarray(w, dtype=float).reshape(self.n, 3)
        Q = self.Bi @ W + self.off  # (M, 3)
        G = np.zeros_like(Q)  # dJ/dQ
        dQ = np.diff(Q, axis=0)  # (M-1, 3)
        seg = np.sqrt((dQ * dQ).sum(axis=1))  # (M-1,)
        seg_safe = np.maximum(seg, 1e-12)
        U = dQ / seg_safe[:, None]  # d seg / d Q_{m+1}
        J = seg.sum()
        # d len / dQ: +U to the segment's end, -U to its start (weights added below).
        wl = np.ones_like(seg)  # weight of each length
        if self._reach.size:
            # x and y planes of (Kt, S) arrays: numpy is slow on a trailing axis of 2.
            Dx, Dy = dQ[:, 0], dQ[:, 1]  # (S,)
            inv = 1.0 / np.maximum(Dx * Dx + Dy * Dy, 1e-300)
            PCx = self._Cx - Q[:-1, 0]  # (Kt, S): C - A
            PCy = self._Cy - Q[:-1, 1]
            t = (PCx * Dx + PCy * Dy) * inv
            np.clip(t, 0.0, 1.0, out=t)
            Rx = PCx - t * Dx  # C - p(t)
            Ry = PCy - t * Dy
            d = np.sqrt(Rx * Rx + Ry * Ry)  # (Kt, S)
            # Band: b = clip(band - d, 0, S) times the segment's length, its corner at the
            # band's edge rounded over eps (b = x^2 / (2 eps) for x = band - d < eps).
            bd = self._band_col - d
            eps = self.band_eps
            lo = np.maximum(bd, 0.0)
            b = np.where(bd < eps, lo * lo * (0.5 / eps), bd - eps / 2)
            np.minimum(b, self._S - eps / 2, out=b)
            tw = self.threat_weight
            J += tw * float(b.sum(axis=0) @ seg)
            wl = wl + tw * b.sum(axis=0)
            db = np.minimum(lo * (1.0 / eps), 1.0)  # -d b / d d
            db[bd > self._S] = 0.0
            # Collision penalty: mu max(0, reach + margin - d)^2.
            ep = np.maximum(self._reach_col + self.threat_margin - d, 0.0)
            J += self.mu * float((ep * ep).sum())
            # d J / d d, divided by d: d d / d A = -(1 - t) R / d, d d / d B = -t R / d.
            f = -(tw * db * seg + 2.0 * self.mu * ep) / np.maximum(d, 1e-12)
            gx, gy = f * Rx, f * Ry
            sx, sy = gx.sum(axis=0), gy.sum(axis=0)  # (S,)
            tx, ty = (t * gx).sum(axis=0), (t * gy).sum(axis=0)
            G[:-1, 0] -= sx - tx
            G[:-1, 1] -= sy - ty
            G[1:, 0] -= tx
            G[1:, 1] -= ty
        WU = U * wl[:, None]
        G[1:] += WU
        G[:-1] -= WU
        # Terrain penalty at the check points.
        P = self.Bt @ W + self.offt  # (p, 3)
        h, hx, hy = self._terrain_grad(P)
        g = h + self._floor - P[:, 2]
        gp = np.maximum(g, 0.0)
        gq = gp * gp
        if self.power == 3:
            J += self.mu * (gq * gp).sum()
            c = 3.0 * self.mu * gq
        else:
            J += self.mu * gq.sum()
            c = 2.0 * self.mu * gp
        GP = np.stack([c * hx, c * hy, -c], axis=1)  # (p, 3)
        if self._ceiling is not None:  # above ground + H: down
            q = np.maximum(P[:, 2] - h - self._ceiling, 0.0)
            J += self.mu * float((q * q).sum())
            cq = 2.0 * self.mu * q
            GP += np.stack([-cq * hx, -cq * hy, cq], axis=1)
        grad = self.Bi.T @ G + self.Bt.T @ GP  # (n, 3)
        return float(J), grad.ravel()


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
    L-BFGS-B from x0 (3n,) on J_s; return (x, J_s(x), L-BFGS-B iterations, stopped).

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

    def fun(w):
        if should_stop is not None and should_stop():
            raise Stopped()
        f, g = obj.value_and_grad(w)
        if f < best['f']:
            best['f'], best['x'] = f, np.array(w, dtype=float)
        return f, g

    bounds = list(zip(cost.lb, cost.ub))
    x0 = np.minimum(np.maximum(np.asarray(x0, dtype=float), cost.lb), cost.ub)
    try:
        res = minimize(
            fun,
            x0,
            jac=True,
            method='L-BFGS-B',
            bounds=bounds,
            options={'maxiter': int(max_iter), 'ftol': FTOL, 'gtol': 1e-5, 'maxcor': 10},
        )
    except Stopped:
        return best['x'], best['f'], 0, True, obj.evaluations
    return best['x'], best['f'], int(res.nit), False, obj.evaluations
