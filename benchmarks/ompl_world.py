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
One forest as an OMPL problem (ompl 2.0.1 wheel, the ``bench`` extra), on our objective.

- ``ForestValidity``: a state is valid when it lies in the box, at least ``clearance`` above
  the terrain and farther than R_k + D from every threat axis (check_path's rule for one
  point); a motion is checked as check_path checks a segment, with a slightly strict
  terrain margin, so every motion accepted here passes check_path.
- ``threat_band_objective``: the planner's threat term as an OMPL objective, the integral
  along the motion of ``w_T * sum_k clip(R_k + D + S - d_k, 0, S)`` (d_k the horizontal
  distance to threat axis k). OMPL's ``StateCostIntegralObjective`` is that integral of a
  state cost, but the 2.0.1 wheel does not dispatch a Python ``stateCost`` of a subclass
  (measured: a planner never calls the override, and the integral is then the path
  length). So the band is an ``OptimizationObjective`` subclass whose ``motionCost`` is
  StateCostIntegralObjective's own rule written out: the trapezoid rule over the motion cut
  into pieces at most ``step`` long (its ``enableMotionCostInterpolation`` mode).
- ``OmplForest.solve``: one run of a planner on ``'length'`` (PathLengthOptimizationObjective)
  or ``'length+band'`` (a MultiOptimizationObjective of path length and the band, weights
  1 and 1): the planner's objective, except the spline and the penalty.

``band_integral`` evaluates a polyline the same way, so that a plan's path and OMPL's are
judged by one rule.
"""

import math
import time

from grkoa_planner import Scenario
from grkoa_planner.path.cost import segment_axis_distance
import numpy as np
from ompl import base as ob, geometric as og, util as ou

PLANNERS = {'Informed RRT*': og.InformedRRTstar, 'BIT*': og.BITstar, 'RRT*': og.RRTstar}
if hasattr(og, 'AORRTC'):
    PLANNERS['AORRTC'] = og.AORRTC
CHECK_SPACING = 0.05  # check_path's default spacing
BAND_STEP = 0.5  # longest piece of the band's trapezoid rule


def band_rate(scenario: Scenario, threat_weight: float, xy: np.ndarray) -> np.ndarray:
    """Return the band's cost per unit length at points xy (..., 2): w_T sum_k clip."""
    s = scenario
    if not s.n_effective_threats:
        return np.zeros(xy.shape[:-1])
    d = np.hypot(
        xy[..., 0, None] - s.effective_threats_x, xy[..., 1, None] - s.effective_threats_y
    )
    reach = s.effective_threats_radius + s.uav_diameter
    return threat_weight * np.clip(reach + s.safety_margin - d, 0.0, s.safety_margin).sum(-1)


def band_integral(
    scenario: Scenario, threat_weight: float, P: np.ndarray, step: float = BAND_STEP
) -> float:
    """Trapezoid rule of the band along polyline P (M, 3), pieces at most ``step`` long."""
    P = np.asarray(P, dtype=float)
    total = 0.0
    for a, b in zip(P[:-1], P[1:]):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step))
        Q = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
        r = band_rate(scenario, threat_weight, Q[:, :2])
        total += float(np.linalg.norm(b - a) * (r[0] / 2 + r[1:-1].sum() + r[-1] / 2) / n)
    return total


def path_objective(scenario: Scenario, threat_weight: float, P: np.ndarray) -> float:
    """Length + band integral of a polyline (M, 3): the one rule every planner is scored by."""
    P = np.asarray(P, dtype=float)
    return float(
        np.linalg.norm(np.diff(P, axis=0), axis=1).sum()
        + band_integral(scenario, threat_weight, P)
    )


