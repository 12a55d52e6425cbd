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

The world. Every accepted change of the world's parameters (``scenario.WORLD_NAMES``,
derived from the scenario's parameter table) is a new world, numbered. What is latched and
what a change does to it is ``world_state.WorldState``. A running plan is never restarted by
a change: when it ends it is re-checked against the current world before it is published,
under a lock shared with the parameter callback, and re-planned if it fails; on each world
change the latched path is re-checked and withdrawn (an empty Path) when it is no longer
feasible. A world change is applied wherever it puts the live start; goals from a start
that is invalid in the current world are refused with the reason (``blocked`` on
~/status).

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

from dataclasses import dataclass
import itertools
import os
import signal
import sys
import threading
import time
from typing import Optional

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import (BLOCKED, FAILED, goal_orientation_or_none,
                                   initial_pose_to_pose_stamped, path_to_msg, PLANNING,
                                   pose_to_array, PREEMPTED, REJECTED, status_msg, SUCCEEDED,
                                   WITHDRAWN)
from grkoa_msgs_py.trajectory import odometry_to_pose_stamped, stamp_text
from nav_msgs.msg import Odometry, Path
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from std_msgs.msg import Float64

from . import lifetime, requests, world_state
from .dropped import DroppedGoals
from .health import Health
from .live_start import LiveStart
from .parameter_handler import ParameterHandler, read_value, read_values
from .parameter_service import expand_world_request, normalise_empty_arrays, startup_arrays, \
                               TransactionalParameterService
from .parameters import declarations, default_values, HILLS, SCENARIO_NAMES, Settings, \
                        settings_from_parameters, THREATS
from .requests import fmt as _fmt
from .signal_watch import SignalWatch
from .trajectory_topic import TrajectoryTopic
from .worker import LatestRequestWorker, QueueWorker
from .world_topics import WorldTopics
from ..errors import BUSY, code_of, field_of, INTERNAL_ERROR, INVALID_PARAMETER, \
    MISSING_PARAMETER, NO_FEASIBLE_PATH, PlanInputError, RESOURCE_LIMIT, SHUTTING_DOWN, \
    WORLD_CHANGED
from ..planning.planner import plan
from ..settings import unknown_keys_error
from ..world.scenario import DYNAMICS_NAMES, WORLD_NAMES

WORKER_JOIN_SECONDS = 5.0
SPIN_PERIOD = 0.05           # seconds; the longest the executor waits without work (and
#                              the longest a SIGINT waits to be seen)
DRAIN_SECONDS = 2.0          # at shutdown, the longest the executor serves a backlog
DRAIN_GAP_SECONDS = 0.05     # ... which is over when nothing comes for this long
DRAIN_LINGER_SECONDS = 0.25  # ... then the answers get this long to leave
STOP_SIGNALS = lifetime.STOP_SIGNALS
REQUIRE_SCENARIO = 'require_scenario'
STRICT_PARAMETERS = 'strict_parameters'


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
    stamp: str = ''                # the goal's header stamp: how its sender knows it

    @property
    def is_goal(self) -> bool:
        """Whether it plans for planned_path (a goal or a re-plan), not a query."""
        return self.source != 'get_plan'

    @property
    def frame_id(self) -> str:
        return self.settings.frame_id


