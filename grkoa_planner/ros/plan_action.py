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
The ``~/plan_path`` action (``grkoa_interfaces/action/PlanPath``), when the interface is built.

A goal of the action is a goal like ``goal_pose``: it goes to the node's goal worker, so the
latest goal wins (whichever way it came), it publishes on ``planned_path`` and
``~/trajectory`` when it succeeds, and it is checked as a ``~/get_plan`` request is (an
empty ``start.header.frame_id``: the current start; an empty goal frame: the ``goal``
parameter). What the action adds is a goal the sender can track and cancel:

- **Feedback** per iteration of the optimiser (``iteration``, ``best_cost``), from the
  worker thread, as ``~/cost`` is published.
- **Cancel.** The cancel callback sets the goal's stop flag, which the plan polls with the
  worker's own (``should_stop``), once per iteration and between chunks of the
  population's evaluation; the goal ends ``canceled``, error code ``CANCELED``.
- **Pre-emption.** A newer goal stops this one through the worker; it ends ``aborted``,
  error code ``PREEMPTED``, the reason naming the newer request when it had not started.
- **Refusal.** A goal the node refuses (bad frame, a start or goal outside the bounds,
  under the terrain, inside a threat, bad options ...) is accepted by the action server
  and ends ``aborted`` at once with the refusal's code (``START_IN_THREAT`` ...) and
  sentence: an action's rejection carries no reason.
- **Result**: the stamped path and the trajectory of a succeeded plan (empty otherwise), the
  error code ('' when succeeded), the message (the reason of ``~/status``) and the planning
  time.

Threads. The server's callbacks run on the executor; ``execute`` is a coroutine that awaits
the goal's outcome, an rclpy Future that the worker thread resolves through ``GoalTracker``
and a guard condition, as ``~/get_plan`` answers do; the goal's terminal state is set
there, on the executor. The node supplies three callables (``PlanPathServer``), so that
this module holds no planning state of its own.

