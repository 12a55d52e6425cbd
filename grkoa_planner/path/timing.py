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
Time parametrisation of the B-spline path under a speed and an acceleration limit.

The path is the clamped B-spline ``q(u)``, u in [0, 1] (``trajectory.path_spline``), whose
derivatives ``q'`` and ``q''`` are analytic. A timing is ``u(t)``; with ``x = du/dt^2``
and ``w = d^2u/dt^2`` (``dx/du = 2 w``) the UAV's velocity and acceleration are::

    v = q'(u) sqrt(x)           a = q'(u) w + q''(u) x

and the limits are ``|v| <= max_speed`` and ``|a| <= max_acceleration`` (Euclidean norms,
so the acceleration limit binds the along-track and the cross-track (curvature) parts
together). This is the path-parametrisation problem of Bobrow et al. and of TOPP-RA; it is
solved here as TOPP-RA does, by reachability on a grid of u:

- the grid ``u_0 .. u_N`` refines the path's samples (``resolution`` intervals at least),
  and on each interval w is constant, so x is linear in u;
- interval j is feasible when its acceleration is within the limit at *both* of its ends:
  ``|q'_j w_j + q''_j x_j| <= A`` and ``|q'_{j+1} w_j + q''_{j+1} x_{j+1}| <= A``, with
  ``w_j = (x_{j+1} - x_j) / (2 du)``. Both are convex in (x_j, x_{j+1});
- a backward pass computes the controllable bounds ``K_j`` (the largest x_j from which the
  rest of the path can still be flown and end at rest, ``K_N = 0``; x_j <= the speed limit):
  the speed limit if it is controllable, else the largest x_j that reaches x_{j+1} = K_{j+1}
  (closed form; exact when the bound is a deceleration), else by bisection on x_j, each
  trial a closed-form interval of x_{j+1};
- a forward pass from rest (``x_0 = 0``) takes on each interval the largest x_{j+1} within
  ``K_{j+1}``: the greedy, time-optimal choice on this grid, never a dead end.

So the limits hold exactly (to rounding) at every grid point, and the samples returned are
grid points: the speed there is ``|q'| sqrt(x)``, the acceleration that of the mean w of
the two intervals around it (feasible, the set being convex). Between grid points the
speed can differ from the grid values by the variation of ``|q'|`` over one interval, a
small fraction for the default grid. The time of an interval is ``2 du / (sqrt(x_j) +
sqrt(x_{j+1}))``.

Heading: the yaw of the horizontal direction of travel, with its analytic rate and
acceleration; where the path is vertical the yaw is held. The last sample takes the goal's
yaw when one is given (the UAV turns there, at rest).

References: J. E. Bobrow, S. Dubowsky, J. S. Gibson, "Time-optimal control of robotic
manipulators along specified paths", IJRR 1985; H. Pham, Q.-C. Pham, "A new approach to
time-optimal path parameterization based on reachability analysis", IEEE T-RO 2018.
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np

from .trajectory import path_spline
from ..errors import PlanInputError
from ..settings import check_integer, check_number

