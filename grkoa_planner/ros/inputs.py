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
The node's inputs: goals, starts and ``~/get_plan`` queries, checked or refused.

- ``goal_pose`` plans from the current start (``Plans.submit``: the latest goal wins); the
  goals DDS dropped before one arrived are counted (``dropped.DroppedGoals``).
- ``start_pose``, ``/initialpose`` (RViz's "2D Pose Estimate") and ``~/odom`` (the live
  start, ``live_start.LiveStart``) set the start of later plans, as does the ``start``
  parameter.
- ``~/get_plan`` plans its own start and goal (an empty frame_id stands for the current
  start or the ``goal`` parameter); its callback is a coroutine in a reentrant group that
  hands the request to the query worker and *awaits* the answer.
- A ``~/plan_path`` goal (``plan_action``) is checked as a ``~/get_plan`` request is, with
  its options in force (``plan_path_request``), and goes to the goal worker as a goal
  (``submit_goal``).

A pose must be in the ``frame_id`` frame, finite, with a finite non-zero quaternion, inside
the bounds, above terrain + clearance and outside the threats; a goal with z <= 0 is lifted
first (``planner.goal_height_above_ground``, logged at INFO). Goals and queries are refused
while the node is not active (``NOT_ACTIVE``, the lifecycle state named); starts are taken
in any state the inputs exist in (inactive or active). A world change is applied
wherever it puts the start; goals from a start that is invalid in the current world are
refused with the reason (``blocked`` on ~/status, ``report_blocked``). A refusal is logged
and published on ~/status (``rejected``); a callback never raises.