Without ``grkoa_interfaces`` (not built: ``bash run.sh`` builds it into the venv, colcon on
a ROS install), ``create`` logs so once at INFO and returns None: the node runs without the
action.
"""

from dataclasses import dataclass, replace
import threading
import time
from typing import Any, Callable, Dict, Optional

from builtin_interfaces.msg import Duration
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import PREEMPTED, REJECTED, SUCCEEDED
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future

from ..errors import (
    CANCELED,
    INTERNAL_ERROR,
    PlanInputError,
    PREEMPTED as PREEMPTED_CODE,
    SHUTTING_DOWN,
)
from ..settings import PlannerSettings

try:
    from grkoa_interfaces.action import PlanPath
except ImportError as exc:  # not built here: the node runs without the action
    PlanPath = None
    IMPORT_ERROR: Optional[ImportError] = exc
else:
    IMPORT_ERROR = None

# Which option of the goal sets which parameter, and the value that keeps the node's.
OPTIONS = (
    ('algorithm', 'planner.algorithm', ''),
    ('iterations', 'planner.iterations', -1),
    ('seed', 'planner.seed', -2),
)


def available() -> bool:
    """Whether ``grkoa_interfaces.action.PlanPath`` imported."""
    return PlanPath is not None


def with_options(settings, goal) -> Any:
    """
    Return ``settings`` (ros.parameters.Settings) with the goal's options in force.

    An option at its default (``''``, ``-1``, ``-2``) keeps the node's parameter. A bad
    value is refused as the parameter would be (INVALID_PARAMETER), the field named
    ``options.<name>``.
    """
    changes = {}
    for name, parameter, keep in OPTIONS:
        value = getattr(goal, name)
        if value != keep:
            changes[parameter] = value
    if not changes:
        return settings
    try:
        planner = PlannerSettings.from_parameters(changes, base=settings.planner)
    except PlanInputError as exc:
        name = next((n for n, p, _ in OPTIONS if p == exc.field), exc.field)
        raise PlanInputError(f'options: {exc}', field=f'options.{name}', code=exc.code) from None
    return replace(settings, planner=planner)


def duration(seconds: float) -> Duration:
    seconds = max(0.0, float(seconds))
    whole = int(seconds)
    return Duration(sec=whole, nanosec=min(999_999_999, int(round((seconds - whole) * 1e9))))


@dataclass(frozen=True)
class Outcome:
    """How a goal ended: the terminal state to set and the result to send."""

    status: str  # 'succeed' | 'abort' | 'canceled'
    result: Any  # PlanPath.Result


class GoalTracker:
    """
    One goal of the action, as the node's planning path sees it (``request.action``).

    The worker thread calls ``should_stop``, ``feedback``, ``planned`` and ``finished``; the
    first ``finished`` (or ``abandon``) decides, later ones are ignored.
    """

    def __init__(self, goal_handle, wake: Callable[[], None], name: str = ''):
        self.goal_handle = goal_handle
        self.name = name  # 'request 7', once the node numbered it
        self.done = Future()  # resolved with an Outcome
        self._wake = wake
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._path = None
        self._trajectory = None
        self.cancel_requested_at: Optional[float] = None

    @property
    def finished_already(self) -> bool:
        return self.done.done()

    def should_stop(self) -> bool:
        """Whether the sender cancelled this goal (the plan polls it with the worker's)."""
        return self._cancel.is_set()

    def cancel(self) -> None:
        self.cancel_requested_at = time.monotonic()
        self._cancel.set()

    def feedback(self, iteration: int, best_cost: float) -> None:
        """Publish one feedback message (from the worker thread; rclpy allows it)."""
        if self._cancel.is_set() or self.done.done():
            return
        try:
            self.goal_handle.publish_feedback(
                PlanPath.Feedback(iteration=int(iteration), best_cost=float(best_cost))
            )
        except Exception:  # noqa: BLE001 - the context went down under a plan: no feedback
            pass

    def planned(self, path, trajectory) -> None:
        """Keep the published messages of a plan for the result."""
        with self._lock:
            self._path, self._trajectory = path, trajectory

    def finished(self, state: str, reason: str, code: str = '', seconds: float = 0.0) -> None:
        """Decide the goal's outcome from the node's verdict (``~/status`` state and code)."""
        result = PlanPath.Result(message=reason, planning_time=duration(seconds))
        if state == SUCCEEDED:
            with self._lock:
                if self._path is not None:
                    result.path = self._path
                if self._trajectory is not None:
                    result.trajectory = self._trajectory
            status = 'succeed'
        elif state == PREEMPTED and self._cancel.is_set():
            result.error_code = CANCELED
            status = 'canceled'
        elif state == PREEMPTED:
            result.error_code = code or PREEMPTED_CODE
            status = 'abort'
        else:  # failed, rejected
            result.error_code = code or INTERNAL_ERROR
            status = 'abort'
        self._resolve(Outcome(status, result))

    def abandon(self, reason: str, code: str = SHUTTING_DOWN) -> None:
        """End the goal aborted unless it has ended (the node is shutting down)."""
        self._resolve(Outcome('abort', PlanPath.Result(error_code=code, message=reason)))

    def _resolve(self, outcome: Outcome) -> None:
        with self._lock:
            if self.done.done():
                return
            self.done.set_result(outcome)
        self._wake()


class PlanPathServer:
    """
    The action server of ``~/plan_path`` on ``node``; the node supplies the planning.

    - ``make_request(goal, tracker)``: check the goal and return the node's request for
      it (``tracker`` rides along as ``request.action``); raise a ValueError (with a
      ``code``) to refuse it.
    - ``submit(request)``: hand it to the goal worker (the latest goal wins).
    - ``refused(exc, goal)``: report a refusal (log and ``~/status``), as for goal_pose.
    """

    def __init__(
        self,
        node,
        make_request: Callable[[Any, GoalTracker], Any],
        submit: Callable[[Any], None],
        refused: Callable[[Exception, Any], None],
    ):
        self._node = node
        self._make_request = make_request
        self._submit = submit
        self._refused = refused
        self._lock = threading.Lock()
        self._trackers: Dict[bytes, GoalTracker] = {}
        self._stopping = False
        self._wake = node.create_guard_condition(lambda: None)
        self._server = ActionServer(
            node,
            PlanPath,
            contract.PLAN_PATH_ACTION,
            self._execute,
            callback_group=ReentrantCallbackGroup(),
            goal_callback=self._on_goal,
            handle_accepted_callback=self._on_accepted,
            cancel_callback=self._on_cancel,
            feedback_pub_qos_profile=contract.PLAN_PATH_FEEDBACK_QOS,
        )

    # ---- the server's callbacks (executor) ----------------------------------------------
    def _on_goal(self, goal) -> GoalResponse:
        # Every goal is accepted while the node runs, a bad one to end aborted with its code.
        return GoalResponse.REJECT if self._stopping else GoalResponse.ACCEPT

    def _on_accepted(self, goal_handle) -> None:
        tracker = GoalTracker(goal_handle, self._trigger)
        key = bytes(goal_handle.goal_id.uuid)
        with self._lock:
            self._trackers[key] = tracker
        goal_handle.execute()  # schedules _execute, which awaits the outcome
        goal = goal_handle.request
        try:
            request = self._make_request(goal, tracker)
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self._refused(exc, goal)
            code = getattr(exc, 'code', '') or INTERNAL_ERROR
            text = (
                str(exc)
                if isinstance(exc, ValueError)
                else f'internal error: {type(exc).__name__}: {exc}'
            )
            tracker.finished(REJECTED, text, code)
            return
        tracker.name = f'request {request.number}'
        self._submit(request)

    def _on_cancel(self, goal_handle) -> CancelResponse:
        with self._lock:
            tracker = self._trackers.get(bytes(goal_handle.goal_id.uuid))
        if tracker is None or tracker.finished_already:
            return CancelResponse.REJECT
        tracker.cancel()
        self._node.get_logger().info(
            f'plan_path: cancel of {tracker.name or "a goal"} accepted; it stops at its next '
            'iteration'
        )
        return CancelResponse.ACCEPT

    async def _execute(self, goal_handle):
        key = bytes(goal_handle.goal_id.uuid)
        with self._lock:
            tracker = self._trackers.get(key)
        if tracker is None:  # cannot happen: _on_accepted registers it first
            goal_handle.abort()
            return PlanPath.Result(error_code=INTERNAL_ERROR, message='unknown goal')
        try:
            outcome = await tracker.done
        finally:
            with self._lock:
                self._trackers.pop(key, None)
        if outcome.status == 'succeed':
            goal_handle.succeed()
        elif outcome.status == 'canceled' and goal_handle.is_cancel_requested:
            goal_handle.canceled()
            self._node.get_logger().info(
                f'plan_path: {tracker.name} canceled '
                f'{1e3 * (time.monotonic() - tracker.cancel_requested_at):.0f} ms after its '
                'cancel request'
            )
        else:
            goal_handle.abort()
        return outcome.result

    def _trigger(self) -> None:
        if self._node.context.ok():
            self._wake.trigger()  # the awaiting execute coroutine resumes

    # ---- lifetime -------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Refuse new goals; end every goal not yet ended aborted (SHUTTING_DOWN)."""
        with self._lock:
            self._stopping = True
            trackers = list(self._trackers.values())
        for tracker in trackers:
            tracker.abandon('the node is shutting down')

    def destroy(self) -> None:
        """Destroy the action server and its guard condition (the node's executor stopped)."""
        self._server.destroy()
        self._node.destroy_guard_condition(self._wake)


_said_off = []  # the node logs the missing interface once, not at every configure


def create(node, make_request, submit, refused) -> Optional[PlanPathServer]:
    """Return the ``~/plan_path`` server, or None (logged once at INFO) without the interface."""
    if PlanPath is None:
        if _said_off:
            return None
        _said_off.append(True)
        node.get_logger().info(
            f'~/plan_path is off: grkoa_interfaces cannot be imported ({IMPORT_ERROR}); bash '
            'run.sh builds it into the venv, colcon build on a ROS install'
        )
        return None
    return PlanPathServer(node, make_request, submit, refused)