# Grid intervals at least (the path's sample intervals are subdivided up to this many).
DEFAULT_RESOLUTION = 200
# The passes plan to this fraction of each limit, so that rounding in the closed-form
# roots cannot put a sample above the limit itself.
_MARGIN = 1.0 - 1e-9
_BISECTIONS = 60
# A point whose horizontal speed along u is below this (relative to |q'|) is vertical: the
# yaw is held there.
_VERTICAL = 1e-9


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A path with its times: every array has one row per sample, start to goal."""

    t: np.ndarray  # (M,) seconds from the start, t[0] = 0
    position: np.ndarray  # (M, 3)
    velocity: np.ndarray  # (M, 3), zero at both ends
    acceleration: np.ndarray  # (M, 3)
    yaw: np.ndarray  # (M,) heading, radians in (-pi, pi]
    yaw_rate: np.ndarray  # (M,) rad/s
    yaw_acceleration: np.ndarray  # (M,) rad/s^2
    max_speed: float  # the limits it was timed for
    max_acceleration: float

    @property
    def duration(self) -> float:
        """Seconds from the start to the goal."""
        return float(self.t[-1])

    @property
    def speed(self) -> np.ndarray:
        """(M,) |velocity|."""
        return np.linalg.norm(self.velocity, axis=1)


def time_waypoints(
    start,
    waypoints,
    goal,
    max_speed: float,
    max_acceleration: float,
    samples: int = 100,
    goal_yaw: Optional[float] = None,
    resolution: int = DEFAULT_RESOLUTION,
) -> TimedPath:
    """
    Time the path of a plan: the spline through ``start``, ``waypoints`` (n, 3), ``goal``.

    ``samples`` is the path's sample count (``len(result.path)``): the samples returned
    are at the same spline parameters, so their positions are the path's points.
    """
    ctrl = np.vstack(
        [
            np.reshape(np.asarray(start, dtype=float), (1, 3)),
            np.reshape(np.asarray(waypoints, dtype=float), (-1, 3)),
            np.reshape(np.asarray(goal, dtype=float), (1, 3)),
        ]
    )
    return time_spline(ctrl, max_speed, max_acceleration, samples, goal_yaw, resolution)


def time_spline(
    control_points,
    max_speed: float,
    max_acceleration: float,
    samples: int = 100,
    goal_yaw: Optional[float] = None,
    resolution: int = DEFAULT_RESOLUTION,
) -> TimedPath:
    """
    Time the clamped B-spline of ``control_points`` (n_ctrl, 3); see the module docstring.

    Returns ``samples`` samples at u = linspace(0, 1, samples). Raises PlanInputError for
    a limit that is not a positive finite number, for fewer than 2 samples, for
    non-finite control points and for a path of zero length.
    """
    V = check_number('uav.max_speed', max_speed, 0.0, None, lo_open=True)
    A = check_number('uav.max_acceleration', max_acceleration, 0.0, None, lo_open=True)
    samples = check_integer('samples', samples, 2)
    resolution = check_integer('resolution', resolution, 1)
    ctrl = np.asarray(control_points, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(ctrl)):
        raise PlanInputError('the path has a non-finite control point', 'path')
    if not np.any(np.ptp(ctrl, axis=0) > 0.0):
        raise PlanInputError('the path has zero length: nothing to time', 'path')
    spline = path_spline(ctrl)
    d1, d2 = spline.derivative(1), spline.derivative(2)
    d3 = spline.derivative(3) if spline.k >= 3 else None
    sub = max(1, -(-int(resolution) // (samples - 1)))  # grid intervals per sample
    u = np.linspace(0.0, 1.0, (samples - 1) * sub + 1)  # (N + 1,)
    q1, q2 = d1(u), d2(u)  # (N + 1, 3)
    x, w = _profile(u, q1, q2, V * _MARGIN, A * _MARGIN)  # (N + 1,), (N,)
    dt = 2.0 * np.diff(u) / (np.sqrt(x[:-1]) + np.sqrt(x[1:]))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    # At each grid point, the mean w of the intervals around it (one-sided at the ends).
    wp = np.empty_like(x)
    wp[0], wp[-1] = w[0], w[-1]
    wp[1:-1] = 0.5 * (w[:-1] + w[1:])
    keep = slice(None, None, sub)  # the path's samples
    u, x, wp, q1, q2, t = u[keep], x[keep], wp[keep], q1[keep], q2[keep], t[keep]
    q3 = d3(u) if d3 is not None else np.zeros_like(q1)
    position = spline(u)
    position[0], position[-1] = ctrl[0], ctrl[-1]  # the clamped ends, exactly
    rate = np.sqrt(x)
    velocity = q1 * rate[:, None]
    velocity[0] = velocity[-1] = 0.0  # at rest (x = 0 exactly)
    acceleration = q1 * wp[:, None] + q2 * x[:, None]
    yaw, yaw_rate, yaw_acc = _heading(q1, q2, q3, x, wp)
    if goal_yaw is not None:
        yaw[-1] = math.remainder(check_number('goal_yaw', goal_yaw), 2.0 * math.pi)
    return TimedPath(
        t=t,
        position=position,
        velocity=velocity,
        acceleration=acceleration,
        yaw=yaw,
        yaw_rate=yaw_rate,
        yaw_acceleration=yaw_acc,
        max_speed=V,
        max_acceleration=A,
    )


def _profile(u: np.ndarray, q1: np.ndarray, q2: np.ndarray, V: float, A: float):
    """
    Return x = du/dt^2 at the grid points (N + 1,) and w on the intervals (N,).

    ``q1``, ``q2``: (N + 1, 3) q' and q'' at the grid ``u`` (N + 1,).
    """
    du = np.diff(u)  # (N,)
    h = 1.0 / (2.0 * du)[:, None]
    # Interval j: acceleration at its start = a1 x_j + b1 x_{j+1}, at its end a2 x_j + b2
    # x_{j+1}; each constraint |a x + b y| <= A is a quadratic inequality in x or in y.
    a1, b1 = q2[:-1] - q1[:-1] * h, q1[:-1] * h
    a2, b2 = -q1[1:] * h, q2[1:] + q1[1:] * h
    cons = [
        (np.einsum('ij,ij->i', a, a), np.einsum('ij,ij->i', a, b), np.einsum('ij,ij->i', b, b))
        for a, b in ((a1, b1), (a2, b2))
    ]
    cons = [tuple(c.tolist() for c in k) for k in cons]  # scalars for the passes
    speed2 = np.einsum('ij,ij->i', q1, q1)
    with np.errstate(divide='ignore'):
        cap = np.where(speed2 > 0.0, V * V / speed2, np.inf)  # |q'| sqrt(x) <= V
    cap = np.minimum(cap, _curvature_cap(q1, q2, A)).tolist()
    N = len(du)
    A2 = A * A
    K = [0.0] * (N + 1)  # controllable bounds
    for j in range(N - 1, -1, -1):
        K[j] = _largest_start(j, cons, A2, K[j + 1], cap[j])
    x = [0.0] * (N + 1)
    for j in range(N):
        lo, hi = _next_interval(j, cons, A2, x[j], math.inf)
        # The largest x_{j+1} within K_{j+1}. Its interval is never empty but for rounding
        # (x_j or K_{j+1} on a constraint's boundary): then the nearest end is taken.
        y = min(hi, K[j + 1]) if lo <= K[j + 1] else K[j + 1]
        x[j + 1] = max(0.0, y) if lo <= hi else min(max(0.0, 0.5 * (lo + hi)), K[j + 1])
    xs = np.array(x)
    return xs, np.diff(xs) / (2.0 * du)


def _curvature_cap(q1: np.ndarray, q2: np.ndarray, A: float) -> np.ndarray:
    """Largest x at each point with some w in the limit: A |q'| / |q' x q''| (N + 1,)."""
    n1 = np.linalg.norm(q1, axis=1)
    cross = np.linalg.norm(np.cross(q1, q2), axis=1)
    n2 = np.linalg.norm(q2, axis=1)
    with np.errstate(divide='ignore', invalid='ignore'):
        cap = np.where(n1 > 0.0, A * n1 / cross, A / n2)
    return np.where(np.isnan(cap), np.inf, cap)


def _roots(aa: float, ab: float, bb: float, A2: float, fixed: float):
    """
    Interval of z with ``aa fixed^2 + 2 ab fixed z + bb z^2 <= A2``: (lo, hi), lo > hi empty.

    The constraint |a fixed + b z| <= A with aa = a.a, ab = a.b, bb = b.b.
    """
    c = aa * fixed * fixed - A2
    if bb <= 0.0:
        return (-math.inf, math.inf) if c <= 0.0 else (1.0, 0.0)
    p = ab * fixed
    disc = p * p - bb * c
    if disc < 0.0:
        return 1.0, 0.0
    r = math.sqrt(disc)
    return (-p - r) / bb, (-p + r) / bb


def _next_interval(j: int, cons, A2: float, x: float, upper: float):
    """Interval of x_{j+1} in [0, upper] that interval j allows after x_j = x."""
    lo, hi = 0.0, upper
    for aa, ab, bb in cons:
        r_lo, r_hi = _roots(aa[j], ab[j], bb[j], A2, x)  # |a x + b y| <= A in y
        lo, hi = max(lo, r_lo), min(hi, r_hi)
    return lo, hi


def _feasible_start(j: int, cons, A2: float, x: float, upper: float) -> bool:
    lo, hi = _next_interval(j, cons, A2, x, upper)
    return lo <= hi


def _largest_start(j: int, cons, A2: float, upper: float, cap: float) -> float:
    """
    Largest x_j <= cap from which interval j reaches some x_{j+1} in [0, upper].

    The set of such x_j is an interval [0, K_j] (a projection of a convex set holding 0),
    so bisection finds K_j; the lower bracket, always feasible, is returned.
    """
    if math.isfinite(cap) and _feasible_start(j, cons, A2, cap, upper):
        return cap
    # Usually the bound is set by having to slow down to ``upper``: then the largest x_j is
    # the top of the x_j-interval that reaches exactly x_{j+1} = upper (closed form). It is
    # feasible in every case, if not always the largest; bisection otherwise.
    lo, hi = 0.0, cap
    for aa, ab, bb in cons:
        r_lo, r_hi = _roots(bb[j], ab[j], aa[j], A2, upper)  # |a x + b upper| <= A in x
        lo, hi = max(lo, r_lo), min(hi, r_hi)
    if 0.0 < hi <= cap and lo <= hi:
        return hi * (1.0 - 1e-12)  # just inside the constraints' boundary
    lo = 0.0
    hi = cap if math.isfinite(cap) else 1.0
    for _ in range(_BISECTIONS * 16):
        # No cap (q' = q'' = 0 here): double until infeasible, then bisect.
        if math.isfinite(cap) or not _feasible_start(j, cons, A2, hi, upper):
            break
        lo, hi = hi, hi * 2.0
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if _feasible_start(j, cons, A2, mid, upper):
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    return lo


def _heading(q1, q2, q3, x, w):
    """Yaw of (q'_x, q'_y), its rate and acceleration in time; held where vertical."""
    hx, hy = q1[:, 0], q1[:, 1]
    h2 = hx * hx + hy * hy
    moving = h2 > (_VERTICAL * np.linalg.norm(q1, axis=1)) ** 2
    yaw = np.arctan2(hy, hx)
    if not moving.any():
        return np.zeros_like(yaw), np.zeros_like(yaw), np.zeros_like(yaw)
    idx = np.where(moving, np.arange(len(yaw)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(moving))
    yaw = yaw[idx]
    safe = np.where(moving, h2, 1.0)
    cross = hx * q2[:, 1] - hy * q2[:, 0]  # x'y'' - y'x''
    dpsi = np.where(moving, cross / safe, 0.0)  # d yaw / du
    dcross = hx * q3[:, 1] - hy * q3[:, 0]  # its numerator's derivative
    dh2 = 2.0 * (hx * q2[:, 0] + hy * q2[:, 1])
    ddpsi = np.where(moving, (dcross * safe - cross * dh2) / (safe * safe), 0.0)
    return yaw, dpsi * np.sqrt(x), ddpsi * x + dpsi * w


__all__ = ['DEFAULT_RESOLUTION', 'TimedPath', 'time_spline', 'time_waypoints']