class PlannerNode(Node):
    """Plans start -> goal paths on request and publishes them (see the README)."""

    def __init__(self, **kwargs):
        # The parameter services are the node's own: a set request is one transaction
        # (see parameter_service.py for why).
        super().__init__(contract.NODE_NAME, start_parameter_services=False, **kwargs)
        # Not a sublogger registered with rosout: it prints only.
        self._console = rclpy.logging.get_logger(f'{self.get_logger().name}.shutdown')
        # Where a relative terrain.grid.file is looked for: the parameters files' folders.
        self._base_dirs = tuple(os.path.dirname(os.path.abspath(f))
                                for f in lifetime.params_files(sys.argv))
        settings = self._declare_parameters()   # raises ValueError when invalid
        self._start = settings.scenario.start   # the last start_pose, or `start`
        self._ids = itertools.count(1)
        # The world: bumped on every accepted change of WORLD_NAMES. The lock makes "check
        # against the current world, then publish" one step against a parameter change.
        self._world = 0
        self._world_lock = threading.RLock()
        # What planned_path holds, the last goal and the re-planning decisions.
        self._world_state = world_state.WorldState()
        defaults = default_values()
        self._answer_ready = self.create_guard_condition(lambda: None)
        normalise = normalise_empty_arrays(HILLS + THREATS)
        # The parameter transaction: validated, and a new world set up, on a thread of its
        # own; applied here (_apply_settings) in one step.
        self._params = ParameterHandler(self, self._names, settings, self._apply_settings,
                                        normalise, self._resume_awaiting, self._world_lock,
                                        self._base_dirs)
        self._parameter_services = TransactionalParameterService(
            self, lambda ps: expand_world_request(ps, HILLS, THREATS, SCENARIO_NAMES, defaults),
            on_refused=lambda names, reason: self._report_refusal(
                names, reason, INVALID_PARAMETER, names),
            prepare=self._params.prepare)

        self._path_pub = self.create_publisher(Path, contract.PATH_TOPIC, contract.PATH_QOS)
        self._cost_pub = self.create_publisher(Float64, contract.COST_TOPIC, contract.COST_QOS)
        self._status_pub = self.create_publisher(DiagnosticStatus, contract.STATUS_TOPIC,
                                                 contract.STATUS_LATCHED_QOS)
        self._live = LiveStart()
        self._health = Health(self._scenario_given, lambda: (
            self._live.age(self._start, time.monotonic()), self._settings.planner.start_timeout))
        self._world_topics = WorldTopics(self, self._settings.scenario, self._health)
        self._trajectory = TrajectoryTopic(self)
        self._dropped = DroppedGoals()
        self._goal_sub = self.create_subscription(PoseStamped, contract.GOAL_TOPIC,
                                                  self._goal_received, contract.POSE_QOS)
        self.create_subscription(PoseStamped, contract.START_TOPIC, self._on_start,
                                 contract.POSE_QOS)
        self.create_subscription(PoseWithCovarianceStamped, contract.INITIAL_POSE_TOPIC,
                                 self._on_initial_pose, contract.INITIAL_POSE_QOS)
        self.create_subscription(Odometry, contract.ODOM_TOPIC, self._on_odom,
                                 contract.ODOM_QOS)
        self.create_service(GetPlan, contract.GET_PLAN_SERVICE, self._on_get_plan,
                            qos_profile=contract.GET_PLAN_QOS,
                            callback_group=ReentrantCallbackGroup())
        self._waiting = set()     # Futures of ~/get_plan calls not yet answered
        self.add_pre_set_parameters_callback(normalise)
        self.add_on_set_parameters_callback(self._params.on_set)
        self.add_post_set_parameters_callback(self._params.post_set)
        self._world_topics.world_changed(self._settings.scenario, self._start)

        # Goals: the latest pre-empts the one in progress. Queries (~/get_plan): in turn, on
        # their own thread; nothing but shutdown stops one.
        self._worker = LatestRequestWorker(self._plan_safely, self._superseded,
                                           name='grkoa_planner_worker')
        self._queries = QueueWorker(self._plan_safely, contract.GET_PLAN_QUEUE,
                                    name='grkoa_planner_queries',
                                    patience=self._settings.planner.get_plan_timeout)
        self._report_startup()
        # A world that puts the start (or the default goal) inside a threat or under the
        # ground is still accepted, so that any node's dump starts an identical node.
        self._report_blocked(self._settings, 'at start-up')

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
        strict = self.declare_parameter(STRICT_PARAMETERS, True, ParameterDescriptor(
            description='Refuse to start (exit 1) when a parameter given at start-up (a '
                        'parameters file or -p) matches no parameter of this node: a '
                        'misspelt key would otherwise leave its default in force. false: '
                        'log a warning and go on.',
            read_only=True)).value
        for name, default, descriptor in table:
            self.declare_parameter(name, default, descriptor)
        unknown = self._unknown_overrides()
        if unknown:
            error = unknown_keys_error(unknown, self._parameters)
            if strict is not False:
                raise PlanInputError(
                    f'{error} (strict_parameters:=false ignores them with a warning)',
                    field=error.field, code=error.code)
            self._log().warn(f'{error}: ignored, and their defaults are in force '
                             '(strict_parameters is false)')
        # The terrain and threat arrays were declared by type: fill the ones left out. An
        # empty list in a parameters file reaches rclpy as an unset override: it is given,
        # and empty. Every parameter holds a value, so that `ros2 param dump` lists them
        # all. A threat list left out means no threats when a terrain is given; with
        # neither given, the defaults are the complex forest, threats included.
        overrides = getattr(self, '_parameter_overrides', {}) or {}
        given = {n: n in overrides or read_value(self, n) is not None for n in HILLS + THREATS}
        # An elevation raster is a terrain too; under it, hills left out mean none.
        grid = read_value(self, 'terrain.source') == 'grid'
        self._scenario_given = grid or any(given[n] for n in HILLS)
        if require is True and not self._scenario_given:
            raise PlanInputError(
                f'{REQUIRE_SCENARIO} is true but no terrain was given: terrain.hills.* (or '
                'terrain.source: grid) are not among the parameters (is the parameters file '
                f"keyed to this node's name '{self.get_fully_qualified_name()}' or to "
                "'/**'?)", field='terrain.hills.x', code=MISSING_PARAMETER)
        if grid:          # a raster given: hills and threats left out mean none
            defaults = dict(defaults, **{n: [] for n in HILLS + THREATS})
        fill = startup_arrays(given, HILLS, THREATS, defaults)
        fill.update({n: [] for n in HILLS + THREATS
                     if given[n] and read_value(self, n) is None})
        self.set_parameters([Parameter(n, Parameter.Type.DOUBLE_ARRAY, v)
                             for n, v in fill.items()])
        values = read_values(self, self._names)
        box = ('bounds.min', 'bounds.max')
        if grid and not any(n in overrides for n in box):
            for name in box:           # a raster's own extent (Scenario fills them in)
                values.pop(name)
        try:
            requests.check_budget(values)
            settings = settings_from_parameters(values, base_dirs=self._base_dirs)
        except MemoryError:
            raise PlanInputError('the parameters need more memory than there is',
                                 code=RESOURCE_LIMIT) from None
        if grid and not any(n in overrides for n in box):
            sc = settings.scenario           # every parameter holds what is in force
            self.set_parameters([Parameter(n, Parameter.Type.DOUBLE_ARRAY,
                                           [float(v) for v in getattr(sc, f)])
                                 for n, f in zip(box, ('bounds_min', 'bounds_max'))])
        return settings

    def _unknown_overrides(self) -> list:
        """Parameter overrides (file, -p) that match no declared parameter."""
        overrides = getattr(self, '_parameter_overrides', {}) or {}
        declared = set(self._parameters)
        # rclpy's QoS overrides are declared only where a publisher allows them.
        return sorted(n for n in overrides
                      if n not in declared and not n.startswith('qos_overrides.'))

    def _report_startup(self) -> None:
        s = self._settings
        hill_threats = s.scenario.n_effective_threats - s.scenario.n_threats
        text = (f'ready: {s.scenario.terrain.describe()}, {s.scenario.n_threats} threats'
                + (f' (+{hill_threats} hill threats)' if hill_threats else '') + ', frame '
                f"'{s.frame_id}', {s.algorithm} N={s.population} K={s.iterations}; start "
                f'{_fmt(self._start)}; goals on {self.resolve_topic_name(contract.GOAL_TOPIC)}')
        if self._scenario_given:
            self._log().info(text)
        else:
            self._log().warn(text + '; NO SCENARIO GIVEN: planning on the built-in complex '
                             'forest (pass --params-file keyed to this node, or set '
                             f'{REQUIRE_SCENARIO}:=true to refuse to start without one)')

    def set_parameters_atomically(self, parameter_list) -> SetParametersResult:
        """
        Set parameters as rclpy does, and report every refusal on the log and ~/status.

        Both parameter services come through here. rclpy itself refuses a wrong type or a
        value outside a descriptor's range before the handler's ``on_set`` sees it; reporting
        here covers those refusals as well as the node's own.
        """
        names = ', '.join(p.name for p in parameter_list)
        self._params.last_refusal = None
        try:
            result = super().set_parameters_atomically(parameter_list)
        except ParameterNotDeclaredException as exc:
            self._report_refusal(names, str(exc), INVALID_PARAMETER, names)
            raise
        except Exception as exc:  # noqa: BLE001 - e.g. a read-only parameter: refuse
            result = SetParametersResult(successful=False, reason=str(exc))
        if not result.successful:
            reason, code, field = self._params.last_refusal or (result.reason,
                                                                INVALID_PARAMETER, names)
            self._report_refusal(names, result.reason, code, field)
        return result

    def _report_refusal(self, names: str, reason: str, code: str, field: str) -> None:
        self._log().warn(f'parameter change refused ({names}): {reason}')
        self._publish_status(REJECTED, f'parameters: {reason}', source='parameters',
                             code=code, field=field)

    @property
    def _settings(self) -> Settings:
        """Return the applied settings: one snapshot, owned by the parameter handler."""
        return self._params.settings

    def _resume_awaiting(self) -> None:
        if self.context.ok():
            self._answer_ready.trigger()      # an awaiting service coroutine resumes

    def _apply_settings(self, settings: Settings, names: frozenset) -> None:
        """Apply validated settings (the handler holds the world lock and swapped them)."""
        world = bool(names & WORLD_NAMES)
        with self._world_lock:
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
                self._report_blocked(settings)
                self._replan(self._world_state.decide(settings.planner.replan_on_change,
                                                      withdrawn), settings)
        self._queries.patience = settings.planner.get_plan_timeout
        if names & DYNAMICS_NAMES:
            self._retime_latched(settings)
        if names & SCENARIO_NAMES:
            self._world_topics.world_changed(settings.scenario, self._start)

    def _start_problem(self, scenario) -> Optional[PlanInputError]:
        """Why the live start is not a valid start in ``scenario`` (None if it is)."""
        try:
            requests.check_point('start', self._start, scenario)
        except PlanInputError as exc:
            return exc
        return None

    def _checked_start(self, settings: Settings) -> np.ndarray:
        """Return the live start, or raise PlanInputError saying why no goal can start there."""
        problem = self._start_problem(settings.scenario)
        if problem is not None:
            raise PlanInputError(
                f'the current start {_fmt(self._start)} is not valid in the current world: '
                f'{problem}; goals are refused until the start moves (start_pose, '
                '/initialpose, the start parameter) or the world changes',
                field='start', code=problem.code)
        return self._start

    def _report_blocked(self, settings: Settings, when: str = 'after a world change') -> None:
        """Say on ~/status if the start or the default goal is invalid in the world."""
        problems = []
        start = self._start_problem(settings.scenario)
        if start is not None:
            problems.append((start, f'the current start {_fmt(self._start)} is not valid: '
                             f'{start}; goals are refused until the start moves or the '
                             'world changes'))
        try:
            requests.check_point('goal', settings.scenario.goal, settings.scenario)
        except PlanInputError as exc:
            problems.append((exc, f'the default goal {_fmt(settings.scenario.goal)} is not '
                             f'valid: {exc}; ~/get_plan without a goal is refused until it '
                             'moves'))
        if not problems:
            return
        text = f'{when}: ' + '; and '.join(t for _, t in problems)
        self._log().warn(text)
        first = problems[0][0]
        self._publish_status(BLOCKED, text, source='world', code=first.code,
                             field=first.field or '')

    def _retime_latched(self, settings: Settings) -> None:
        """Re-time the latched path for new speed or acceleration limits (same points)."""
        with self._world_lock:
            path = self._trajectory.retime(settings.scenario, self.get_clock().now().to_msg())
            if path is not None:
                self._path_pub.publish(path)
        if path is not None:
            self._log().info('planned_path and ~/trajectory re-timed for uav.max_speed='
                             f'{_fmt(settings.scenario.max_speed)}, uav.max_acceleration='
                             f'{_fmt(settings.scenario.max_acceleration)}')

    def _recheck_latched(self, why: str) -> str:
        """
        Withdraw the latched path if it is no longer feasible in the current world.

        Return why it was withdrawn ('' if it was not).
        """
        with self._world_lock:
            frame = self._world_state.frame
            reason = self._world_state.recheck(self._settings.scenario)
            if not reason:
                return ''
            self._path_pub.publish(self._empty_path(frame))
            self._trajectory.withdraw(frame, self.get_clock().now().to_msg())
        self._world_topics.plan_withdrawn()
        text = f'planned_path withdrawn: {why}: {reason}'
        self._log().warn(text)
        self._publish_status(WITHDRAWN, text, source='world', code=WORLD_CHANGED)
        return reason

    def _replan(self, decision: world_state.Decision, settings: Settings) -> None:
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
        with self._world_lock:
            self._world_state.goal_requested(request.number, goal, request.orientation,
                                             replan=True)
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
            start = self._checked_start(settings)
            self._live.check('goal_pose', start, time.monotonic(),
                             settings.planner.start_timeout)
            requests.check_distinct('goal_pose', start, goal)
            request = _Request(next(self._ids), 'goal_pose', start, goal, settings,
                               self._world,
                               orientation=goal_orientation_or_none(msg.pose.orientation),
                               stamp=stamp_text(msg.header.stamp))
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            self._reject('goal_pose', exc, msg)
            return
        with self._world_lock:
            self._world_state.goal_requested(request.number, goal, request.orientation)
            self._submit(request)

    def _on_start(self, msg: PoseStamped, source: str = 'start_pose') -> None:
        try:
            # RViz's 2D Pose Estimate sends z = 0: lifted above the ground like a goal.
            start = self._checked(source, msg, self._settings, lift=source == 'initialpose')
        except Exception as exc:  # noqa: BLE001 - refuse; a callback must never raise
            if self._live.should_report(source, code_of(exc, INTERNAL_ERROR),
                                        time.monotonic()):
                self._reject(source, exc, msg)
            return
        self._start = start
        self._world_topics.start_changed(start)
        text = f'start set to {_fmt(start)} ({source}); it applies from the next goal'
        # A stream (start_pose, ~/odom at the vehicle's rate) logs its first start only.
        if self._live.started(start, source, time.monotonic()):
            self._log().info(text)
        else:
            self._log().debug(text)

    def _on_odom(self, msg: Odometry) -> None:
        """Take the live start from the vehicle's odometry, checked as a start_pose."""
        self._on_start(odometry_to_pose_stamped(msg), source='odom')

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
            start = (self._checked_start(settings) if not request.start.header.frame_id else
                     self._checked('get_plan.start', request.start, settings, lift=False))
            self._live.check('get_plan', start, time.monotonic(),
                             settings.planner.start_timeout)
            goal = (requests.check_point('goal', settings.scenario.goal, settings.scenario)
                    if not request.goal.header.frame_id else
                    self._checked('get_plan.goal', request.goal, settings, lift=True))
            requests.check_distinct('get_plan.goal', start, goal)
            answer = Future()
            job = _Request(next(self._ids), 'get_plan', start, goal, settings, self._world,
                           answer=answer,
                           orientation=goal_orientation_or_none(request.goal.pose.orientation),
                           stamp=stamp_text(request.goal.header.stamp))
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
                             position=position, request_stamp=stamp_text(msg.header.stamp))

    # ---- hand-off to the workers --------------------------------------------------------
    def _goal_received(self, msg: PoseStamped, info: dict) -> None:
        """Count the goals DDS dropped before this one (``dropped``), then take it."""
        self._dropped.received(info.get('publication_sequence_number'),
                               self._goal_sub.get_publisher_count())
        self._on_goal(msg)
        self._report_dropped()

    def _report_dropped(self, force: bool = False) -> None:
        text = self._dropped.report(time.monotonic(), force)
        if text:
            self._log().warn(text)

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
        decision = world_state.Decision()
        with self._world_lock:
            world_reason = None
            changed = self._world != request.world
            if changed:
                world_reason = requests.recheck(self._settings.scenario, result.path,
                                                request.frame_id)
            verdict = requests.classify(result.stopped, worker.superseded(), result.feasible,
                                        result.reason, world_reason)
            values['world'] = self._world     # the world it was judged (and published) in
            if verdict.state == PREEMPTED and request.source == 'get_plan':
                verdict = requests.Verdict(
                    PREEMPTED, f'stopped after planner.get_plan_timeout='
                    f'{self._queries.patience:g} s of planning while other get_plan requests '
                    'waited')
            if verdict.publish:
                # Timed under the current limits (a few ms; the verdict stands meanwhile).
                path, trajectory = self._timed_messages(request, result,
                                                        self._settings.scenario)
                if request.is_goal:
                    self._path_pub.publish(path)
                    self._trajectory.publish(trajectory, request.start, result.waypoints,
                                             request.goal, result.path, request.orientation)
                    self._world_state.path_published(request.number, result.path,
                                                     request.frame_id)
            if changed and request.is_goal and verdict.state != PREEMPTED:
                # The world changed while it ran: it was not restarted, and is judged (and
                # published, if feasible) in the world of now; re-planned from it if not.
                decision = self._world_state.plan_ended(
                    request.number, verdict.publish, world_reason or '',
                    self._settings.planner.replan_on_change)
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
        if decision.replan:
            reason = '; '.join(r for r in (reason, 're-planning from the current world') if r)
        self._finish(request, verdict.state, reason, code=code, **values)
        if verdict.state == FAILED and request.is_goal:
            self._recheck_latched(f'request {request.number} failed')
        if decision.replan:
            with self._world_lock:
                # Unless a newer goal came meanwhile: it wins.
                if self._world_state.last_request == request.number:
                    self._replan(decision, self._settings)

    def _timed_messages(self, request: _Request, result, scenario) -> tuple:
        """Return the stamped Path and the trajectory of a result (not published)."""
        return self._trajectory.messages(scenario, request.start, result.waypoints,
                                         request.goal, result.path, request.frame_id,
                                         self.get_clock().now().to_msg(), request.orientation)

    def _abandon(self, request: _Request) -> None:
        self._log().info(f'request {request.number} abandoned: shutting down')

    def _finish(self, request: _Request, state: str, reason: str, code: str = '',
                **values) -> None:
        summary = ', '.join(f'{k}={_fmt(v)}' for k, v in values.items()
                            if k in ('iteration', 'best_cost', 'length', 'seconds'))
        text = (f'request {request.number} {state}' + (f': {reason}' if reason else '')
                + (f' ({summary})' if summary else ''))
        # rclpy fixes a logging call site's severity at its first call: one site per level.
        if state in (SUCCEEDED, PREEMPTED):    # a pre-empted goal is the normal case
            self._log().info(text)
        else:
            self._log().warn(text)
        if request.is_goal:
            self._report_dropped(force=True)
            values.setdefault('goals_dropped', self._dropped.total)
        self._health.finished(request.source, state, reason)
        self._publish_status(state, reason, request, code=code, **values)
        self._world_state.finished(request.number)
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
                'length': float('nan'), 'feasible': False, 'seconds': 0.0,
                # The ground in force: '12 hills', or a raster's file, size, cells and hash.
                'terrain': self._settings.scenario.terrain.describe()}
        if request is not None:
            base.update(start=request.start, goal=request.goal, request_stamp=request.stamp)
        base.update(values)
        # Echoed text is cut (requests.clip): a goal's frame_id is the caller's, of any size.
        for key, value in base.items():
            if isinstance(value, str):
                base[key] = requests.clip(value, requests.ECHO_LIMIT if key == 'frame_id'
                                          else requests.TEXT_LIMIT)
        try:
            msg = status_msg(state, requests.clip(reason, requests.TEXT_LIMIT),
                             name=self.get_name(), **base)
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
        return _ClippedLogger(self.get_logger() if self.context.ok() else self._console)

    def shutdown(self) -> None:
        """Stop the plans in progress, join the workers and answer waiting service calls."""
        # Every thread is told first, so that a plan in progress stops at its next check
        # whatever the others are doing; then they are joined.
        unfinished = self._worker.request_stop() + self._queries.request_stop()
        set_ups = self._params.request_stop()
        self._world_topics.stop(WORKER_JOIN_SECONDS)
        for worker in (self._worker, self._queries, self._params):
            worker.join(WORKER_JOIN_SECONDS)
        self._params.abandon(set_ups)              # refused: the node is shutting down
        for worker in (self._worker, self._queries, self._params):
            if worker.is_alive():
                self._log().error('planning worker did not stop')
        for request in unfinished:
            self._answer(request, None)
        # No more input: a pose now could only be refused, and a stream of them would keep
        # the executor's drain (main) from ever falling quiet. Services stay, to answer.
        for subscription in list(self.subscriptions):
            self.destroy_subscription(subscription)

    def interrupt(self) -> None:
        """
        Tell the plans in progress to stop now; from any thread (a signal's first step).

        ``shutdown`` does the rest; nothing is answered or joined here.
        """
        self._worker.interrupt()
        self._queries.interrupt()


