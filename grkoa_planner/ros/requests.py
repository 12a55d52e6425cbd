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
What the node decides, without ROS: is a request acceptable, what did a plan give.

- ``check_pose``: a requested start or goal (frame, finite numbers, orientation, the lift
  of a ground-level goal, bounds, terrain, threats), refused with a ``PlanInputError``
  carrying its code (``grkoa_planner.errors``).
- ``classify``: the verdict on a finished plan (pre-empted, superseded, infeasible, no
  longer feasible in a world that changed while it ran, succeeded), as a ``Verdict``.
- ``recheck``: whether a path is feasible in a given world (for the latched path on
  every world change); fails closed.
- ``check_budget``: the node's resource budget (the ``NODE_*`` limits of ``limits.py``),
  checked before any costly set-up, so a size that cannot be planned is refused naming the
  field and the limit.

The node (``node.py``) only wires these to topics, services and parameters.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, Optional, Sequence

from grkoa_msgs_py.convert import FAILED, PREEMPTED, SUCCEEDED
import numpy as np

from .. import limits
from ..errors import (
    BAD_FRAME,
    BAD_ORIENTATION,
    GOAL_EQUALS_START,
    NO_FEASIBLE_PATH,
    NOT_FINITE,
    PlanInputError,
    point_code,
    RESOURCE_LIMIT,
    WORLD_CHANGED,
)
from ..limits import ECHO_LIMIT
from ..path.cost import check_path
from ..world.hills import curvature_work
from ..world.scenario import Scenario, WORLD_NAMES

# Strings that come from outside (a goal's frame_id, a parameter's text) are echoed into
# the log, ~/status and /diagnostics cut to ECHO_LIMIT characters; any one log line or
# status value to TEXT_LIMIT (limits.py). A flood of 1 MB frame ids once wrote 46 MB/s to
# each log.


def clip(text: Any, limit: int = ECHO_LIMIT) -> str:
    """
    Return ``str(text)`` cut to ``limit`` characters, saying how long it was.

    ``clip('x' * 10**6)`` is ``'xxx...x... (1000000 characters)'`` with 64 x's.
    """
    text = str(text)
    if len(text) <= limit:
        return text
    return f'{text[:limit]}... ({len(text)} characters)'


def fmt(value: Any) -> str:
    """
    Format a number or a point for a message: ``12.5``, ``(10, 10, 50)``; no reprs.

    Anything else is shown as text, cut by ``clip``.
    """
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return f'{float(value):.6g}'
    if isinstance(value, (np.ndarray, list, tuple)):
        try:
            flat = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return '(' + ', '.join(fmt(v) for v in value) + ')'
        return '(' + ', '.join(f'{v:g}' for v in flat) + ')'
    return clip(value)


@dataclass(frozen=True)
class CheckedPose:
    """An accepted pose: its position, and the INFO line to log when it was lifted."""

    point: np.ndarray  # (3,), read-only
    note: str = ''  # '' unless a ground-level goal was lifted


def check_pose(
    name: str,
    frame_id: str,
    position: Sequence[float],
    orientation: Optional[Sequence[float]],
    scenario: Scenario,
    goal_height: float = 10.0,
    lift: bool = False,
) -> CheckedPose:
    """
    Check a requested pose; return its (possibly lifted) position or raise PlanInputError.

    ``orientation`` is (x, y, z, w) or None; a non-finite or zero-norm quaternion is
    refused. With ``lift``, a goal with z <= 0 (RViz's 2D Goal Pose) is placed
    ``goal_height`` above the terrain under it before the other checks.
    """
    if frame_id != scenario.frame_id:
        what = 'is empty' if not frame_id else f"is '{clip(frame_id)}'"
        raise PlanInputError(
            f'{name} header.frame_id {what}, not the planning frame '
            f"'{scenario.frame_id}' (no TF here)",
            field=f'{name}.header.frame_id',
            code=BAD_FRAME,
        )
    p = np.array([float(v) for v in position], dtype=float)
    for j, axis in enumerate('xyz'):
        if not math.isfinite(p[j]):
            raise PlanInputError(
                f'{name} position.{axis}={fmt(p[j])} is not finite',
                field=f'{name}.position.{axis}',
                code=NOT_FINITE,
            )
    if orientation is not None:
        q = np.array([float(v) for v in orientation], dtype=float)
        if not np.all(np.isfinite(q)):
            raise PlanInputError(
                f'{name} orientation {fmt(q)} is not finite',
                field=f'{name}.orientation',
                code=NOT_FINITE,
            )
        if not np.linalg.norm(q) > 1e-9:
            raise PlanInputError(
                f'{name} orientation {fmt(q)} has zero norm: not a rotation',
                field=f'{name}.orientation',
                code=BAD_ORIENTATION,
            )
    note = ''
    if lift and p[2] <= 0.0 and _inside_xy(scenario, p):
        ground = float(scenario.terrain_height(p[0], p[1]))
        z = ground + float(goal_height)
        note = (
            f'{name} z={p[2]:g} is at or below ground level: lifted to z={z:.2f}, '
            f'{float(goal_height):g} above the terrain ({ground:.2f})'
        )
        p[2] = z
    return CheckedPose(check_point(name, p, scenario), note)


