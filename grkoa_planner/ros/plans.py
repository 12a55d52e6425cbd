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
The node's plans: the two planning threads, and what a finished plan publishes.

Goals (``goal_pose``, ``~/plan_path`` and re-plans of the last goal) go to one worker thread
that runs ``plan()`` for the latest; a newer goal pre-empts it (``plan(should_stop=...)`` polls
between chunks of the population's evaluation). ``~/get_plan`` queries go to a second
worker, in turn (a queue of at most ``GET_PLAN_QUEUE``, BUSY beyond); queries never pre-empt
goals and never publish on ``planned_path``. The workers publish cost, status and path
themselves (rclpy publishers are thread-safe) and wake the executor (``node.wake``) when a
service answer is ready.

A running plan is never restarted by a world change: when it ends it is re-checked
against the current world before it is published, under the node's world lock (shared
with the parameter callback), and re-planned if it fails (``world_state.WorldState``
decides). On each world change the latched path is re-checked and withdrawn (an empty
Path, an empty trajectory) when it is no longer feasible (``recheck_latched``); new speed
or acceleration limits re-time it (``retime_latched``).

``~/cost`` carries the best cost after initialisation and after every iteration of a goal
plan, and once more after the refinement (iterations + 2 messages per plan at most, fewer
when the global search ends at its stall, ``planner.stall_iterations``; iterations + 1 with
``planner.refine`` false). A ``~/plan_path`` goal's ``request.action`` (a
``plan_action.GoalTracker``) gets the same values as feedback, adds its cancel to the
plan's stop check, and is told the published messages and the outcome.

The lifecycle (``lifecycle.py``): a plan that ends while the node is not active (it was
deactivated as the plan ran) publishes nothing and is ``preempted`` (``NOT_ACTIVE``);
``cancel`` stops the plans of a deactivation, and nothing is re-planned while the node is
not active; ``withdraw`` empties the latched path at cleanup.

