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
The path cost (docs/ALGORITHMS.md), evaluated on the smoothed path.

Decision vector: n waypoints x (x, y, z), absolute coordinates, bounded by the box.
The objective is computed on the sampled B-spline (the very polyline that is published),
vectorised over the population, ``(N, 3n) -> (N,)``::

    J = L + w_T * T + P * sum_violations (1 + depth)

- ``L``: polyline length of the M samples (the paper's "trajectory length").
- ``T``: threat exposure. For each segment and threat, Phung's band cost
  ``T_k(d) = (R_k + D + S) - d`` for ``R_k + D < d <= R_k + D + S`` (0 beyond), where d is the
  exact horizontal distance from the threat axis to the segment, weighted by the segment's
  length. It is the integral of T_k along the path, so it does not depend on M.
- violations, each costing the finite ``P`` (KOA's masses need finite costs,
  docs/ALGORITHMS.md §1.9-6) plus its depth so that the optimiser feels which way is out:
  a point below terrain + clearance (or above the ceiling ``uav.max_height_agl``); a
  segment within ``R_k + D`` of a threat axis (analytic); a sample outside the box. The
  terrain answers for the ground (``Terrain.cost_deficits``, world/): a grid exactly on
  every segment; hills by proving each segment clear from its ends with a curvature bound
  kappa, splitting the segments it cannot prove into pieces at most ``check_spacing``
  long, each check point carrying the margin ``kappa h^2 / 8`` (geometry.terrain_deficits).
  By default the whole box's kappa is used, as the published experiment did (the paper's
  mode keeps it, bit for bit); with ``local_margin`` (the pipeline) each segment that kappa
  cannot prove takes the bound of the hills near it, so a narrow hill costs only near it.
  The pipeline passes ``compiled`` (planning/kernels.py's ``path_terms``): these terms,
  compiled by numba when it is installed, equal to rounding; the paper's mode never does.

``check_path`` is the independent, exact verdict on one path, used for ``feasible``: threats
and bounds are exact for a polyline, and the terrain's ``segment_extremes`` holds the floor
and the ceiling on every point of every segment, the first and last included (a grid: the
exact least clearance of each bilinear piece; hills: a bisection that proves each piece).
"""

from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Tuple

import numpy as np

from .trajectory import Trajectory
from ..errors import PlanInputError
from ..limits import CHECK_POINTS
from ..settings import CostSettings
from ..world.geometry import (
    _segment_distance,
    segment_axis_distance,
    segment_steps,
    terrain_deficits,
)
from ..world.scenario import Scenario

__all__ = [
    'check_path',
    'CostTerms',
    'PathCheck',
    'PathCost',
    'segment_axis_distance',
    'segment_steps',
    'terrain_deficits',
]

# The paper mode's objective adds the margin that check_path's points, this far apart, once
# needed (world/hills.py): kept so that the paper's results stay bit for bit.
VERDICT_SPACING = 0.05
BOUNDS_TOLERANCE = 1e-9
# Segments per group in the threat term's bounding-box prefilter (PathCost._threats).
THREAT_GROUP = 10


@dataclass(frozen=True)
class CostTerms:
    """Per-candidate terms of the objective, each (N,)."""

    length: np.ndarray
    threat: np.ndarray
    violations: np.ndarray  # number of violated checks
    penalty: np.ndarray  # P * sum(1 + depth) over violations
    cost: np.ndarray


class PathCost:
    """The UAV objective for one scenario, start and goal; callable on a population."""

    def __init__(
        self,
        scenario: Scenario,
        start,
        goal,
        n_waypoints: int = 5,
        samples: int = 100,
        check_spacing: float = CostSettings.check_spacing,
        threat_weight: float = CostSettings.threat_weight,
        penalty: float = CostSettings.penalty,
        local_margin: bool = False,
        compiled: Optional[Callable[['PathCost'], Any]] = None,
    ):
        # Validated by the one declaration of the cost options (settings.CostSettings).
        options = CostSettings(
            check_spacing=check_spacing, threat_weight=threat_weight, penalty=penalty
        )
        check_spacing, threat_weight, penalty = (
            options.check_spacing,
            options.threat_weight,
            options.penalty,
        )
        self.scenario = scenario
        self.start = scenario.check_point('start', start)
        self.goal = scenario.check_point('goal', goal)
        self.trajectory = Trajectory(self.start, self.goal, n_waypoints, samples)
        self.threat_weight = float(threat_weight)
        self.penalty_weight = float(penalty)
        self.lb = np.tile(scenario.bounds_min, int(n_waypoints))  # (3n,)
        self.ub = np.tile(scenario.bounds_max, int(n_waypoints))  # (3n,)
        self.check_spacing = float(check_spacing)
        s = scenario
        # The terrain check: the terrain's own (Terrain.cost_deficits). For hills it needs
        # Scenario.curvature_bound, the costly set-up of a world: computed at the first
        # evaluation, not here, so that building a cost (to validate settings) stays
        # cheap; the scenario caches it for every later cost of the same world.
        self.local_margin = bool(local_margin)
        self._heights = s.terrain.height_function()  # own buffers: a PathCost is not
        #                                               thread-safe
        # Threats: the explicit cylinders, then the hills' if threats.from_hills (Kt in all).
        self._reach = s.effective_threats_radius + s.uav_diameter  # (Kt,)
        self._band = self._reach + s.safety_margin  # (Kt,)
        # Threat prefilter: axes as (2, Kt, 1, 1), and the squared band with a guard so
        # that rounding in the bounding-box distance can never drop a segment in the band.
        self._threat_c = np.stack([s.effective_threats_x, s.effective_threats_y])[:, :, None, None]
        self._band2_guard = ((self._band + 1e-6) ** 2)[:, None, None]  # (Kt, 1, 1)
        self._band_col, self._reach_col = self._band[:, None], self._reach[:, None]  # (Kt, 1)
        self._triple_offsets = np.arange(3)
        self._group_cache = None
        # What the users of this cost derive from it once (planning/refine.py's maps).
        self.cache: dict = {}
        # ``compiled``: a function of this cost that returns its terms compiled (X ->
        # length, threat, violations, penalty sum) or None (planning/kernels.py's
        # path_terms); called at the first evaluation, as building a cost stays cheap.
        self._compile: Optional[Callable[['PathCost'], Any]] = compiled
        self._compiled: Any = None

    @property
    def dimension(self) -> int:
        return self.lb.size

    @property
    def _kappa(self) -> float:
        """Return the terrain's curvature bound (Scenario.curvature_bound, cached there)."""
        return self.scenario.curvature_bound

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
        if self._compile is not None:
            self._compiled, self._compile = self._compile(self), None
        if self._compiled is not None:
            length, threat, n_viol, pen = self._compiled(X)
            penalty = self.penalty_weight * pen
            cost = length + self.threat_weight * threat + penalty
            return CostTerms(
                length=length, threat=threat, violations=n_viol, penalty=penalty, cost=cost
            )
        X = np.asarray(X, dtype=float)
        Q = self.trajectory.sample_xyz(X)  # (3, N, M)
        x, y, z = Q
        N = x.shape[0]
        dQ, h2, seg_len = segment_steps(Q)  # (3, N, M-1), (N, M-1) x 2
        length = seg_len.sum(axis=1)  # (N,)

        # Terrain: the samples, plus the checks along the segments the terrain asks for
        # (Terrain.cost_deficits), in groups of rows that bound the check points' memory.
        f, inner_viol, inner_pen = self._terrain_terms(Q, dQ, h2, seg_len, length)
        viol = f > 0  # (N, M)
        n_viol = viol.sum(axis=1) + inner_viol
        pen = ((f + 1.0) * viol).sum(axis=1) + inner_pen

        # Bounds. The spline lies in its control points' convex hull, and the box is
        # convex, so only rows whose waypoints leave the box can put samples outside it.
        if (X < self.lb).any() or (X > self.ub).any():
            leave = np.flatnonzero(np.any((X < self.lb) | (X > self.ub), axis=1))
            Pr = np.stack([x[leave], y[leave], z[leave]], axis=-1)  # (r, M, 3)
            out = (
                np.maximum(self.scenario.bounds_min - Pr, 0.0)
                + np.maximum(Pr - self.scenario.bounds_max, 0.0)
            ).sum(axis=2)  # (r, M)
            n_viol[leave] += (out > 0).sum(axis=1)
            pen[leave] += ((out + 1.0) * (out > 0)).sum(axis=1)

        threat = np.zeros(N)
        if self._reach.size:
            threat, hits, depth = self._threats(Q, dQ, seg_len)
            n_viol = n_viol + hits.astype(n_viol.dtype)  # whole numbers, summed as floats
            pen = pen + depth

        penalty = self.penalty_weight * pen
        cost = length + self.threat_weight * threat + penalty
        return CostTerms(
            length=length, threat=threat, violations=n_viol, penalty=penalty, cost=cost
        )

    def _terrain_terms(self, Q, dQ, h2, seg_len, length):
        """
        Terrain deficits at the samples f (N, M); violations and penalty sums (N,) inside.

        A row has at most length / check_spacing + M check points inside its segments
        (every segment split). Rows go to terrain_deficits together while that bound,
        summed, stays within limits.CHECK_POINTS (one call, as a rule), else in groups
        that each keep within it (or one row each): the memory of the check points stays
        bounded whatever the spacing, the population and the terrain (settings.plan_memory
        counts one group).
        """
        N, M = Q.shape[1:]
        sc = self.scenario
        kappa = self._kappa if sc.terrain_source == 'hills' else None
        bound = length * (1.0 / self.check_spacing) + M  # (N,)
        groups = _row_groups(bound, CHECK_POINTS)
        f = None if len(groups) == 1 else np.empty((N, M))
        inner_viol = np.zeros(N, dtype=np.intp)
        inner_pen = np.zeros(N)
        for a, b in groups:
            if f is None:
                part = (Q, dQ, h2, seg_len)
            else:
                part = (
                    np.ascontiguousarray(Q[:, a:b]),
                    np.ascontiguousarray(dQ[:, a:b]),
                    h2[a:b],
                    seg_len[a:b],
                )
            fg, rows, fi = sc.terrain.cost_deficits(
                self._heights,
                *part,
                sc.clearance,
                self.check_spacing,
                sc.max_height_agl,
                paper=not self.local_margin,
                kappa=kappa,
            )
            if f is None:
                f = fg
            else:
                f[a:b] = fg
            if fi.size:
                bad = fi > 0  # (T,)
                cand = rows[bad]
                inner_viol[a:b] += np.bincount(cand, minlength=b - a)
                inner_pen[a:b] += np.bincount(cand, weights=fi[bad] + 1.0, minlength=b - a)
        return f, inner_viol, inner_pen

    def _threats(self, Q, dQ, seg_len):
        """
        Threat exposure, collisions and their depths of N polylines: three (N,).

        The exact horizontal distance from each threat axis to each segment decides both
        terms, but a segment farther than the band R + D + S from an axis adds nothing to
        either. So the segments are taken in groups of ``THREAT_GROUP``, the distance from
        each axis to each group's bounding box is computed first (a lower bound of its
        segments' distances), and the exact distance only for the groups within the band:
        about an eighth of them on the complex forest.
        """
        N, M = Q.shape[1:]
        windows, offsets, far, ones = self._groups(M)
        # Bounding boxes (2, N, G) of each group's samples, its last segment's end included:
        # reduceat over (start, end + 1) pairs, every other result (see _groups).
        lo = np.minimum.reduceat(Q[:2], windows, axis=2)[:, :, ::2]
        hi = np.maximum.reduceat(Q[:2], windows, axis=2)[:, :, ::2]
        C = self._threat_c  # (2, Kt, 1, 1)
        gap = np.maximum(lo[:, None] - C, C - hi[:, None])  # (2, Kt, N, G)
        np.maximum(gap, 0.0, out=gap)
        gap *= gap
        near = gap[0] + gap[1] < self._band2_guard  # (Kt, N, G)
        c = np.flatnonzero(near)  # (c,) near (threat, row, group)
        zeros = np.zeros(N)
        if not c.size:
            return zeros, zeros, zeros
        kn, g = np.divmod(c, near.shape[2])
        k, n = np.divmod(kn, N)
        iseg = offsets[g] + (n * (M - 1))[:, None]  # (c, S) flat into (N, M-1)
        isam = iseg + n[:, None]  # flat into (N, M): its start
        d = _segment_distance(
            np.take(Q[:2].reshape(2, -1), isam, axis=1),
            np.take(dQ[:2].reshape(2, -1), iseg, axis=1),
            self._threat_c[:, k, 0],
        )  # (c, S)
        if far is not None:
            d += far[g]  # the padding of a short last group: never near
        out = np.empty((3,) + d.shape)  # band, hits, depth
        band, hit, depth = out
        np.subtract(self._band_col[k], d, out=band)
        np.maximum(band, 0.0, out=band)
        np.minimum(band, self.scenario.safety_margin, out=band)
        band *= seg_len.take(iseg)
        np.subtract(self._reach_col[k], d, out=depth)  # >= 0 is a collision
        np.greater_equal(depth, 0.0, out=hit)
        depth += 1.0
        depth *= hit
        sums = out.reshape(-1, out.shape[2]) @ ones  # (3 c,) row sums
        sums = np.bincount(
            (n + self._triple_offsets[:, None] * N).ravel(), weights=sums.ravel(), minlength=3 * N
        )
        N2 = 2 * N
        return sums[:N], sums[N:N2], sums[N2:]

    def _groups(self, M):
        """
        Segment groups of the threat prefilter for M samples, computed once per M.

        Group g holds segments s_g .. e_g - 1 and so samples s_g .. e_g. ``windows`` lists
        s_g, e_g + 1 for every g (the last group's slice runs to the end): ufunc.reduceat
        reduces each s_g .. e_g, and the results in between (one sample each) are dropped
        by the caller's [::2].
        """
        if self._group_cache is None or self._group_cache[0] != M:
            S = THREAT_GROUP
            starts = np.arange(0, M - 1, S)  # (G,) first segment of each
            ends = np.minimum(starts + S, M - 1)  # (G,) its last sample
            # The last group ends at sample M - 1: its slice runs to the end, no pair.
            windows = np.stack([starts, ends + 1], axis=1).ravel()[:-1]
            offsets = starts[:, None] + np.arange(S)  # (G, S) its segments
            # The last group may be short: its padding repeats the last segment, pushed
            # far from every threat (1e300 added to its distance; finite, so 0 * it is 0).
            far = np.where(offsets < M - 1, 0.0, 1e300) if (M - 1) % S else None
            offsets = np.minimum(offsets, M - 2)
            self._group_cache = (M, (windows, offsets, far, np.ones(S)))
        return self._group_cache[1]

    def _terrain(self, XY: np.ndarray) -> np.ndarray:
        """Terrain height at points XY (2, ...) (x and y planes) -> (...): the hot path."""
        return self._heights(XY)


def _row_groups(bound: np.ndarray, limit: float):
    """Return consecutive (a, b) row ranges whose ``bound`` sums stay within ``limit``."""
    if bound.sum() <= limit:
        return [(0, bound.size)]
    groups, a, acc = [], 0, 0.0
    for i, w in enumerate(bound.tolist()):
        if i > a and acc + w > limit:
            groups.append((a, i))
            a, acc = i, 0.0
        acc += w
    groups.append((a, bound.size))
    return groups


@dataclass(frozen=True)
class PathCheck:
    """The verdict on one published polyline, with where it fails."""

    feasible: bool
    terrain_points: np.ndarray  # (q, 3) checked points too close to / under the ground
    # (segment index, threat index): explicit threats first, then hill threats
    # (Scenario.effective_threats_*); threat_names[k] names threat k ('hill threat 2').
    threat_hits: Tuple[Tuple[int, int], ...]
    out_of_bounds: Tuple[int, ...]  # indices of samples outside the box
    min_clearance: float  # smallest height above terrain along the path
    min_threat_distance: float  # smallest horizontal distance to a threat axis (inf)
    threat_names: Tuple[str, ...] = ()
    ceiling_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (r, 3)
    max_agl: float = -np.inf  # greatest height above ground

    def describe(self) -> str:
        """
        Say in one line where the path fails ('the path is not finite' if nowhere else).

        The threats first (the usual change), then the terrain, the ceiling and the bounds.
        The one description of a failed check: ``PlanResult.reason`` and the node's
        re-check of a latched path (``ros/requests.recheck``) both give it.
        """
        parts = []
        if self.threat_hits:
            threats = sorted({k for _, k in self.threat_hits})
            first = threats[0]
            n = sum(1 for _, k in self.threat_hits if k == first)
            parts.append(
                f'path crosses {self._threat(first)} in {n} segments'
                + (
                    f' (and {", ".join(self._threat(k) for k in threats[1:])})'
                    if len(threats) > 1
                    else ''
                )
            )
        for points, where in (
            (self.terrain_points, 'below terrain + clearance'),
            (self.ceiling_points, 'above the ceiling'),
        ):
            if len(points):
                p = points[0]
                parts.append(
                    f'{len(points)} points {where} (first at x={p[0]:.1f} '
                    f'y={p[1]:.1f} z={p[2]:.1f})'
                )
        if self.out_of_bounds:
            parts.append(f'{len(self.out_of_bounds)} samples outside the bounds')
        return '; '.join(parts) or 'the path is not finite'

    def _threat(self, k: int) -> str:
        return self.threat_names[k] if k < len(self.threat_names) else f'threat {k}'


def check_path(
    scenario: Scenario, path: np.ndarray, spacing: float = None, report: bool = True
) -> PathCheck:
    """
    Check a polyline (M, 3) against terrain, threats and bounds, segments included.

    Terrain: ``scenario.terrain.segment_extremes`` holds clearance >= uav.clearance and,
    with a ceiling, height above ground <= uav.max_height_agl on every point of every
    segment (``spacing`` is not used any more: no check points are sampled). With
    ``report`` False the verdict is the same, but ``min_clearance`` and ``max_agl`` may be
    the extremes found on the way rather than searched out (cheaper, for screening).
    Threats (horizontal distance from each axis to each segment) and bounds are exact.
    A non-finite number anywhere (a path point, a bound) proves nothing: it fails.
    """
    P = np.asarray(path, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
        raise PlanInputError(f'path shape {P.shape} must be (M >= 2, 3)', 'path')
    if not np.all(np.isfinite(P)):
        return PathCheck(False, P[~np.isfinite(P).all(axis=1)], (), (), -np.inf, 0.0)
    ext = scenario.terrain.segment_extremes(
        P[:-1], P[1:], scenario.clearance, scenario.max_height_agl, report=report
    )
    terrain_points, ceiling_points = ext.floor_points, ext.ceiling_points
    # A spline on the box faces may leave it by a rounding error; that is not a violation.
    out = np.flatnonzero(
        np.any(
            (P < scenario.bounds_min - BOUNDS_TOLERANCE)
            | (P > scenario.bounds_max + BOUNDS_TOLERANCE),
            axis=1,
        )
    )
    hits = ()
    dmin = np.inf
    if scenario.n_effective_threats:  # explicit threats, then hill threats
        xy = np.stack([scenario.effective_threats_x, scenario.effective_threats_y], axis=-1)
        d = segment_axis_distance(P[:-1, :2], P[1:, :2], xy)  # (Kt, M-1)
        reach = scenario.effective_threats_radius + scenario.uav_diameter
        hits = tuple((int(i), int(k)) for k, i in zip(*np.nonzero(d <= reach[:, None])))
        dmin = float(d.min())
    # Fail closed: a non-finite clearance proves nothing, so it counts as a violation.
    broken = ~(np.isfinite(ext.min_clearance) & np.isfinite(ext.max_agl))
    if broken.any():
        terrain_points = np.vstack([terrain_points, P[:-1][broken]])
    feasible = not (len(terrain_points) or len(ceiling_points) or hits or out.size)
    return PathCheck(
        feasible=bool(feasible),
        terrain_points=terrain_points,
        threat_hits=hits,
        out_of_bounds=tuple(int(i) for i in out),
        min_clearance=float(np.min(ext.min_clearance)),
        min_threat_distance=dmin,
        threat_names=tuple(
            scenario.describe_threat(k) for k in range(scenario.n_effective_threats)
        ),
        ceiling_points=ceiling_points,
        max_agl=float(np.max(ext.max_agl)),
    )