def _inside_xy(scenario: Scenario, p: np.ndarray) -> bool:
    lo, hi = scenario.bounds_min, scenario.bounds_max
    return bool(lo[0] <= p[0] <= hi[0] and lo[1] <= p[1] <= hi[1])


def check_point(name: str, point: Sequence[float], scenario: Scenario) -> np.ndarray:
    """
    Check a start or goal against the bounds, the terrain and the threats; coded refusals.

    A name containing 'goal' is a goal (GOAL_* codes), any other a start (START_*).
    """
    p = np.array([float(v) for v in point], dtype=float).reshape(-1)
    if p.size != 3:
        raise PlanInputError(f'{name} has {p.size} numbers, not 3', field=name)
    if not np.all(np.isfinite(p)):
        raise PlanInputError(
            f'{name} {fmt(p)} is not finite', field=name, code=point_code(name, 'finite')
        )
    # Bounds, terrain and threats (hill threats included): the Scenario's own check.
    return scenario.check_point(name, p)


def check_distinct(name: str, start: np.ndarray, goal: np.ndarray) -> None:
    """Refuse a goal equal to the start (GOAL_EQUALS_START)."""
    if np.allclose(start, goal):
        raise PlanInputError(
            f'{name} {fmt(goal)} equals the start {fmt(start)}', field=name, code=GOAL_EQUALS_START
        )


# ---- verdicts ---------------------------------------------------------------------------
def recheck(scenario: Scenario, path: np.ndarray, frame_id: str = '') -> str:
    """
    Return '' if ``path`` is feasible in ``scenario`` (and in its frame), else why not.

    Fails closed: a check that cannot be made (an error, a NaN) counts as infeasible.
    """
    if frame_id and frame_id != scenario.frame_id:
        return f"the planning frame is now '{clip(scenario.frame_id)}', not '{clip(frame_id)}'"
    try:
        check = check_path(scenario, path)
        if check.feasible and not (
            math.isfinite(check.min_clearance) and check.min_clearance >= scenario.clearance - 1e-9
        ):
            return 'the terrain check gave no finite clearance'
    except Exception as exc:  # noqa: BLE001 - fail closed on any error
        return f'the path could not be checked: {type(exc).__name__}: {exc}'
    return '' if check.feasible else check.describe()


@dataclass(frozen=True)
class Verdict:
    """What to do with a finished plan: its state, reason, code; whether to publish."""

    state: str
    reason: str = ''
    code: str = ''
    publish: bool = False


def classify(
    stopped: bool,
    superseded: bool,
    feasible: bool,
    infeasible_reason: str = '',
    world_reason: Optional[str] = None,
) -> Verdict:
    """
    Verdict on a finished plan.

    ``stopped``: the plan was stopped early; ``superseded``: a newer request came as it
    ended; ``feasible``/``infeasible_reason``: its check in the world it was planned in;
    ``world_reason``: None if the world is unchanged since the plan started, else
    ``recheck`` against the current world ('' when still feasible).
    """
    if stopped or superseded:
        return Verdict(PREEMPTED, 'pre-empted by a newer request')
    if not feasible:
        return Verdict(FAILED, f'best path is infeasible: {infeasible_reason}', NO_FEASIBLE_PATH)
    if world_reason:
        return Verdict(
            FAILED,
            f'the world changed while planning and the path is no longer feasible: {world_reason}',
            WORLD_CHANGED,
        )
    return Verdict(SUCCEEDED, publish=True)


# ---- resource budget --------------------------------------------------------------------
def _limit(field: str, text: str, limit: Any) -> PlanInputError:
    return PlanInputError(
        f'{field}: {text}; the limit is {fmt(limit)}', field=field, code=RESOURCE_LIMIT
    )


def _size(values: Mapping[str, Any], name: str) -> Optional[int]:
    v = values.get(name)
    try:
        return len(v) if v is not None and not isinstance(v, (str, bytes)) else None
    except TypeError:
        return None


def _int(values: Mapping[str, Any], name: str) -> Optional[int]:
    v = values.get(name)
    return int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, bool) else None