What ``Plans`` reads of the node (``node.py``): ``settings``, ``world`` (the world's
number), ``world_lock``, ``world_state``, ``start``, ``ids``, ``health``, ``dropped``,
``active``, ``log()``, ``report_dropped()`` and ``wake()``.
"""

from dataclasses import dataclass
import threading
import time
from typing import Any, Optional

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import FAILED, path_to_msg, PLANNING, PREEMPTED, SUCCEEDED, WITHDRAWN
from nav_msgs.msg import Path
import numpy as np
from rclpy.duration import Duration
from rclpy.task import Future
from std_msgs.msg import Float64

from . import requests, world_state
from .parameters import Settings
from .requests import fmt as _fmt
from .status import ACK_SECONDS  # at cleanup, the longest a withdrawal waits
from .trajectory_topic import TrajectoryTopic
from .worker import LatestRequestWorker, QueueWorker
from ..errors import (
    CANCELED,
    code_of,
    INTERNAL_ERROR,
    NO_FEASIBLE_PATH,
    NOT_ACTIVE,
    RESOURCE_LIMIT,
    SHUTTING_DOWN,
    WORLD_CHANGED,
)
from ..planning import kernels
from ..planning.planner import is_paper_mode, plan

DEACTIVATED = 'the node was deactivated'


@dataclass(eq=False)
class Request:
    """One plan request, from a goal_pose, a ~/plan_path goal or ~/get_plan."""

    number: int
    source: str  # 'goal_pose' | 'plan_path' | 'get_plan' | 'replan'
    start: np.ndarray  # (3,)
    goal: np.ndarray  # (3,)
    settings: Settings  # the snapshot it is planned with
    world: int  # the world it is planned in (PlannerNode.world)
    answer: Optional[Future] = None  # set to a Path (possibly empty) for ~/get_plan
    orientation: Optional[np.ndarray] = None  # the goal's x, y, z, w; None: the identity
    why: str = ''  # a re-plan's trigger ('path crosses threat 4')
    stamp: str = ''  # the goal's header stamp: how its sender knows it
    action: Any = None  # a ~/plan_path goal's plan_action.GoalTracker

    @property
    def is_goal(self) -> bool:
        """Whether it plans for planned_path (a goal or a re-plan), not a query."""
        return self.source != 'get_plan'

    @property
    def frame_id(self) -> str:
        return self.settings.frame_id


class Plans:
    """The goal and query workers, ``planned_path``, ``~/trajectory`` and ``~/cost``."""

    def __init__(self, node, status, world_topics):
        self._node = node
        self._status = status  # status.StatusTopic
        self._world_topics = world_topics  # world_topics.WorldTopics
        self._path_pub = node.create_publisher(Path, contract.PATH_TOPIC, contract.PATH_QOS)
        self._cost_pub = node.create_publisher(Float64, contract.COST_TOPIC, contract.COST_QOS)
        self._trajectory = TrajectoryTopic(node)
        # Goals: the latest pre-empts the one in progress. Queries (~/get_plan): in turn, on
        # their own thread; nothing but shutdown stops one.
        self.worker = LatestRequestWorker(
            self._plan_safely, self._superseded, name='grkoa_planner_worker'
        )
        self.queries = QueueWorker(
            self._plan_safely,
            contract.GET_PLAN_QUEUE,
            name='grkoa_planner_queries',
            patience=node.settings.planner.get_plan_timeout,
        )
        # The pipeline's compiled kernels load now, beside the node's start, not in its
        # first plan (about a second of CPU; a plan that comes first waits for it). Not for a
        # node in the paper's mode, which never uses them: a change out of it loads them
        # in its first plan.
        if kernels.AVAILABLE and not is_paper_mode(node.settings.planner):
            threading.Thread(target=kernels.warm, name='grkoa_planner_warm', daemon=True).start()

    @property
    def workers(self) -> tuple:
        return (self.worker, self.queries)

    @property
    def stopping(self) -> bool:
        """Whether the goal worker was told to stop (the node shuts down)."""
        return self.worker.stopping

    def destroy(self) -> None:
        """Destroy the publishers (the workers must have stopped)."""
        for pub in (self._path_pub, self._cost_pub):
            self._node.destroy_publisher(pub)
        self._trajectory.destroy()

    # ---- the lifecycle ------------------------------------------------------------------
    def cancel(self) -> None:
        """
        Stop the plans of a deactivation: the running ones end preempted (``_run``).

        Call with ``node.active`` false. The requests that waited are answered here.
        """
        for request in self.worker.cancel() + self.queries.cancel():
            self._finish(request, PREEMPTED, f'{DEACTIVATED} before it started', code=NOT_ACTIVE)

    def wait_idle(self, timeout: float) -> bool:
        """Wait until neither worker runs a plan (True), or ``timeout`` seconds pass."""
        deadline = time.monotonic() + timeout
        while not all(w.idle() for w in self.workers):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.005)
        return True

    def withdraw(self, why: str) -> None:
        """Empty the latched path and trajectory, whatever the world (the cleanup)."""
        node = self._node
        with node.world_lock:
            if node.world_state.path is None:
                return
            frame = node.world_state.frame
            self._path_pub.publish(self.empty_path(frame))
            self._trajectory.withdraw(frame, node.get_clock().now().to_msg())
        self._world_topics.plan_withdrawn()
        text = f'planned_path withdrawn: {why}'
        node.log().info(text)
        self._status.publish(WITHDRAWN, text, source='lifecycle', code=NOT_ACTIVE)
        # The publishers go next: their readers get the empty path first.
        for pub in (self._path_pub, self._trajectory.publisher):
            pub.wait_for_all_acked(Duration(seconds=ACK_SECONDS))

    # ---- hand-off to the workers --------------------------------------------------------
    def submit(self, request: Request) -> None:
        """Hand a goal (or a re-plan) to the goal worker; it pre-empts the one in progress."""
        self._node.log().info(
            f'request {request.number} ({request.source}): '
            f'{_fmt(request.start)} -> {_fmt(request.goal)}'
        )
        if not self.worker.submit(request):
            self._finish(request, PREEMPTED, 'the node is shutting down', code=SHUTTING_DOWN)

    def _superseded(self, dropped: Request, newer: Request) -> None:
        self._finish(dropped, PREEMPTED, f'superseded by request {newer.number} before it started')

    def _worker_of(self, request: Request):
        return self.queries if request.source == 'get_plan' else self.worker

    def _plan_safely(self, request: Request) -> None:
        """Run one request on a worker thread; whatever happens, answer its caller."""
        worker = self._worker_of(request)
        try:
            self._run(request, worker)
        except Exception as exc:  # noqa: BLE001 - the worker must outlive a bad plan
            # Publishing fails once a signal has shut the context down: not an error.
            if worker.stopping or not self._node.context.ok():
                self._abandon(request)
            else:
                self._node.log().error(
                    f'request {request.number} failed: {type(exc).__name__}: {exc}'
                )
                self._finish(
                    request,
                    FAILED,
                    f'internal error: {type(exc).__name__}: {exc}',
                    code=INTERNAL_ERROR,
                )
        finally:
            self.answer(request, None)

    def _run(self, request: Request, worker) -> None:
        node = self._node
        settings = request.settings
        self._status.publish(
            PLANNING,
            f're-planning: {request.why}' if request.why else '',
            request,
            algorithm=settings.algorithm,
            iterations_budget=settings.iterations,
        )
        on_iteration, should_stop = (
            self._publish_cost if request.is_goal else None,
            worker.should_stop,
        )
        tracker = request.action  # a ~/plan_path goal: feedback, cancel
        if tracker is not None:

            def on_iteration(k, best):
                self._publish_cost(k, best)
                tracker.feedback(k, best)

            def should_stop():
                return worker.should_stop() or tracker.should_stop()

        try:
            result = plan(
                settings.scenario,
                start=request.start,
                goal=request.goal,
                on_iteration=on_iteration,
                should_stop=should_stop,
                **settings.plan_arguments(),
            )
        except MemoryError:
            self._finish(
                request, FAILED, 'the plan needs more memory than there is', code=RESOURCE_LIMIT
            )
            return
        except ValueError as exc:
            self._finish(request, FAILED, str(exc), code=code_of(exc))
            return
        if worker.stopping:
            self._abandon(request)
            return
        values = {
            'iteration': len(result.history) - 1,
            'best_cost': result.cost,
            'length': result.length,
            'feasible': result.feasible,
            'seconds': result.seconds,
            'evaluations': result.evaluations,
            'seed': result.seed,
            'algorithm': result.algorithm,
        }
        path = None
        decision = world_state.Decision()
        with node.world_lock:
            world_reason = None
            changed = node.world != request.world
            if changed:
                world_reason = requests.recheck(
                    node.settings.scenario, result.path, request.frame_id
                )
            verdict = requests.classify(
                result.stopped, worker.superseded(), result.feasible, result.reason, world_reason
            )
            values['world'] = node.world  # the world it was judged (and published) in
            if not node.active:  # deactivated as it ran: nothing is published
                verdict = requests.Verdict(PREEMPTED, f'stopped: {DEACTIVATED}', NOT_ACTIVE)
            elif verdict.state == PREEMPTED and request.source == 'get_plan':
                verdict = requests.Verdict(
                    PREEMPTED,
                    f'stopped after planner.get_plan_timeout='
                    f'{self.queries.patience:g} s of planning while other get_plan requests '
                    'waited',
                )
            elif verdict.state == PREEMPTED and tracker is not None and tracker.should_stop():
                verdict = requests.Verdict(
                    PREEMPTED, 'canceled by its ~/plan_path client', CANCELED
                )
            if verdict.publish:
                # Timed under the current limits (a few ms; the verdict stands meanwhile).
                path, trajectory = self._timed_messages(request, result, node.settings.scenario)
                if tracker is not None:
                    tracker.planned(path, trajectory)
                if request.is_goal:
                    self._path_pub.publish(path)
                    self._trajectory.publish(
                        trajectory,
                        request.start,
                        result.waypoints,
                        request.goal,
                        result.path,
                        request.orientation,
                    )
                    node.world_state.path_published(request.number, result.path, request.frame_id)
            if changed and request.is_goal and verdict.state != PREEMPTED:
                # The world changed while it ran: it was not restarted, and is judged (and
                # published, if feasible) in the world of now; re-planned from it if not.
                decision = node.world_state.plan_ended(
                    request.number,
                    verdict.publish,
                    world_reason or '',
                    node.settings.planner.replan_on_change,
                )
        if verdict.code == WORLD_CHANGED:
            values['feasible'] = False
        if path is not None:
            self.answer(request, path)
            if request.is_goal:
                self._world_topics.plan_published(
                    request.start, request.goal, result.waypoints, result.path
                )
        reason, code = verdict.reason, verdict.code
        if request.why and verdict.state == SUCCEEDED:
            reason = f're-planned: {request.why}'
        elif request.why and verdict.state == FAILED:
            reason = f'no feasible path to the goal any more ({request.why}): {reason}'
            code = code or NO_FEASIBLE_PATH
        if getattr(result, 'notes', ''):  # e.g. corridor seeding fell back to random
            reason = '; '.join(r for r in (reason, result.notes) if r)
        if decision.replan:
            reason = '; '.join(r for r in (reason, 're-planning from the current world') if r)
        self._finish(request, verdict.state, reason, code=code, **values)
        if verdict.state == FAILED and request.is_goal:
            self.recheck_latched(f'request {request.number} failed')
        if decision.replan:
            with node.world_lock:
                # Unless a newer goal came meanwhile: it wins.
                if node.world_state.last_request == request.number:
                    self.replan(decision, node.settings)

    def _timed_messages(self, request: Request, result, scenario) -> tuple:
        """Return the stamped Path and the trajectory of a result (not published)."""
        return self._trajectory.messages(
            scenario,
            request.start,
            result.waypoints,
            request.goal,
            result.path,
            request.frame_id,
            self._node.get_clock().now().to_msg(),
            request.orientation,
        )

    def _abandon(self, request: Request) -> None:
        self._node.log().info(f'request {request.number} abandoned: shutting down')

    def _finish(self, request: Request, state: str, reason: str, code: str = '', **values) -> None:
        node = self._node
        summary = ', '.join(
            f'{k}={_fmt(v)}'
            for k, v in values.items()
            if k in ('iteration', 'best_cost', 'length', 'seconds')
        )
        text = (
            f'request {request.number} {state}'
            + (f': {reason}' if reason else '')
            + (f' ({summary})' if summary else '')
        )
        # rclpy fixes a logging call site's severity at its first call: one site per level.
        if state in (SUCCEEDED, PREEMPTED):  # a pre-empted goal is the normal case
            node.log().info(text)
        else:
            node.log().warn(text)
        if request.is_goal:
            node.report_dropped(force=True)
            values.setdefault('goals_dropped', node.dropped.total)
        node.health.finished(request.source, state, reason)
        self._status.publish(state, reason, request, code=code, **values)
        if code == CANCELED:  # its sender does not want it any more: no re-plan
            node.world_state.canceled(request.number)
        node.world_state.finished(request.number)
        if request.action is not None:
            request.action.finished(state, reason, code, values.get('seconds', 0.0))
        self.answer(request, None)

    def answer(self, request: Request, path: Optional[Path]) -> None:
        """Resolve a ~/get_plan answer once (an empty Path unless given one)."""
        if request.answer is None or request.answer.done():
            return
        request.answer.set_result(path if path is not None else self.empty_path(request.frame_id))
        self._node.wake()  # the awaiting coroutine resumes on the executor

    def _publish_cost(self, iteration: int, best: float) -> None:
        if not self.worker.stopping:
            self._cost_pub.publish(Float64(data=float(best)))

    def empty_path(self, frame_id: str) -> Path:
        return path_to_msg(np.zeros((0, 3)), frame_id, self._node.get_clock().now().to_msg())

    # ---- the latched path in a new world ------------------------------------------------
    def retime_latched(self, settings: Settings) -> None:
        """Re-time the latched path for new speed or acceleration limits (same points)."""
        node = self._node
        with node.world_lock:
            path = self._trajectory.retime(settings.scenario, node.get_clock().now().to_msg())
            if path is not None:
                self._path_pub.publish(path)
        if path is not None:
            node.log().info(
                'planned_path and ~/trajectory re-timed for uav.max_speed='
                f'{_fmt(settings.scenario.max_speed)}, uav.max_acceleration='
                f'{_fmt(settings.scenario.max_acceleration)}'
            )

    def recheck_latched(self, why: str) -> str:
        """
        Withdraw the latched path if it is no longer feasible in the current world.

        Return why it was withdrawn ('' if it was not).
        """
        node = self._node
        with node.world_lock:
            frame = node.world_state.frame
            reason = node.world_state.recheck(node.settings.scenario)
            if not reason:
                return ''
            self._path_pub.publish(self.empty_path(frame))
            self._trajectory.withdraw(frame, node.get_clock().now().to_msg())
        self._world_topics.plan_withdrawn()
        text = f'planned_path withdrawn: {why}: {reason}'
        node.log().warn(text)
        self._status.publish(WITHDRAWN, text, source='world', code=WORLD_CHANGED)
        return reason

    def replan(self, decision: world_state.Decision, settings: Settings) -> None:
        """Plan the last goal again from the current start, if ``decision`` says so."""
        if not decision.replan:
            return
        node = self._node
        if not node.active:
            node.log().info(
                f'the last goal is not re-planned ({decision.reason}): the node is not active'
            )
            return
        try:
            start = requests.check_point('start', node.start, settings.scenario)
            goal = requests.check_point('goal', decision.goal, settings.scenario)
            requests.check_distinct('goal', start, goal)
        except ValueError as exc:
            reason = f'cannot re-plan the last goal ({decision.reason}): {exc}'
            node.log().warn(reason)
            self._status.publish(
                FAILED, reason, source='replan', code=code_of(exc, NO_FEASIBLE_PATH)
            )
            return
        request = Request(
            next(node.ids),
            'replan',
            start,
            goal,
            settings,
            node.world,
            orientation=decision.orientation,
            why=decision.reason,
        )
        with node.world_lock:
            node.world_state.goal_requested(request.number, goal, request.orientation, replan=True)
            self.submit(request)