What ``Inputs`` reads of the node (``node.py``): ``settings``, ``start`` (which it sets),
``world``, ``world_lock``, ``world_state``, ``live``, ``ids``, ``dropped``, ``active``,
``log()`` and ``report_dropped()``.
"""

import time
from typing import Optional

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import (
    BLOCKED,
    goal_orientation_or_none,
    initial_pose_to_pose_stamped,
    pose_to_array,
    REJECTED,
)
from grkoa_msgs_py.trajectory import odometry_to_pose_stamped, stamp_text
from nav_msgs.msg import Odometry
from nav_msgs.srv import GetPlan
import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future

from . import plan_action, requests
from .lifecycle import current_state, not_active
from .parameters import Settings
from .plans import Request
from .requests import fmt as _fmt
from ..errors import BUSY, code_of, field_of, INTERNAL_ERROR, PlanInputError, SHUTTING_DOWN


class Inputs:
    """The pose subscriptions and the ``~/get_plan`` service of one node."""

    def __init__(self, node, status, plans, world_topics):
        self._node = node
        self._status = status  # status.StatusTopic
        self._plans = plans  # plans.Plans
        self._world_topics = world_topics  # world_topics.WorldTopics: shows the start
        self._waiting = set()  # Futures of ~/get_plan calls not yet answered
        self._goal_sub = node.create_subscription(
            PoseStamped, contract.GOAL_TOPIC, self._goal_received, contract.POSE_QOS
        )
        self._subscriptions = (
            self._goal_sub,
            node.create_subscription(
                PoseStamped, contract.START_TOPIC, self.on_start, contract.POSE_QOS
            ),
            node.create_subscription(
                PoseWithCovarianceStamped,
                contract.INITIAL_POSE_TOPIC,
                self._on_initial_pose,
                contract.INITIAL_POSE_QOS,
            ),
            node.create_subscription(
                Odometry, contract.ODOM_TOPIC, self._on_odom, contract.ODOM_QOS
            ),
        )
        self._service = node.create_service(
            GetPlan,
            contract.GET_PLAN_SERVICE,
            self._on_get_plan,
            qos_profile=contract.GET_PLAN_QOS,
            callback_group=ReentrantCallbackGroup(),
        )

    def destroy(self) -> None:
        """Destroy the subscriptions and the service."""
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)
        self._node.destroy_service(self._service)

    # ---- the start in the current world -------------------------------------------------
    def _start_problem(self, scenario) -> Optional[PlanInputError]:
        """Why the live start is not a valid start in ``scenario`` (None if it is)."""
        try:
            requests.check_point('start', self._node.start, scenario)
        except PlanInputError as exc:
            return exc
        return None

    def _checked_start(self, settings: Settings) -> np.ndarray:
        """Return the live start, or raise PlanInputError saying why no goal can start there."""
        start = self._node.start
        problem = self._start_problem(settings.scenario)
        if problem is not None:
            raise PlanInputError(
                f'the current start {_fmt(start)} is not valid in the current world: '
                f'{problem}; goals are refused until the start moves (start_pose, '
                '/initialpose, the start parameter) or the world changes',
                field='start',
                code=problem.code,
            )
        return start

    def report_blocked(self, settings: Settings, when: str = 'after a world change') -> None:
        """Say on ~/status if the start or the default goal is invalid in the world."""
        problems = []
        start = self._start_problem(settings.scenario)
        if start is not None:
            problems.append(
                (
                    start,
                    f'the current start {_fmt(self._node.start)} is not '
                    f'valid: {start}; goals are refused until the start moves or '
                    'the world changes',
                )
            )
        try:
            requests.check_point('goal', settings.scenario.goal, settings.scenario)
        except PlanInputError as exc:
            problems.append(
                (
                    exc,
                    f'the default goal {_fmt(settings.scenario.goal)} is not '
                    f'valid: {exc}; ~/get_plan without a goal is refused until it '
                    'moves',
                )
            )
        if not problems:
            return
        text = f'{when}: ' + '; and '.join(t for _, t in problems)
        self._node.log().warn(text)
        first = problems[0][0]
        self._status.publish(
            BLOCKED, text, source='world', code=first.code, field=first.field or ''
        )

    # ---- topics -------------------------------------------------------------------------
    def _checked(self, name: str, msg: PoseStamped, settings: Settings, lift: bool):
        """Check a pose message (requests.check_pose); log a lift at INFO."""
        if self._plans.stopping:
            raise PlanInputError(f'{name} arrived during shutdown', field=name, code=SHUTTING_DOWN)
        o = msg.pose.orientation
        checked = requests.check_pose(
            name,
            msg.header.frame_id,
            pose_to_array(msg),
            (o.x, o.y, o.z, o.w),
            settings.scenario,
            settings.goal_height,
            lift,
        )
        if checked.note:
            self._node.log().info(checked.note)
        return checked.point

    def _goal_received(self, msg: PoseStamped, info: dict) -> None:
        """Count the goals DDS dropped before this one (``dropped``), then take it."""
        self._node.dropped.received(
            info.get('publication_sequence_number'), self._goal_sub.get_publisher_count()
        )
        self.on_goal(msg)
        self._node.report_dropped()

    def on_goal(self, msg: PoseStamped) -> None:
        """Take a goal_pose: check it and the start, and hand it to the goal worker."""
        node = self._node
        try:
            if not node.active:
                raise not_active(current_state(node))
            settings, world = node.world_snapshot()
            goal = self._checked('goal_pose', msg, settings, lift=True)
            start = self._checked_start(settings)
            node.live.check('goal_pose', start, time.monotonic(), settings.planner.start_timeout)
            requests.check_distinct('goal_pose', start, goal)
            request = Request(
                next(node.ids),
                'goal_pose',
                start,
                goal,
                settings,
                world,
                orientation=goal_orientation_or_none(msg.pose.orientation),
                stamp=stamp_text(msg.header.stamp),
            )
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self.reject('goal_pose', exc, msg)
            return
        self.submit_goal(request)

    def submit_goal(self, request: Request) -> None:
        """Hand a goal (goal_pose, ~/plan_path) to the goal worker: the latest wins."""
        node = self._node
        with node.world_lock:
            node.world_state.goal_requested(request.number, request.goal, request.orientation)
            self._plans.submit(request)

    def plan_path_request(self, goal, tracker) -> Request:
        """Check a ~/plan_path goal as a ~/get_plan request is; return its request."""
        node = self._node
        if not node.active:
            raise not_active(current_state(node))
        applied, world = node.world_snapshot()
        settings = plan_action.with_options(applied, goal)
        start = (
            self._checked_start(settings)
            if not goal.start.header.frame_id
            else self._checked('plan_path.start', goal.start, settings, lift=False)
        )
        node.live.check('plan_path', start, time.monotonic(), settings.planner.start_timeout)
        point = (
            requests.check_point('goal', settings.scenario.goal, settings.scenario)
            if not goal.goal.header.frame_id
            else self._checked('plan_path.goal', goal.goal, settings, lift=True)
        )
        requests.check_distinct('plan_path.goal', start, point)
        return Request(
            next(node.ids),
            'plan_path',
            start,
            point,
            settings,
            world,
            orientation=goal_orientation_or_none(goal.goal.pose.orientation),
            stamp=stamp_text(goal.goal.header.stamp),
            action=tracker,
        )

    def on_start(self, msg: PoseStamped, source: str = 'start_pose') -> None:
        """Take a start (start_pose, or ``source``): the start of later plans."""
        node = self._node
        try:
            # RViz's 2D Pose Estimate sends z = 0: lifted above the ground like a goal.
            start = self._checked(source, msg, node.settings, lift=source == 'initialpose')
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            if node.live.should_report(source, code_of(exc, INTERNAL_ERROR), time.monotonic()):
                self.reject(source, exc, msg)
            return
        node.start = start
        self._world_topics.start_changed(start)
        text = f'start set to {_fmt(start)} ({source}); it applies from the next goal'
        # A stream (start_pose, ~/odom at the vehicle's rate) logs its first start only.
        if node.live.started(start, source, time.monotonic()):
            node.log().info(text)
        else:
            node.log().debug(text)

    def _on_odom(self, msg: Odometry) -> None:
        """Take the live start from the vehicle's odometry, checked as a start_pose."""
        self.on_start(odometry_to_pose_stamped(msg), source='odom')

    def _on_initial_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Take a start from RViz's "2D Pose Estimate", checked as a start_pose."""
        self.on_start(initial_pose_to_pose_stamped(msg), source='initialpose')

    # ---- the service --------------------------------------------------------------------
    async def _on_get_plan(self, request: GetPlan.Request, response: GetPlan.Response):
        """
        Plan request.start -> request.goal; an empty frame_id means the node's default.

        ``request.tolerance`` is ignored: the goal is planned exactly, or refused.
        A query: it never pre-empts a goal plan and never publishes on planned_path. The
        answer is an empty Path (with its header) when the request is refused (BUSY when
        GET_PLAN_QUEUE queries already wait), the plan fails, or the node shuts down; the
        reason is logged and published on ~/status.
        """
        node = self._node
        queries = self._plans.queries
        settings, world = node.world_snapshot()
        try:
            if queries.stopping:
                raise PlanInputError('get_plan arrived during shutdown', code=SHUTTING_DOWN)
            if not node.active:
                raise not_active(current_state(node))
            start = (
                self._checked_start(settings)
                if not request.start.header.frame_id
                else self._checked('get_plan.start', request.start, settings, lift=False)
            )
            node.live.check('get_plan', start, time.monotonic(), settings.planner.start_timeout)
            goal = (
                requests.check_point('goal', settings.scenario.goal, settings.scenario)
                if not request.goal.header.frame_id
                else self._checked('get_plan.goal', request.goal, settings, lift=True)
            )
            requests.check_distinct('get_plan.goal', start, goal)
            answer = Future()
            job = Request(
                next(node.ids),
                'get_plan',
                start,
                goal,
                settings,
                world,
                answer=answer,
                orientation=goal_orientation_or_none(request.goal.pose.orientation),
                stamp=stamp_text(request.goal.header.stamp),
            )
            self._waiting.add(answer)
            if not queries.submit(job):
                self._waiting.discard(answer)
                if queries.stopping:
                    raise PlanInputError('get_plan arrived during shutdown', code=SHUTTING_DOWN)
                raise PlanInputError(
                    f'busy: {queries.depth} get_plan requests already wait; try again later',
                    code=BUSY,
                )
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self.reject('get_plan', exc, request.goal)
            response.plan = self._plans.empty_path(settings.frame_id)
            return response
        node.log().info(f'request {job.number} (get_plan): {_fmt(start)} -> {_fmt(goal)}')
        try:
            response.plan = await answer
        finally:
            self._waiting.discard(answer)
        return response

    def reject(self, source: str, exc: Exception, msg: PoseStamped) -> None:
        """Log a refused request and publish it on ~/status (``rejected``, its code)."""
        position = pose_to_array(msg)
        code = code_of(exc) if isinstance(exc, ValueError) else INTERNAL_ERROR
        text = (
            str(exc)
            if isinstance(exc, ValueError)
            else f'internal error: {type(exc).__name__}: {exc}'
        )
        self._node.log().warn(f'{source} refused: {text}')
        self._status.publish(
            REJECTED,
            text,
            source=source,
            code=code,
            field=field_of(exc) or '',
            frame_id=msg.header.frame_id,
            position=position,
            request_stamp=stamp_text(msg.header.stamp),
        )