def check_budget(values: Mapping[str, Any]) -> None:
    """
    Refuse, with RESOURCE_LIMIT, a parameter set whose set-up or planning exceeds the budget.

    ``values`` maps dotted parameter names to values (missing or mistyped ones are left
    to the full validation). Only cheap arithmetic: nothing is allocated.
    """
    n_pop = _int(values, 'planner.population')
    n_way = _int(values, 'planner.waypoints')
    n_samp = _int(values, 'planner.samples')
    for name, n in (
        ('planner.population', n_pop),
        ('planner.waypoints', n_way),
        ('planner.samples', n_samp),
    ):
        cap = limits.PARAMETER_CAPS[name]
        if n is not None and n > cap:
            raise _limit(f'{name}={n}', 'too large for the resource budget', cap)
    if n_pop is not None and n_way is not None:
        work = float(n_pop) ** 2 * 3 * n_way
        if work > limits.NODE_PAIR_WORK:
            raise _limit(
                f'planner.population={n_pop}',
                f'with planner.waypoints={n_way}, one iteration computes '
                f'{n_pop}^2 x {3 * n_way} = {work:.3g} pair terms',
                limits.NODE_PAIR_WORK,
            )
    if n_samp is not None and n_way is not None:
        basis = float(n_samp) * (n_way + 2)
        if basis > limits.NODE_BASIS:
            raise _limit(
                f'planner.samples={n_samp}',
                f'with planner.waypoints={n_way}, the spline basis has '
                f'{n_samp} x {n_way + 2} = {basis:.3g} entries',
                limits.NODE_BASIS,
            )
    n_more = _int(values, 'planner.more_waypoints')
    if n_samp is not None and n_more is not None and values.get('planner.refine') is not False:
        basis = float(n_samp) * (n_more + 2)  # the refinement's spline of more waypoints
        if basis > limits.NODE_BASIS:
            raise _limit(
                f'planner.more_waypoints={n_more}',
                f'with planner.samples={n_samp}, the spline basis of the refinement has '
                f'{n_samp} x {n_more + 2} = {basis:.3g} entries',
                limits.NODE_BASIS,
            )
    for name in sorted(WORLD_NAMES | {'start', 'goal'}):
        try:
            a = np.asarray(values.get(name, ()), dtype=float).reshape(-1)
        except (TypeError, ValueError):
            continue
        big = np.isfinite(a) & (np.abs(a) > limits.MAX_COORDINATE)
        if big.any():
            i = int(np.argmax(big))
            raise PlanInputError(
                f'{name}[{i}]={a[i]:g} is too large: squares of world coordinates must stay '
                f'finite; the limit is {limits.MAX_COORDINATE:g}',
                field=name,
                code=RESOURCE_LIMIT,
            )
    hills = _size(values, 'terrain.hills.x')
    threats = _size(values, 'threats.x')
    if hills is not None and hills > limits.NODE_HILLS:
        raise _limit(f'terrain.hills.x has {hills} hills', 'too many', limits.NODE_HILLS)
    if threats is not None and threats > limits.NODE_THREATS:
        raise _limit(f'threats.x has {threats} threats', 'too many', limits.NODE_THREATS)
    if n_samp is not None and (hills is not None or threats is not None):
        work = float(n_samp) * ((hills or 0) + (threats or 0))
        if work > limits.NODE_ROW_WORK:
            raise _limit(
                f'planner.samples={n_samp}',
                f'with {hills or 0} hills and {threats or 0} threats, the cost of '
                f'one path takes {work:.3g} terrain and threat terms',
                limits.NODE_ROW_WORK,
            )
    for name in ('terrain.hills.spread_x', 'terrain.hills.spread_y'):
        try:
            spreads = np.asarray(values.get(name, ()), dtype=float).reshape(-1)
        except (TypeError, ValueError):
            continue
        small = spreads[np.isfinite(spreads) & (spreads > 0) & (spreads < limits.MIN_SPREAD)]
        if small.size:
            i = int(np.flatnonzero(spreads == small[0])[0])
            raise PlanInputError(
                f'{name}[{i}]={small[0]:g} is narrower than a physical hill; the limit is '
                f'{limits.MIN_SPREAD:g}',
                field=name,
                code=RESOURCE_LIMIT,
            )
    try:
        lo = np.asarray(values.get('bounds.min'), dtype=float).reshape(-1)
        hi = np.asarray(values.get('bounds.max'), dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return
    if lo.size != 3 or hi.size != 3 or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return
    with np.errstate(over='ignore', invalid='ignore'):
        extent = hi - lo
    for j, axis in enumerate('xyz'):
        if extent[j] > limits.NODE_EXTENT:
            raise _limit(
                f'bounds.max {axis}={hi[j]:g}',
                f'the box is {extent[j]:.3g} wide along {axis}',
                limits.NODE_EXTENT,
            )
    if extent[0] > 0 and extent[1] > 0 and hills:
        try:
            spreads = np.concatenate(
                [
                    np.asarray(values.get(n, ()), dtype=float).reshape(-1)
                    for n in ('terrain.hills.spread_x', 'terrain.hills.spread_y')
                ]
            )
        except (TypeError, ValueError):
            spreads = np.zeros(0)
        spreads = spreads[np.isfinite(spreads) & (spreads > 0)]
        smallest = float(spreads.min()) if spreads.size else 0.0
        work = curvature_work(lo, hi, smallest, hills)
        if work > limits.CURVATURE_WORK:
            raise _limit(
                'bounds.max',
                f'the terrain curvature bound needs {work:.3g} '
                f'cell-hill evaluations ({hills} hills)',
                limits.CURVATURE_WORK,
            )