class ForestValidity:
    """Our feasibility for OMPL: a state checker and an exact, slightly strict motion check."""

    def __init__(self, scenario: Scenario, tolerance: float = 0.05):
        s = self.scenario = scenario
        self._hills = [
            tuple(map(float, h))
            for h in zip(
                s.hills_x,
                s.hills_y,
                s.hills_height,
                s.hills_spread_x**-2.0,
                s.hills_spread_y**-2.0,
            )
        ]
        self._reach = s.effective_threats_radius + s.uav_diameter  # (Kt,)
        self._threats = [
            (float(x), float(y), float(r * r))
            for x, y, r in zip(s.effective_threats_x, s.effective_threats_y, self._reach)
        ]
        self._axes = np.stack([s.effective_threats_x, s.effective_threats_y], axis=-1)
        kappa = max(s.curvature_bound, 1e-12)
        # Points h apart carry the margin kappa (h^2 + 0.05^2) / 8 = tolerance: it covers
        # the terrain between them and check_path's own margin.
        self.spacing = math.sqrt(max(8.0 * tolerance / kappa - CHECK_SPACING**2, 1e-6))
        self.margin = tolerance

    def state_valid(self, state) -> bool:
        """One state, in plain Python: OMPL calls this per sample, not per batch."""
        x, y, z = state[0], state[1], state[2]
        s = self.scenario
        if not all(lo <= v <= hi for v, lo, hi in zip((x, y, z), s.bounds_min, s.bounds_max)):
            return False
        ground = sum(
            h * math.exp(-((x - hx) ** 2) * ax - (y - hy) ** 2 * ay)
            for hx, hy, h, ax, ay in self._hills
        )
        if z < ground + s.clearance:
            return False
        return all((x - tx) ** 2 + (y - ty) ** 2 > r2 for tx, ty, r2 in self._threats)

    def motion_valid(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Segment a-b, each (3,); both end states are in the box, so the segment is."""
        if self._threats:
            d = segment_axis_distance(a[None, :2], b[None, :2], self._axes)  # (Kt, 1)
            if np.any(d[:, 0] <= self._reach):
                return False
        n = max(1, math.ceil(math.hypot(b[0] - a[0], b[1] - a[1]) / self.spacing))
        P = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)  # (n + 1, 3)
        height = P[:, 2] - self.scenario.terrain_height(P[:, 0], P[:, 1])
        return bool(height.min() >= self.scenario.clearance + self.margin)


class _MotionValidator(ob.MotionValidator):
    def __init__(self, si, validity: ForestValidity):
        super().__init__(si)
        self._validity = validity

    def checkMotion(self, s1, s2):  # noqa: N802 - OMPL's name
        return self._validity.motion_valid(
            np.array([s1[0], s1[1], s1[2]]), np.array([s2[0], s2[1], s2[2]])
        )


class ThreatBand(ob.OptimizationObjective):
    """The band's integral along each motion (see the module docstring)."""

    def __init__(self, si, scenario: Scenario, threat_weight: float, step: float = BAND_STEP):
        super().__init__(si)
        self._scenario, self._w, self._step = scenario, float(threat_weight), float(step)

    def stateCost(self, s):  # noqa: N802 - OMPL's name
        return ob.Cost(float(band_rate(self._scenario, self._w, np.array([s[0], s[1]]))))

    def motionCost(self, s1, s2):  # noqa: N802 - OMPL's name
        a, b = np.array([s1[0], s1[1], s1[2]]), np.array([s2[0], s2[1], s2[2]])
        return ob.Cost(band_integral(self._scenario, self._w, np.stack([a, b]), self._step))


class OmplForest:
    """The OMPL side of one forest: space, checkers, and one timed solve per call."""

    def __init__(self, scenario: Scenario, threat_weight: float = 1.0, start=None, goal=None):
        self.scenario = scenario
        self.threat_weight = float(threat_weight)
        self.validity = ForestValidity(scenario)
        space = ob.RealVectorStateSpace(3)
        bounds = ob.RealVectorBounds(3)
        for j in range(3):
            bounds.setLow(j, float(scenario.bounds_min[j]))
            bounds.setHigh(j, float(scenario.bounds_max[j]))
        space.setBounds(bounds)
        # Used by PathGeometric.interpolate (the motion check does not use it): states
        # about `spacing` apart along the solution, so the polyline has its geometry.
        space.setLongestValidSegmentFraction(
            min(1.0, self.validity.spacing / space.getMaximumExtent())
        )
        self.si = ob.SpaceInformation(space)
        self.si.setStateValidityChecker(self.validity.state_valid)
        self._mv = _MotionValidator(self.si, self.validity)
        self.si.setMotionValidator(self._mv)
        self.si.setup()
        # ompl 2.x has no ScopedState: states are allocated by the SpaceInformation and
        # indexed like sequences.
        self.start_xyz = np.array(scenario.start if start is None else start, dtype=float)
        self.goal_xyz = np.array(scenario.goal if goal is None else goal, dtype=float)
        self.start, self.goal = self.si.allocState(), self.si.allocState()
        for j in range(3):
            self.start[j] = float(self.start_xyz[j])
            self.goal[j] = float(self.goal_xyz[j])

    def objective(self, kind: str):
        """``'length'`` or ``'length+band'`` (see the module docstring)."""
        length = ob.PathLengthOptimizationObjective(self.si)
        if kind == 'length':
            return length
        if kind != 'length+band':
            raise ValueError(f'objective={kind!r} is not one of length, length+band')
        multi = ob.MultiOptimizationObjective(self.si)
        multi.addObjective(length, 1.0)
        multi.addObjective(ThreatBand(self.si, self.scenario, self.threat_weight), 1.0)
        return multi

    def solve(self, planner_cls: type, limit: float, objective: str = 'length+band'):
        """One run: (wall seconds of solve, (M, 3) polyline or None if not exact)."""
        pdef = ob.ProblemDefinition(self.si)
        pdef.setStartAndGoalStates(self.start, self.goal)
        obj = self.objective(objective)
        pdef.setOptimizationObjective(obj)
        planner = planner_cls(self.si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        t0 = time.perf_counter()
        planner.solve(float(limit))
        seconds = time.perf_counter() - t0
        if not pdef.hasExactSolution():
            return seconds, None
        path = og.PathGeometric(pdef.getSolutionPath())
        path.interpolate()
        return seconds, np.array([[s[0], s[1], s[2]] for s in path.getStates()])


def quiet(seed: int = None):
    """Set OMPL's log to errors only; seed its global generator when ``seed`` is given."""
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    if seed is not None:
        ou.RNG.setSeed(int(seed))
