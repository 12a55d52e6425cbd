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
The ROS 2 node ``grkoa_planner``: parameters, topics, a service, two workers.

Wiring only: the checks and verdicts are ``requests``, the planning is ``planner.plan``,
the messages are ``grkoa_msgs_py``, the parameters are ``parameters``, the hand-off to the
planning threads is ``worker``.

Threads. One SingleThreadedExecutor runs every callback: the pose subscriptions, the
parameter services and ``~/get_plan``. Goals go to one worker thread that runs ``plan()``
for the latest goal; a newer goal pre-empts it (``plan(should_stop=...)`` polls between
chunks of the population's evaluation). ``~/get_plan`` is a query: its callback is a
coroutine in a reentrant group that hands the request to a second worker (a queue of at
most ``GET_PLAN_QUEUE``, BUSY beyond) and *awaits* the answer; queries never pre-empt goals
and never publish on ``planned_path``. The workers publish cost, status and path
themselves (rclpy publishers are thread-safe) and wake the executor through a guard
condition when a service answer is ready. A parameter set request is validated, and a new
world's costly set-up (the terrain curvature bound) computed, on a third thread
(``grkoa_planner_setup``) while its coroutine waits; the executor then applies the
prepared change in one step, so it is never blocked by a world's set-up. A terrain left
unchanged (threats, start, UAV ...) keeps its bound. SIGINT and SIGTERM reach the
planning threads at once through ``signal_watch.SignalWatch``; the main thread then shuts
the node down in order.

The world. Every accepted change of the world's parameters (``requests.WORLD_NAMES``) is
a new world, numbered. A finished plan whose world changed while it ran is re-checked
against the current one before it is published, under a lock shared with the parameter
callback; on each world change the latched path is re-checked and withdrawn (an empty
Path) when it is no longer feasible. A world change that would make the live start
invalid is refused.

Inputs: ``goal_pose`` (plans from the current start), ``start_pose`` (sets the start of
later plans, as does the ``start`` parameter), ``~/get_plan`` (plans its own start and goal;
an empty frame_id stands for the current start or the ``goal`` parameter). A pose must be
in the ``frame_id`` frame, finite, with a finite non-zero quaternion, inside the bounds,
above terrain + clearance and outside the threats; a goal with z <= 0 is lifted first
(``planner.goal_height_above_ground``, logged at INFO).

States on ``~/status``: planning, then succeeded | failed | preempted; rejected for
refused input or parameters; withdrawn when the latched path was replaced by an empty
one. Every status carries ``code`` (``grkoa_planner.errors``, empty when all is well)
beside the sentence in ``reason``. ``~/cost`` carries the best cost after initialisation
and after every iteration of a goal plan, and once more after the refinement
(iterations + 2 messages per plan; iterations + 1 with ``planner.refine`` false).
"""

import array
from dataclasses import dataclass
import difflib
import itertools
import signal
import sys
import threading
import time
from typing import Any, Optional

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import (FAILED, goal_orientation_or_none,
                                   initial_pose_to_pose_stamped, path_to_msg, PLANNING,
                                   pose_to_array, PREEMPTED, REJECTED, status_msg, SUCCEEDED,
                                   WITHDRAWN)
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException, \
    ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_msgs.msg import Float64

from . import replan, requests
from .parameter_service import expand_world_request, normalise_empty_arrays, startup_arrays, \
    TransactionalParameterService
from .parameters import declarations, default_values, HILLS, SCENARIO_NAMES, Settings, \
    settings_from_parameters, THREATS
from .requests import fmt as _fmt, WORLD_NAMES
from .signal_watch import SignalWatch
from .worker import LatestRequestWorker, QueueWorker
from .world_topics import WorldTopics
from ..errors import BUSY, code_of, field_of, INTERNAL_ERROR, INVALID_PARAMETER, \
    MISSING_PARAMETER, NO_FEASIBLE_PATH, PlanInputError, RESOURCE_LIMIT, SHUTTING_DOWN, \
    WORLD_CHANGED
from ..planner import plan

WORKER_JOIN_SECONDS = 5.0
SPIN_PERIOD = 0.05           # seconds; the longest the executor waits without work (and
#                              the longest a SIGINT waits to be seen)
FLUSH_SECONDS = 1.0          # at shutdown, how long the executor keeps sending answers
LINGER_SECONDS = 0.2         # ... and how long it lingers after the last one was sent
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
REQUIRE_SCENARIO = 'require_scenario'


@dataclass(eq=False)
class _Request:
    """One plan request, from a goal_pose or from ~/get_plan."""

    number: int
    source: str                    # 'goal_pose' | 'get_plan' | 'replan'
    start: np.ndarray              # (3,)
    goal: np.ndarray               # (3,)
    settings: Settings             # the snapshot it is planned with
    world: int                     # the world it is planned in (PlannerNode._world)
    answer: Optional[Future] = None    # set to a Path (possibly empty) for ~/get_plan
    orientation: Optional[np.ndarray] = None   # the goal's x, y, z, w; None: the identity
    why: str = ''                  # a re-plan's trigger ('path crosses threat 4')

    @property
    def is_goal(self) -> bool:
        """Whether it plans for planned_path (a goal or a re-plan), not a query."""
        return self.source != 'get_plan'

    @property
    def frame_id(self) -> str:
        return self.settings.frame_id


@dataclass(eq=False)
class _SetUp:
    """A set request's validation, run on the set-up thread (``_prepare_parameters``)."""

    values: dict                   # the planner parameters after the change
    names: frozenset               # the names it sets
    current: Settings              # the node's settings it was checked against
    start: np.ndarray              # the live start it was checked against
    done: Future
    result: Optional[tuple] = None   # (Settings or None, refusal or None)

    def matches(self, values: dict, names: set, current: Settings,
                start: np.ndarray) -> bool:
        """Whether the change being applied is the one prepared, against the same state."""
        return (self.result is not None and self.names == frozenset(names)
                and current is self.current and np.array_equal(start, self.start)
                and _same_values(values, self.values))


class PlannerNode(Node):
    """Plans start -> goal paths on request and publishes them (see the README)."""

    def __init__(self, **kwargs):
        # The parameter services are the node's own: a set request is one transaction
        # (see parameter_service.py for why).
        super().__init__(contract.NODE_NAME, start_parameter_services=False, **kwargs)
        # Not a sublogger registered with rosout: it prints only.
        self._console = rclpy.logging.get_logger(f'{self.get_logger().name}.shutdown')
        self._settings = self._declare_parameters()   # raises ValueError when invalid
        self._start = self._settings.scenario.start   # the last start_pose, or `start`
        self._ids = itertools.count(1)
        # The world: bumped on every accepted change of WORLD_NAMES. The lock makes "check
        # against the current world, then publish" one step against a parameter change.
        self._world = 0
        self._world_lock = threading.RLock()
        self._latched: Optional[np.ndarray] = None   # what planned_path holds (None: empty)
        self._latched_frame = ''
        self._validated = None    # (names, Settings) accepted by the last on-set callback
        self._refusal = None      # (reason, code, field) of the last refusal of ours
        self._replanner = replan.Replanner()
        defaults = default_values()
        self._prepared: Optional[_SetUp] = None   # the set request being applied
        self._answer_ready = self.create_guard_condition(lambda: None)
        self._normalise = normalise_empty_arrays(HILLS + THREATS)
        # Set requests are validated, and a new world set up, on this thread (see
        # _prepare_parameters); the executor applies the prepared result.
        self._setup = QueueWorker(self._set_up, 4, name='grkoa_planner_setup')
        self._parameter_services = TransactionalParameterService(
            self, lambda ps: expand_world_request(ps, HILLS, THREATS, SCENARIO_NAMES, defaults),
            on_refused=lambda names, reason: self._report_refusal(
                names, reason, INVALID_PARAMETER, names),
            prepare=self._prepare_parameters)

        self._path_pub = self.create_publisher(Path, contract.PATH_TOPIC, contract.PATH_QOS)
        self._cost_pub = self.create_publisher(Float64, contract.COST_TOPIC, contract.COST_QOS)
        self._status_pub = self.create_publisher(DiagnosticStatus, contract.STATUS_TOPIC,
                                                 contract.STATUS_LATCHED_QOS)
        self._world_topics = WorldTopics(self, self._settings.scenario)
        self.create_subscription(PoseStamped, contract.GOAL_TOPIC, self._on_goal,
                                 contract.POSE_QOS)
        self.create_subscription(PoseStamped, contract.START_TOPIC, self._on_start,
                                 contract.POSE_QOS)
        self.create_subscription(PoseWithCovarianceStamped, contract.INITIAL_POSE_TOPIC,
                                 self._on_initial_pose, contract.INITIAL_POSE_QOS)
        self.create_service(GetPlan, contract.GET_PLAN_SERVICE, self._on_get_plan,
                            qos_profile=contract.GET_PLAN_QOS,
                            callback_group=ReentrantCallbackGroup())
        self._waiting = set()     # Futures of ~/get_plan calls not yet answered
        self.add_pre_set_parameters_callback(self._normalise)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._world_topics.world_changed(self._settings.scenario, self._start)

        # Goals: the latest pre-empts the one in progress. Queries (~/get_plan): in turn, on
        # their own thread; nothing but shutdown stops one.
        self._worker = LatestRequestWorker(self._plan_safely, self._superseded,
                                           name='grkoa_planner_worker')
        self._queries = QueueWorker(self._plan_safely, contract.GET_PLAN_QUEUE,
                                    name='grkoa_planner_queries',
                                    patience=contract.GET_PLAN_PATIENCE)
        self._report_startup()

    # ---- parameters ---------------------------------------------------------------------
    def _declare_parameters(self) -> Settings:
        defaults = default_values()
        table = declarations()
        self._names = tuple(name for name, _, _ in table)
        require = self.declare_parameter(REQUIRE_SCENARIO, False, ParameterDescriptor(
            description='Refuse to start unless the terrain (terrain.hills.*) comes from '
                        'the parameters (a file or -p), instead of falling back to the '
                        'built-in complex forest. The launch file sets it true.',
            read_only=True)).value
        for name, default, descriptor in table:
            self.declare_parameter(name, default, descriptor)
        # The terrain and threat arrays were declared by type: fill the ones left out. An
        # empty list in a parameters file reaches rclpy as an unset override: it is given,
        # and empty. Every parameter holds a value, so that `ros2 param dump` lists them
        # all. A threat list left out means no threats when a terrain is given; with
        # neither given, the defaults are the complex forest, threats included.
        overrides = getattr(self, '_parameter_overrides', {}) or {}
        given = {n: n in overrides or self._value(n) is not None for n in HILLS + THREATS}
        self._scenario_given = any(given[n] for n in HILLS)
        if require is True and not self._scenario_given:
            raise PlanInputError(
                f'{REQUIRE_SCENARIO} is true but no terrain was given: terrain.hills.* are '
                "not among the parameters (is the parameters file keyed to this node's "
                f"name '{self.get_fully_qualified_name()}' or to '/**'?)",
                field='terrain.hills.x', code=MISSING_PARAMETER)
        fill = startup_arrays(given, HILLS, THREATS, defaults)
        fill.update({n: [] for n in HILLS + THREATS if given[n] and self._value(n) is None})
        self.set_parameters([Parameter(n, Parameter.Type.DOUBLE_ARRAY, v)
                             for n, v in fill.items()])
        values = self._values()
        try:
            requests.check_budget(values)
            return settings_from_parameters(values)
        except MemoryError:
            raise PlanInputError('the parameters need more memory than there is',
                                 code=RESOURCE_LIMIT) from None

    def _unknown_overrides(self) -> list:
        """Parameter overrides (file, -p) that match no declared parameter."""
        overrides = getattr(self, '_parameter_overrides', {}) or {}
        declared = set(self._parameters)
        return sorted(n for n in overrides if n not in declared)

    def _report_startup(self) -> None:
        s = self._settings
        unknown = self._unknown_overrides()
        if unknown:
            hints = []
            for name in unknown:
                near = difflib.get_close_matches(name, list(self._parameters), n=1)
                hints.append(f'{name} (did you mean {near[0]}?)' if near else name)
            self._log().warn('parameters that match no declared parameter, ignored: '
                             + ', '.join(hints))
        hill_threats = s.scenario.n_effective_threats - s.scenario.n_threats
        text = (f'ready: {s.scenario.n_hills} hills, {s.scenario.n_threats} threats'
                + (f' (+{hill_threats} hill threats)' if hill_threats else '') + ', frame '
                f"'{s.frame_id}', {s.algorithm} N={s.population} K={s.iterations}; start "
                f'{_fmt(self._start)}; goals on {self.resolve_topic_name(contract.GOAL_TOPIC)}')
        if self._scenario_given:
            self._log().info(text)
        else:
            self._log().warn(text + '; NO SCENARIO GIVEN: planning on the built-in complex '
                             'forest (pass --params-file keyed to this node, or set '
                             f'{REQUIRE_SCENARIO}:=true to refuse to start without one)')

    def _value(self, name: str) -> Any:
        try:
            return self.get_parameter(name).value
        except ParameterUninitializedException:
            return None

    def _values(self) -> dict:
        """Map each declared planner parameter to its value; leave unset ones (no threats) out."""
        values = {n: _plain(self._value(n)) for n in self._names}
        return {n: v for n, v in values.items() if v is not None}

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        """Validate the whole set as it would be after the change; reject with a reason."""
        self._validated = None
        prepared, self._prepared = self._prepared, None
        try:
            values, names = self._values_after(parameters)
        except PlanInputError as exc:
            return self._refuse(str(exc), exc.code, exc.field)
        except Exception as exc:  # noqa: BLE001 - a callback must never raise
            return self._refuse(f'the change could not be read: {exc}', INTERNAL_ERROR, '')
        if not names & set(self._names):
            return SetParametersResult(successful=True)
        if prepared is not None and prepared.matches(values, names, self._settings,
                                                     self._start):
            settings, refusal = prepared.result    # validated and set up off the executor
        else:
            settings, refusal = check_change(values, names, self._settings, self._start)
            if settings is not None and prepared is not None and prepared.result \
                    and prepared.result[0] is not None:
                # Something moved meanwhile (the live start): the terrain's set-up stands.
                _keep_world_setup(prepared.result[0].scenario, settings.scenario)
        if refusal is not None:
            return self._refuse(*refusal)
        self._validated = (frozenset(names), settings)
        return SetParametersResult(successful=True)

    def _values_after(self, parameters) -> tuple:
        """Return (the planner parameters' values after ``parameters`` apply, their names)."""
        values = self._values()
        names = set()
        for p in parameters:
            names.add(p.name)
            if p.name not in self._names:
                continue                           # use_sim_time, require_scenario ...
            if p.type_ == Parameter.Type.NOT_SET:
                raise PlanInputError(f'{p.name} cannot be deleted: every parameter of this '
                                     'node always has a value', field=p.name,
                                     code=INVALID_PARAMETER)
            values[p.name] = _plain(p.value)
        return values, names

    async def _prepare_parameters(self, parameters) -> str:
        """
        Validate a set request, and set up its world, on the set-up thread; await it.

        Run by the parameter services (on the executor) before they apply the request.
        What is found (Settings with the new world's curvature bound computed, or the
        refusal) is handed to ``_on_set_parameters`` through ``self._prepared``; that
        callback uses it only if nothing it depends on moved meanwhile, and validates
        again (on the executor) otherwise. Return a refusal reason, or '' to go on.
        """
        try:
            values, names = self._values_after(self._normalise(list(parameters)))
        except Exception:  # noqa: BLE001 - _on_set_parameters refuses it, with the reason
            return ''
        if not names & set(self._names):
            return ''
        job = _SetUp(values, frozenset(names), self._settings, np.array(self._start),
                     Future())
        if not self._setup.submit(job):
            return 'the node is shutting down' if self._setup.stopping else ''
        await job.done
        if job.result is None:
            return 'the node is shutting down' if self._setup.stopping else ''
        self._prepared = job
        return ''

    def _set_up(self, job: '_SetUp') -> None:
        """On the set-up thread: validate ``job`` and compute its world's costly set-up."""
        try:
            settings, refusal = check_change(job.values, job.names, job.current, job.start)
            if settings is not None and job.names & WORLD_NAMES:
                try:
                    settings.scenario.curvature_bound      # cached on the scenario
                except MemoryError:
                    settings, refusal = None, ('the terrain needs more memory than there is',
                                               RESOURCE_LIMIT, 'terrain.hills.x')
                except Exception as exc:  # noqa: BLE001 - a world that cannot be checked
                    settings, refusal = None, (
                        f'the terrain cannot be set up: {type(exc).__name__}: {exc}',
                        INTERNAL_ERROR, 'terrain.hills.x')
            job.result = (settings, refusal)
        finally:
            job.done.set_result(True)
            if self.context.ok():
                self._answer_ready.trigger()      # the awaiting coroutine resumes

    def _refuse(self, reason: str, code: str, field: str) -> SetParametersResult:
        self._refusal = (reason, code, field)
        return SetParametersResult(successful=False, reason=reason)

    def set_parameters_atomically(self, parameter_list) -> SetParametersResult:
        """
        Set parameters as rclpy does, and report every refusal on the log and ~/status.

        Both parameter services come through here. rclpy itself refuses a wrong type or a
        value outside a descriptor's range before ``_on_set_parameters`` sees it; reporting
        here covers those refusals as well as the node's own.
        """
        names = ', '.join(p.name for p in parameter_list)
        self._refusal = None
        try:
            result = super().set_parameters_atomically(parameter_list)
        except ParameterNotDeclaredException as exc:
            self._report_refusal(names, str(exc), INVALID_PARAMETER, names)
            raise
        except Exception as exc:  # noqa: BLE001 - e.g. a read-only parameter: refuse
            result = SetParametersResult(successful=False, reason=str(exc))
        if not result.successful:
            reason, code, field = self._refusal or (result.reason, INVALID_PARAMETER, names)
            self._report_refusal(names, result.reason, code, field)
        return result

    def _report_refusal(self, names: str, reason: str, code: str, field: str) -> None:
        self._log().warn(f'parameter change refused ({names}): {reason}')
        self._publish_status(REJECTED, f'parameters: {reason}', source='parameters',
                             code=code, field=field)

    def _on_parameters_set(self, parameters) -> None:
        names = {p.name for p in parameters}
        if not names & set(self._names):
            return
        validated, self._validated = self._validated, None
        try:
            if validated is not None and validated[0] == frozenset(names):
                settings = validated[1]
            else:
                settings = validate_change(self._values(), names, self._settings,
                                           self._start)
        except Exception as exc:  # noqa: BLE001 - accepted already; keep the old settings
            self._log().error(f'parameters set ({", ".join(sorted(names))}) but not applied: '
                              f'{exc}')
            return
        world = bool(names & WORLD_NAMES)
        with self._world_lock:
            self._settings = settings   # one reference swap: a request keeps its snapshot
            if 'start' in names:
                self._start = settings.scenario.start
            withdrawn = ''
            if world:
                self._world += 1
                withdrawn = self._recheck_latched(
                    f'parameters changed ({", ".join(sorted(names))})')
        self._log().info(f'parameters set ({", ".join(sorted(names))}); they apply from '
                         'the next plan')
        if world:
            self._replan(self._replanner.decide(settings.planner.replan_on_change, withdrawn),
                         settings)
        if names & SCENARIO_NAMES:
            self._world_topics.world_changed(settings.scenario, self._start)

    def _recheck_latched(self, why: str) -> str:
        """
        Withdraw the latched path if it is no longer feasible in the current world.

        Return why it was withdrawn ('' if it was not).
        """
        with self._world_lock:
            if self._latched is None:
                return ''
            reason = requests.recheck(self._settings.scenario, self._latched,
                                      self._latched_frame)
            if not reason:
                return ''
            frame = self._latched_frame
            self._latched = None
            self._path_pub.publish(self._empty_path(frame))
            self._replanner.path_withdrawn()
        self._world_topics.plan_withdrawn()
        text = f'planned_path withdrawn: {why}: {reason}'
        self._log().warn(text)
        self._publish_status(WITHDRAWN, text, source='world', code=WORLD_CHANGED)
        return reason

    def _replan(self, decision: replan.WorldDecision, settings: Settings) -> None:
        """Plan the last goal again from the current start, if ``decision`` says so."""
        if not decision.replan:
            return
        try:
            start = requests.check_point('start', self._start, settings.scenario)
            goal = requests.check_point('goal', decision.goal, settings.scenario)
            requests.check_distinct('goal', start, goal)
        except ValueError as exc:
            reason = f'cannot re-plan the last goal ({decision.reason}): {exc}'
            self._log().warn(reason)
            self._publish_status(FAILED, reason, source='replan',
                                 code=code_of(exc, NO_FEASIBLE_PATH))
            return
        request = _Request(next(self._ids), 'replan', start, goal, settings, self._world,
                           orientation=decision.orientation, why=decision.reason)
        self._replanner.goal_requested(request.number, goal, request.orientation)
        self._submit(request)

    # ---- input --------------------------------------------------------------------------
    def _checked(self, name: str, msg: PoseStamped, settings: Settings, lift: bool):
        """Check a pose message (requests.check_pose); log a lift at INFO."""
        if self._worker.stopping:
            raise PlanInputError(f'{name} arrived during shutdown', field=name,
                                 code=SHUTTING_DOWN)
        o = msg.pose.orientation
        checked = requests.check_pose(name, msg.header.frame_id, pose_to_array(msg),
                                      (o.x, o.y, o.z, o.w), settings.scenario,
                                      settings.goal_height, lift)
        if checked.note:
            self._log().info(checked.note)
        return checked.point

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            settings = self._settings
            goal = self._checked('goal_pose', msg, settings, lift=True)
            start = self._start
            requests.check_distinct('goal_pose', start, goal)
            request = _Request(next(self._ids), 'goal_pose', start, goal, settings,
                               self._world,
                               orientation=goal_orientation_or_none(msg.pose.orientation))
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self._reject('goal_pose', exc, msg)
            return
        self._replanner.goal_requested(request.number, goal, request.orientation)
        self._submit(request)

    def _on_start(self, msg: PoseStamped, source: str = 'start_pose') -> None:
        try:
            # RViz's 2D Pose Estimate sends z = 0: lifted above the ground like a goal.
            start = self._checked(source, msg, self._settings, lift=source == 'initialpose')
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self._reject(source, exc, msg)
            return
        self._start = start
        self._world_topics.start_changed(start)
        self._log().info(f'start set to {_fmt(start)} ({source}); it applies from the next '
                         'goal')

    def _on_initial_pose(self, msg: PoseWithCovarianceStamped) -> None:
        """Take a start from RViz's "2D Pose Estimate", checked as a start_pose."""
        self._on_start(initial_pose_to_pose_stamped(msg), source='initialpose')

    async def _on_get_plan(self, request: GetPlan.Request, response: GetPlan.Response):
        """
        Plan request.start -> request.goal; an empty frame_id means the node's default.

        ``request.tolerance`` is ignored: the goal is planned exactly, or refused.
        A query: it never pre-empts a goal plan and never publishes on planned_path. The
        answer is an empty Path (with its header) when the request is refused (BUSY when
        GET_PLAN_QUEUE queries already wait), the plan fails, or the node shuts down; the
        reason is logged and published on ~/status.
        """
        settings = self._settings
        try:
            if self._queries.stopping:
                raise PlanInputError('get_plan arrived during shutdown', code=SHUTTING_DOWN)
            start = (self._start if not request.start.header.frame_id else
                     self._checked('get_plan.start', request.start, settings, lift=False))
            goal = (settings.scenario.goal if not request.goal.header.frame_id else
                    self._checked('get_plan.goal', request.goal, settings, lift=True))
            requests.check_distinct('get_plan.goal', start, goal)
            answer = Future()
            job = _Request(next(self._ids), 'get_plan', start, goal, settings, self._world,
                           answer=answer,
                           orientation=goal_orientation_or_none(request.goal.pose.orientation))
            self._waiting.add(answer)
            if not self._queries.submit(job):
                self._waiting.discard(answer)
                if self._queries.stopping:
                    raise PlanInputError('get_plan arrived during shutdown',
                                         code=SHUTTING_DOWN)
                raise PlanInputError(f'busy: {self._queries.depth} get_plan requests already '
                                     'wait; try again later', code=BUSY)
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self._reject('get_plan', exc, request.goal)
            response.plan = self._empty_path(settings.frame_id)
            return response
        self._log().info(f'request {job.number} (get_plan): {_fmt(start)} -> {_fmt(goal)}')
        try:
            response.plan = await answer
        finally:
            self._waiting.discard(answer)
        return response

    def _reject(self, source: str, exc: Exception, msg: PoseStamped) -> None:
        position = pose_to_array(msg)
        code = code_of(exc) if isinstance(exc, ValueError) else INTERNAL_ERROR
        text = str(exc) if isinstance(exc, ValueError) else \
            f'internal error: {type(exc).__name__}: {exc}'
        self._log().warn(f'{source} refused: {text}')
        self._publish_status(REJECTED, text, source=source, code=code,
                             field=field_of(exc) or '', frame_id=msg.header.frame_id,
                             position=position)

    # ---- hand-off to the workers --------------------------------------------------------
    def _submit(self, request: _Request) -> None:
        self._log().info(f'request {request.number} ({request.source}): '
                         f'{_fmt(request.start)} -> {_fmt(request.goal)}')
        if not self._worker.submit(request):
            self._finish(request, PREEMPTED, 'the node is shutting down', code=SHUTTING_DOWN)

    def _superseded(self, dropped: _Request, newer: _Request) -> None:
        self._finish(dropped, PREEMPTED, f'superseded by request {newer.number} before it '
                     'started')

    def _worker_of(self, request: _Request):
        return self._queries if request.source == 'get_plan' else self._worker

    def _plan_safely(self, request: _Request) -> None:
        """Run one request on a worker thread; whatever happens, answer its caller."""
        worker = self._worker_of(request)
        try:
            self._run(request, worker)
        except Exception as exc:  # noqa: BLE001 - the worker must outlive a bad plan
            # Publishing fails once a signal has shut the context down: not an error.
            if worker.stopping or not self.context.ok():
                self._abandon(request)
            else:
                self._log().error(f'request {request.number} failed: {type(exc).__name__}: '
                                  f'{exc}')
                self._finish(request, FAILED, f'internal error: {type(exc).__name__}: {exc}',
                             code=INTERNAL_ERROR)
        finally:
            self._answer(request, None)

    def _run(self, request: _Request, worker) -> None:
        settings = request.settings
        self._publish_status(PLANNING, f're-planning: {request.why}' if request.why else '',
                             request, algorithm=settings.algorithm,
                             iterations_budget=settings.iterations)
        try:
            result = plan(settings.scenario, start=request.start, goal=request.goal,
                          on_iteration=self._publish_cost if request.is_goal else None,
                          should_stop=worker.should_stop, **settings.plan_arguments())
        except MemoryError:
            self._finish(request, FAILED, 'the plan needs more memory than there is',
                         code=RESOURCE_LIMIT)
            return
        except ValueError as exc:
            self._finish(request, FAILED, str(exc), code=code_of(exc))
            return
        if worker.stopping:
            self._abandon(request)
            return
        values = {'iteration': len(result.history) - 1, 'best_cost': result.cost,
                  'length': result.length, 'feasible': result.feasible,
                  'seconds': result.seconds, 'evaluations': result.evaluations,
                  'seed': result.seed, 'algorithm': result.algorithm}
        path = None
        with self._world_lock:
            world_reason = None
            if self._world != request.world:
                world_reason = requests.recheck(self._settings.scenario, result.path,
                                                request.frame_id)
            verdict = requests.classify(result.stopped, worker.superseded(), result.feasible,
                                        result.reason, world_reason)
            values['world'] = self._world     # the world it was judged (and published) in
            if verdict.state == PREEMPTED and request.source == 'get_plan':
                verdict = requests.Verdict(
                    PREEMPTED, f'stopped after {contract.GET_PLAN_PATIENCE:g} s of planning '
                    'while other get_plan requests waited')
            if verdict.publish:
                path = path_to_msg(result.path, request.frame_id,
                                   self.get_clock().now().to_msg(),
                                   goal_orientation=request.orientation)
                if request.is_goal:
                    self._path_pub.publish(path)
                    self._latched = np.array(result.path)
                    self._latched_frame = request.frame_id
                    self._replanner.path_published(request.number, result.path,
                                                   request.frame_id)
        if verdict.code == WORLD_CHANGED:
            values['feasible'] = False
        if path is not None:
            self._answer(request, path)
            if request.is_goal:
                self._world_topics.plan_published(request.start, request.goal,
                                                  result.waypoints, result.path)
        reason, code = verdict.reason, verdict.code
        if request.why and verdict.state == SUCCEEDED:
            reason = f're-planned: {request.why}'
        elif request.why and verdict.state == FAILED:
            reason = f'no feasible path to the goal any more ({request.why}): {reason}'
            code = code or NO_FEASIBLE_PATH
        if getattr(result, 'notes', ''):       # e.g. corridor seeding fell back to random
            reason = '; '.join(r for r in (reason, result.notes) if r)
        self._finish(request, verdict.state, reason, code=code, **values)
        if verdict.state == FAILED and request.is_goal:
            self._recheck_latched(f'request {request.number} failed')

    def _abandon(self, request: _Request) -> None:
        self._log().info(f'request {request.number} abandoned: shutting down')

    def _finish(self, request: _Request, state: str, reason: str, code: str = '',
                **values) -> None:
        summary = ', '.join(f'{k}={_fmt(v)}' for k, v in values.items()
                            if k in ('iteration', 'best_cost', 'length', 'seconds'))
        text = (f'request {request.number} {state}' + (f': {reason}' if reason else '')
                + (f' ({summary})' if summary else ''))
        # rclpy fixes a logging call site's severity at its first call: one site per level.
        if state == SUCCEEDED:
            self._log().info(text)
        else:
            self._log().warn(text)
        self._publish_status(state, reason, request, code=code, **values)
        self._replanner.finished(request.number)
        self._answer(request, None)

    def _answer(self, request: _Request, path: Optional[Path]) -> None:
        """Resolve a ~/get_plan answer once (an empty Path unless given one)."""
        if request.answer is None or request.answer.done():
            return
        request.answer.set_result(path if path is not None else
                                  self._empty_path(request.frame_id))
        if self.context.ok():
            self._answer_ready.trigger()   # the awaiting coroutine resumes on the executor

    # ---- output -------------------------------------------------------------------------
    def _publish_cost(self, iteration: int, best: float) -> None:
        if not self._worker.stopping:
            self._cost_pub.publish(Float64(data=float(best)))

    def _publish_status(self, state: str, reason: str, request: Optional[_Request] = None,
                        source: str = '', **values) -> None:
        if self._worker.stopping or not self.context.ok():
            return
        base = {'source': request.source if request else source,
                'request_id': request.number if request else -1,
                'code': '', 'iteration': 0, 'best_cost': float('nan'),
                'length': float('nan'), 'feasible': False, 'seconds': 0.0}
        if request is not None:
            base.update(start=request.start, goal=request.goal)
        base.update(values)
        try:
            msg = status_msg(state, reason, name=self.get_name(), **base)
            self._status_pub.publish(msg)
            self._world_topics.status_published(msg)
        except Exception:  # noqa: BLE001 - the context went down between check and publish
            if self.context.ok():
                raise

    def _empty_path(self, frame_id: str) -> Path:
        return path_to_msg(np.zeros((0, 3)), frame_id, self.get_clock().now().to_msg())

    # ---- lifetime -----------------------------------------------------------------------
    def _log(self):
        """
        Return the node's logger; once the context is shut down, a console-only one.

        A signal shuts the context down before the node hears of it; a log line sent to
        /rosout after that makes rcl complain on stderr, so the last lines go to the
        console only.
        """
        return self.get_logger() if self.context.ok() else self._console

    def shutdown(self) -> None:
        """Stop the plans in progress, join the workers and answer waiting service calls."""
        # Every thread is told first, so that a plan in progress stops at its next check
        # whatever the others are doing; then they are joined.
        unfinished = self._worker.request_stop() + self._queries.request_stop()
        set_ups = self._setup.request_stop()
        self._world_topics.stop(WORKER_JOIN_SECONDS)
        for worker in (self._worker, self._queries, self._setup):
            worker.join(WORKER_JOIN_SECONDS)
        for job in set_ups:
            if not job.done.done():
                job.done.set_result(False)         # refused: the node is shutting down
        for worker in (self._worker, self._queries, self._setup):
            if worker.is_alive():
                self._log().error('planning worker did not stop')
        self._shutdown_answers = bool(self._waiting)
        for request in unfinished:
            self._answer(request, None)

    def interrupt(self) -> None:
        """
        Tell the plans in progress to stop now; from any thread (a signal's first step).

        ``shutdown`` does the rest; nothing is answered or joined here.
        """
        self._worker.interrupt()
        self._queries.interrupt()

    def answered_at_shutdown(self) -> bool:
        """Whether ~/get_plan callers were waiting when the node shut down."""
        return getattr(self, '_shutdown_answers', False)

    def answers_pending(self) -> bool:
        """Whether a ~/get_plan caller still waits for its response to be sent."""
        return bool(self._waiting)


def validate_change(values: dict, names: set, current: Settings,
                    live_start: np.ndarray) -> Settings:
    """
    Validate the parameter set ``values`` after a change of ``names``; return its Settings.

    ``current`` is the node's settings before the change, ``live_start`` its start (from
    start_pose or the start parameter). The budget is checked first (no allocation), the
    world's set-up is reused when the change leaves the world alone, and a change of the
    world must leave the live start valid. Raises ValueError (PlanInputError with a code).
    """
    requests.check_budget(values)
    world_change = bool(names & WORLD_NAMES)
    scenario = None
    if not world_change and not (names & SCENARIO_NAMES):
        scenario = current.scenario               # nothing of the world to set up again
    elif not world_change:
        scenario = current.scenario.replace(start=values['start'], goal=values['goal'])
    settings = settings_from_parameters(values, scenario=scenario)
    _keep_world_setup(current.scenario, settings.scenario)
    if world_change and 'start' not in names:
        # The live start must stay valid: a change of the world that would put it inside
        # a threat or under the terrain is refused (send a new start_pose first, or set
        # `start` in the same change).
        try:
            requests.check_point('start', live_start, settings.scenario)
        except PlanInputError as exc:
            raise PlanInputError(
                f'the change would make the current start {_fmt(live_start)} invalid: '
                f'{exc}', field=exc.field, code=exc.code) from None
    return settings


def check_change(values: dict, names: set, current: Settings, live_start: np.ndarray):
    """
    Run ``validate_change`` and never raise: return (Settings, None) or (None, refusal).

    A refusal is (reason, code, field). Whatever goes wrong (a bad value, a MemoryError,
    a bug) is a refusal, so a parameter callback cannot raise.
    """
    try:
        return validate_change(values, names, current, live_start), None
    except PlanInputError as exc:
        return None, (str(exc), exc.code, exc.field)
    except MemoryError:
        return None, ('the change needs more memory than there is', RESOURCE_LIMIT, '')
    except ValueError as exc:
        return None, (str(exc), code_of(exc), field_of(exc) or '')
    except Exception as exc:  # noqa: BLE001 - a callback must never raise
        return None, (f'the change could not be checked: {type(exc).__name__}: {exc}',
                      INTERNAL_ERROR, '')


def _same_values(a: dict, b: dict) -> bool:
    """Whether two parameter sets hold the same values (NaN differs: validated again)."""
    try:
        return a.keys() == b.keys() and all(bool(a[k] == b[k]) for k in a)
    except Exception:  # noqa: BLE001 - not comparable: validate again
        return False


def _plain(value: Any) -> Any:
    """Turn rclpy's array values (array.array) into lists: messages show [1.0, 2.0]."""
    return list(value) if isinstance(value, array.array) else value


# What the terrain's curvature bound depends on (Scenario.curvature_bound).
_TERRAIN_FIELDS = ('hills_x', 'hills_y', 'hills_height', 'hills_spread_x', 'hills_spread_y',
                   'bounds_min', 'bounds_max', 'terrain_source', 'grid_file', 'grid_resolution',
                   'grid_origin', 'grid_nodata', 'grid_offset', 'grid_canopy_file')


def _keep_world_setup(old, new) -> None:
    """
    Hand the costly set-up (the curvature bound) on to a scenario with the same terrain.

    The bound depends on the hills and the box only: a change of the threats, the start or
    the UAV reuses it, bit for bit; a new terrain computes its own.
    """
    cached = old.__dict__.get('curvature_bound')
    if cached is None or new is old or 'curvature_bound' in new.__dict__:
        return
    if all(np.array_equal(getattr(old, f), getattr(new, f)) for f in _TERRAIN_FIELDS):
        new.__dict__['curvature_bound'] = cached


def main(args=None) -> int:
    """Run the node until Ctrl-C or SIGTERM (exit 0); exit 1 on invalid parameters."""
    logger = rclpy.logging.get_logger(contract.NODE_NAME)
    # rclpy's own SIGINT/SIGTERM handler shuts the context down at once, from under the
    # executor and the worker: it raced the executor's wait set (RCLError, exit 1) and the
    # worker's last log lines ("Failed to publish log message to rosout") in about one
    # busy run in thirty. So the signal only asks to stop; main then stops the worker,
    # destroys the node and shuts rclpy down, in that order.
    stop = threading.Event()
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl reports bad --ros-args as RCLError
        logger.fatal(f'cannot start: {exc}')
        return 2
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in STOP_SIGNALS}
    watch = None
    try:
        try:
            node = PlannerNode()
        except (ValueError, ParameterException, MemoryError) as exc:
            code = getattr(exc, 'code', '') or INVALID_PARAMETER
            logger.fatal(f'invalid parameters: [{code}] {exc}')
            return 1
        # The plans in progress are told to stop the moment a signal arrives (a watcher
        # thread); the rest of the shutdown waits for the main thread.
        try:
            watch = SignalWatch(STOP_SIGNALS, lambda _: (stop.set(), node.interrupt()),
                                name='grkoa_planner_signals')
        except ValueError:       # not the main thread (main() called by a test): no watch
            watch = None
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # A bounded wait: a Python signal handler runs only between waits, so the main
            # thread sees a stop within SPIN_PERIOD (the plans stopped already).
            while not stop.is_set() and node.context.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD)
        finally:
            node.shutdown()      # stops the plans in progress and joins the workers
            # Send the answers of waiting ~/get_plan calls: their coroutines resume here.
            # DDS sends a response asynchronously: linger briefly so it leaves the process.
            deadline = time.monotonic() + FLUSH_SECONDS
            linger = None
            while node.context.ok() and time.monotonic() < deadline:
                if not node.answers_pending():
                    linger = linger or (time.monotonic() + LINGER_SECONDS
                                        if node.answered_at_shutdown() else 0.0)
                    if time.monotonic() >= linger:
                        break
                executor.spin_once(timeout_sec=0.02)
            executor.shutdown()
            node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if watch is not None:
            watch.close()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 0


if __name__ == '__main__':
    sys.exit(main())
