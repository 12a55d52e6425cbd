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
The path cost of ALGORITHMS.md §5.3, evaluated on the smoothed path.

Decision vector: n waypoints x (x, y, z), absolute coordinates, bounded by the box.
The objective is computed on the sampled B-spline (the very polyline that is published),
vectorised over the population, ``(N, 3n) -> (N,)``::

    J = L + w_T * T + P * sum_violations (1 + depth)

- ``L``: polyline length of the M samples (the paper's "trajectory length").
- ``T``: threat exposure. For each segment and threat, Phung's band cost
  ``T_k(d) = (R_k + D + S) - d`` for ``R_k + D < d <= R_k + D + S`` (0 beyond), where d is the
  exact horizontal distance from the threat axis to the segment, weighted by the segment's
  length. It is the integral of T_k along the path, so it does not depend on M.
- violations, each costing the finite ``P`` (KOA's masses need finite costs, §1.9-6) plus
  its depth so that the optimiser feels which way is out:
  a check point below terrain + clearance + margin; a segment within ``R_k + D`` of a
  threat axis (analytic); a sample outside the box. A segment is proven clear from its
  two ends with the terrain's curvature bound kappa; one that cannot be is split into
  pieces at most ``check_spacing`` long, each check point carrying the margin
  ``kappa h^2 / 8`` (h the piece's horizontal length) that proves its piece clear
  (terrain_deficits): so a path the cost finds clear is one check_path accepts.

``check_path`` is the independent, exact verdict on one path, used for ``feasible``: threats
and bounds are exact for a polyline, and the terrain is checked at a fine spacing with a
margin equal to the worst-case error of linear interpolation between check points (from the
terrain's curvature bound), so a segment that dips into a hill between points is caught.
"""

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from .scenario import Scenario
from .trajectory import Trajectory

# Spacing of check_path's terrain check points: its margin, kappa h^2 / 8, is then a few
# millimetres on these forests.
VERDICT_SPACING = 0.05
BOUNDS_TOLERANCE = 1e-9


@dataclass(frozen=True)
class CostTerms:
    """Per-candidate terms of the objective, each (N,)."""

    length: np.ndarray
    threat: np.ndarray
    violations: np.ndarray   # number of violated checks
    penalty: np.ndarray      # P * sum(1 + depth) over violations
    cost: np.ndarray


class PathCost:
    """The UAV objective for one scenario, start and goal; callable on a population."""

    def __init__(self, scenario: Scenario, start, goal, n_waypoints: int = 5,
                 samples: int = 100, check_spacing: float = 1.0, threat_weight: float = 1.0,
                 penalty: float = 1e3):
        if not np.isfinite(check_spacing) or check_spacing <= 0:
            raise ValueError(f'cost.check_spacing={check_spacing!r} must be finite and > 0')
        if not np.isfinite(threat_weight) or threat_weight < 0:
            raise ValueError(f'cost.threat_weight={threat_weight!r} must be finite and >= 0')
        if not np.isfinite(penalty) or penalty <= 0:
            raise ValueError(f'cost.penalty={penalty!r} must be finite and > 0')
        self.scenario = scenario
        self.start = scenario.check_point('start', start)
        self.goal = scenario.check_point('goal', goal)
        self.trajectory = Trajectory(self.start, self.goal, n_waypoints, samples)
        self.threat_weight = float(threat_weight)
        self.penalty_weight = float(penalty)
        self.lb = np.tile(scenario.bounds_min, int(n_waypoints))   # (3n,)
        self.ub = np.tile(scenario.bounds_max, int(n_waypoints))   # (3n,)
        self.check_spacing = float(check_spacing)
        s = scenario
        # Margin of the terrain check: kappa h^2 / 8 covers a piece of horizontal length h
        # between two check points; the extra is check_path's own margin, so that a path
        # the cost finds clear is one that check_path accepts.
        self._kappa = s.curvature_bound
        self._slack = self._kappa * VERDICT_SPACING ** 2 / 8.0
        self._reach = s.threats_radius + s.uav_diameter                          # (Kt,)
        self._band = self._reach + s.safety_margin                               # (Kt,)
        self._threat_xy = np.stack([s.threats_x, s.threats_y], axis=-1)          # (Kt, 2)
        # -((x-x0)/sx)^2 - ((y-y0)/sy)^2 = F @ W with F = (x^2, x, y^2, y, 1): (5, Kh).
        ax, ay = 1.0 / s.hills_spread_x ** 2, 1.0 / s.hills_spread_y ** 2
        self._exponent = np.stack([-ax, 2 * ax * s.hills_x, -ay, 2 * ay * s.hills_y,
                                   -(ax * s.hills_x ** 2 + ay * s.hills_y ** 2)])
        self._work = None   # terrain work arrays, reused: a PathCost is not thread-safe

    @property
    def dimension(self) -> int:
        return self.lb.size

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Objective (N, 3n) -> (N,)."""
        return self.terms(X).cost

    def paths(self, X: np.ndarray) -> np.ndarray:
        """(N, 3n) -> (N, M, 3) smoothed, sampled paths."""
        return self.trajectory.sample(X)

    def path(self, x: np.ndarray) -> np.ndarray:
        """(3n,) -> (M, 3)."""
        return self.trajectory.sample(np.asarray(x)[None])[0]

    def terms(self, X: np.ndarray) -> CostTerms:
        """All terms of the objective for a population X (N, 3n)."""
        X = np.asarray(X, dtype=float)
        Q = self.trajectory.sample_xyz(X)                   # (3, N, M)
        x, y, z = Q
        N = x.shape[0]
        dQ = Q[:, :, 1:] - Q[:, :, :-1]                     # (3, N, M-1) segment steps
        dx, dy, dz = dQ
        seg_len = np.sqrt(dx * dx + dy * dy + dz * dz)      # (N, M-1)
        length = seg_len.sum(axis=1)                        # (N,)

        # Terrain: the samples, plus check points along every segment that the curvature
        # bound cannot prove clear from its ends alone (terrain_deficits, check_path).
        f, owner, fi = terrain_deficits(self._terrain, x, y, z, dx, dy, seg_len,
                                        self.scenario.clearance + self._slack,
                                        self.check_spacing, self._kappa)
        viol = f > 0                                        # (N, M)
        n_viol = viol.sum(axis=1)
        pen = ((f + 1.0) * viol).sum(axis=1)
        if fi.size:
            bad = fi > 0                                    # (T,)
            cand = owner[bad] // dx.shape[1]
            n_viol += np.bincount(cand, minlength=N)
            pen += np.bincount(cand, weights=fi[bad] + 1.0, minlength=N)

        # Bounds. The spline lies in its control points' convex hull, and the box is
        # convex, so only rows whose waypoints leave the box can put samples outside it.
        if (X < self.lb).any() or (X > self.ub).any():
            rows = np.flatnonzero(np.any((X < self.lb) | (X > self.ub), axis=1))
            Pr = np.stack([x[rows], y[rows], z[rows]], axis=-1)   # (r, M, 3)
            out = (np.maximum(self.scenario.bounds_min - Pr, 0.0)
                   + np.maximum(Pr - self.scenario.bounds_max, 0.0)).sum(axis=2)  # (r, M)
            n_viol[rows] += (out > 0).sum(axis=1)
            pen[rows] += ((out + 1.0) * (out > 0)).sum(axis=1)

        # Threats: exact horizontal distance from each axis to each segment.
        threat = np.zeros(N)
        if self._reach.size:
            d = _segment_distance(x[:, :-1], y[:, :-1], dx, dy, self._threat_xy)  # (Kt,N,M-1)
            band = self._band[:, None, None] - d
            np.maximum(band, 0.0, out=band)
            np.minimum(band, self.scenario.safety_margin, out=band)
            threat = np.einsum('knm,nm->n', band, seg_len)
            inside = self._reach[:, None, None] - d         # >= 0 is a collision
            hit = inside >= 0
            n_viol = n_viol + hit.sum(axis=(0, 2))
            inside += 1.0
            inside *= hit
            pen = pen + inside.sum(axis=(0, 2))

        penalty = self.penalty_weight * pen
        cost = length + self.threat_weight * threat + penalty
        return CostTerms(length=length, threat=threat, violations=n_viol,
                         penalty=penalty, cost=cost)

    def _terrain(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """
        Terrain height at points x, y of any shape (contiguous) -> the same shape.

        Each hill's exponent -((x-x0)/sx)^2 - ((y-y0)/sy)^2 is a linear form in the features
        (x^2, x, y^2, y, 1), so the exponents of all points and hills are one small matrix
        product, (N*Mc, 5) @ (5, Kh); then one exp and one matrix-vector product with the
        heights. This is the hottest step of the planner, and the product form is about
        three times faster than broadcasting (N*Mc, Kh) differences.
        """
        xf, yf = x.reshape(-1), y.reshape(-1)
        if self._work is None or self._work[0].shape[0] < xf.size:
            # Reused between calls: fresh arrays this size (~0.5 MB) are mapped anew by
            # malloc on every call, and the page faults cost more than the arithmetic.
            size = int(xf.size * 1.5)                       # room for the next, longer batch
            self._work = (np.empty((size, 5)), np.empty((size, self._exponent.shape[1])))
        F, E = (w[:xf.size] for w in self._work)           # (T, 5), (T, Kh)
        np.multiply(xf, xf, out=F[:, 0])
        F[:, 1] = xf
        np.multiply(yf, yf, out=F[:, 2])
        F[:, 3] = yf
        F[:, 4] = 1.0
        np.matmul(F, self._exponent, out=E)
        np.exp(E, out=E)
        return (E @ self.scenario.hills_height).reshape(x.shape)


def segment_axis_distance(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Exact 2-D distance from points C (K, 2) to segments A-B (..., 2): (K, ...)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    ax, ay = np.ascontiguousarray(A[..., 0]), np.ascontiguousarray(A[..., 1])
    return _segment_distance(ax, ay, B[..., 0] - ax, B[..., 1] - ay, np.asarray(C, float))


def _segment_distance(ax, ay, dx, dy, C):
    """
    Distance from points C (K, 2) to segments (ax, ay) + t (dx, dy), t in [0, 1].

    Coordinates come split and the K points go first, so that every operation runs over
    the long segment axis rather than over a trailing axis of length 2. Returns (K, ...).
    """
    denom = dx * dx + dy * dy                               # (...)
    inv = 1.0 / np.maximum(denom, 1e-300)   # a zero-length segment gives t = 0: its start
    shape = (-1,) + (1,) * ax.ndim
    px = C[:, 0].reshape(shape) - ax                        # (K, ...)
    py = C[:, 1].reshape(shape) - ay
    t = px * dx
    t += py * dy
    t *= inv
    np.maximum(t, 0.0, out=t)
    np.minimum(t, 1.0, out=t)
    px -= t * dx
    py -= t * dy
    px *= px
    py *= py
    px += py
    return np.sqrt(px, out=px)


@dataclass(frozen=True)
class PathCheck:
    """The verdict on one published polyline, with where it fails."""

    feasible: bool
    terrain_points: np.ndarray      # (q, 3) checked points too close to / under the ground
    threat_hits: Tuple[Tuple[int, int], ...]   # (segment index, threat index)
    out_of_bounds: Tuple[int, ...]  # indices of samples outside the box
    min_clearance: float            # smallest height above terrain along the path
    min_threat_distance: float      # smallest horizontal distance to a threat axis (inf)


def check_path(scenario: Scenario, path: np.ndarray,
               spacing: float = None) -> PathCheck:
    """
    Check a polyline (M, 3) against terrain, threats and bounds, segments included.

    Terrain: see terrain_deficits; with ``spacing`` 0.05 the margins it adds at check points
    are a few millimetres, and the check holds for every point of every segment.
    Threats (horizontal distance from each axis to each segment) and bounds are exact.
    """
    spacing = VERDICT_SPACING if spacing is None else float(spacing)
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise ValueError(f'path shape {P.shape} must be (M >= 2, 3)')
    if not np.all(np.isfinite(P)):
        return PathCheck(False, P[~np.isfinite(P).all(axis=1)], (), (), -np.inf, 0.0)
    x, y, z = (np.ascontiguousarray(P[None, :, j]) for j in range(3))   # (1, M) each
    dx, dy, dz = np.diff(x, axis=1), np.diff(y, axis=1), np.diff(z, axis=1)
    seg_len = np.sqrt(dx * dx + dy * dy + dz * dz)
    f, owner, fi, pts = terrain_deficits(scenario.terrain_height, x, y, z, dx, dy, seg_len,
                                         scenario.clearance, spacing,
                                         scenario.curvature_bound, points=True)
    terrain_points = np.vstack([P[f[0] > 0], pts[fi > 0]])
    heights = P[:, 2] - scenario.terrain_height(P[:, 0], P[:, 1])
    if len(pts):
        inner = pts[:, 2] - scenario.terrain_height(pts[:, 0], pts[:, 1])
        heights = np.concatenate([heights, inner])

    # A spline on the box faces may leave it by a rounding error; that is not a violation.
    out = np.flatnonzero(np.any((P < scenario.bounds_min - BOUNDS_TOLERANCE)
                                | (P > scenario.bounds_max + BOUNDS_TOLERANCE), axis=1))
    hits = ()
    dmin = np.inf
    if scenario.n_threats:
        xy = np.stack([scenario.threats_x, scenario.threats_y], axis=-1)
        d = segment_axis_distance(P[:-1, :2], P[1:, :2], xy)        # (Kt, M-1)
        reach = scenario.threats_radius + scenario.uav_diameter
        hits = tuple((int(i), int(k)) for k, i in zip(*np.nonzero(d <= reach[:, None])))
        dmin = float(d.min())
    feasible = not (len(terrain_points) or hits or out.size)
    return PathCheck(feasible=bool(feasible), terrain_points=terrain_points,
                     threat_hits=hits, out_of_bounds=tuple(int(i) for i in out),
                     min_clearance=float(heights.min()), min_threat_distance=dmin)


def terrain_deficits(terrain, x, y, z, dx, dy, seg_len, clearance, spacing, kappa,
                     points=False):
    """
    Terrain deficits of N polylines, proven for every point of every segment.

    ``f = terrain(x, y) + clearance - z`` is > 0 where a point is too low. Along a straight
    segment of horizontal length h, the terrain departs from the chord between its ends by
    at most ``kappa h^2 / 8`` (kappa bounds its second derivative), while z is linear; so
    ``max(f_a, f_b) + kappa h^2 / 8 <= 0`` proves the whole segment clear from its two ends.
    A segment that this does not prove is split into ceil(length / spacing) equal pieces,
    and f is evaluated at their inner points too, each with its piece's margin; the ends
    take the larger margin of their two segments. Start and goal (validated on their own)
    have margin 0.

    Inputs: x, y, z (N, M) samples; dx, dy, seg_len (N, M-1). Returns f (N, M) at the
    samples with margins included, owner (T,) flat segment index i * (M-1) + j of each
    inner check point, fi (T,) their deficits with margins; and with ``points`` also their
    coordinates (T, 3).
    """
    N, M = x.shape
    f = terrain(x, y) + clearance - z                                   # (N, M)
    h2 = dx * dx + dy * dy                                              # (N, M-1)
    m_full = kappa * h2 / 8.0
    unsafe = np.maximum(f[:, :-1], f[:, 1:]) + m_full > 0              # (N, M-1)
    pieces = np.where(unsafe, np.maximum(np.ceil(seg_len / spacing), 1.0), 1.0)
    m_seg = m_full / (pieces * pieces)                                  # (N, M-1)
    f[:, 1:-1] += np.maximum(m_seg[:, :-1], m_seg[:, 1:])
    idx = np.flatnonzero(pieces.ravel() > 1)                            # segments to split
    if not idx.size:
        empty = np.zeros(0)
        return (f, idx, empty, np.zeros((0, 3))) if points else (f, idx, empty)
    p = pieces.ravel()[idx].astype(np.intp)
    inner = p - 1
    owner = np.repeat(idx, inner)                                       # (T,)
    k = np.arange(owner.size) - np.repeat(np.cumsum(inner) - inner, inner) + 1
    frac = k / np.repeat(p, inner)                                      # (T,) in (0, 1)
    i, j = np.divmod(owner, M - 1)
    px = x[i, j] + frac * dx[i, j]
    py = y[i, j] + frac * dy[i, j]
    pz = z[i, j] + frac * (z[i, j + 1] - z[i, j])
    fi = terrain(px, py) + clearance - pz + m_seg[i, j]
    if points:
        return f, owner, fi, np.stack([px, py, pz], axis=-1)
    return f, owner, fi