class _ClippedLogger:
    """
    A node logger whose lines are cut to ``requests.TEXT_LIMIT`` characters.

    One method per level: rclpy ties a call site to one severity.
    """

    def __init__(self, logger):
        self._logger = logger

    def debug(self, text: str) -> None:
        self._logger.debug(requests.clip(text, requests.TEXT_LIMIT))

    def info(self, text: str) -> None:
        self._logger.info(requests.clip(text, requests.TEXT_LIMIT))

    def warn(self, text: str) -> None:
        self._logger.warn(requests.clip(text, requests.TEXT_LIMIT))

    def error(self, text: str) -> None:
        self._logger.error(requests.clip(text, requests.TEXT_LIMIT))

    def fatal(self, text: str) -> None:
        self._logger.fatal(requests.clip(text, requests.TEXT_LIMIT))


def main(args=None) -> int:
    """Run the node until Ctrl-C, SIGTERM or SIGHUP (exit 0); exit 1 on invalid parameters."""
    logger = rclpy.logging.get_logger(contract.NODE_NAME)
    # rclpy's own SIGINT/SIGTERM handler shuts the context down at once, from under the
    # executor and the worker: it raced the executor's wait set (RCLError, exit 1) and the
    # worker's last log lines ("Failed to publish log message to rosout") in about one
    # busy run in thirty. So the signal only asks to stop; main then stops the worker,
    # destroys the node and shuts rclpy down, in that order. A process started as the
    # node holds its signals from before the imports to its exit (lifetime.py); main()
    # called in another process (a test) installs its own handlers and restores them.
    stop = lifetime.held()
    previous = {}
    if stop is None:
        stop = threading.Event()
        previous = {s: signal.signal(s, lambda *_: stop.set()) for s in STOP_SIGNALS}
    watch = None
    try:
        refusal = lifetime.check_params_files(sys.argv if args is None else args)
        if refusal:
            logger.fatal(f'cannot start: {refusal}')
            return 1
        if stop.is_set():
            return 0                 # stopped before it started: nothing to shut down
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - rcl reports bad --ros-args as RCLError
            logger.fatal(f'cannot start: {exc}')
            return 2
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
            # Serve the backlog, then linger: the waiting ~/get_plan and set requests
            # resume and are answered, requests still in DDS are taken and refused ('the
            # node is shutting down'), and the answers have time to leave (rclpy cannot
            # say when a client has one).
            if node.context.ok():
                lifetime.drain(lambda t: executor.spin_once(timeout_sec=t),
                               DRAIN_GAP_SECONDS, DRAIN_LINGER_SECONDS, DRAIN_SECONDS)
            executor.shutdown()
            node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if watch is not None:
            watch.close()
        rclpy.try_shutdown()
        if previous:
            for s, handler in previous.items():
                signal.signal(s, handler)
        else:
            lifetime.release()       # the process ends now: a late signal changes nothing
    return 0


if __name__ == '__main__':
    sys.exit(main())
