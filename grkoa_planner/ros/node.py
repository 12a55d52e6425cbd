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
The ROS 2 node ``grkoa_planner``: wiring only.

A managed node (``rclpy.lifecycle``; the states, the transitions and ``autostart`` are
``lifecycle``). What is made once, for the node's life (``__init__``): the parameters
(``startup.declare_parameters``), their transaction (``parameter_handler``,
``parameter_service``), the lifecycle services, the world's number and lock, the live
start and the health. What a configure loads (``startup.load_world``): the settings, the
start of the next plan and what is latched in the world (``world_state``); then the ROS
interfaces (``_create_interfaces``, torn down by ``_destroy_interfaces`` at cleanup):
``~/status`` (``status``), ``~/markers`` and ``/diagnostics`` (``world_topics``),
``planned_path``, ``~/trajectory``, ``~/cost`` and the two planning threads (``plans``),
the pose subscriptions and ``~/get_plan`` (``inputs``), the ``~/plan_path`` action when
grkoa_interfaces is built (``plan_action``). ``active`` lets goals and queries in. The
checks and verdicts are ``requests``, the planning is ``planner.plan``, the messages are
``grkoa_msgs_py``.

Threads. One SingleThreadedExecutor runs every callback: the pose subscriptions, the
parameter and lifecycle services and ``~/get_plan``. Goals and queries are planned on two
worker threads (``plans``). A parameter set request is validated, and a new world's costly
set-up (the terrain curvature bound) computed, on a third thread (``grkoa_planner_setup``)
while its coroutine waits; the executor then applies the prepared change in one step
(``_apply_settings``), so it is never blocked by a world's set-up. SIGINT and SIGTERM
reach the planning threads at once through ``signal_watch.SignalWatch``; the main thread
then shuts the node down in order, from whatever lifecycle state it is in.

The world. Every accepted change of the world's parameters (``scenario.WORLD_NAMES``,
derived from the scenario's parameter table) is a new world, numbered (``world``), and so
is every configure after the first. What is latched and what a change does to it is
``world_state.WorldState``; ``world_lock`` makes a plan's "check against the current
world, then publish" one step against a change or a deactivation.
"""

import itertools
import os
import signal
import sys
import threading
import time

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import REJECTED
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.exceptions import ParameterException, ParameterNotDeclaredException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode
from rclpy.signals import SignalHandlerOptions

from . import lifetime, plan_action
from .dropped import DroppedGoals
from .health import Health
from .inputs import Inputs
from .lifecycle import (
    ACTIVE,
    current_state,
    ERROR,
    FAILURE,
    guard_change_state,
    INACTIVE,
    not_active_reason,
    SUCCESS,
    UNCONFIGURED,
)
from .live_start import LiveStart
from .parameter_handler import ParameterHandler
from .parameter_service import (
    expand_world_request,
    normalise_empty_arrays,
    TransactionalParameterService,
)
from .parameters import default_values, HILLS, SCENARIO_NAMES, Settings, THREATS
from .plans import Plans
from .signal_watch import SignalWatch
from .startup import declare_parameters, load_world, report_startup
from .status import ClippedLogger, StatusTopic
from .world_state import WorldState
from .world_topics import WorldTopics
from ..errors import code_of, INTERNAL_ERROR, INVALID_PARAMETER
from ..world.scenario import DYNAMICS_NAMES, WORLD_NAMES

WORKER_JOIN_SECONDS = 5.0
SPIN_PERIOD = 0.05  # seconds; the longest the executor waits without work (and
#                              the longest a SIGINT waits to be seen)
DRAIN_SECONDS = 2.0  # at shutdown, the longest the executor serves a backlog
DRAIN_GAP_SECONDS = 0.05  # ... which is over when nothing comes for this long
DRAIN_LINGER_SECONDS = 0.25  # ... then the answers get this long to leave
STOP_SIGNALS = lifetime.STOP_SIGNALS
CLEANED_UP = (
    'the node was cleaned up (lifecycle cleanup): it no longer checks the path against the world'
)


class PlannerNode(LifecycleNode):
    """Plans start -> goal paths on request and publishes them (see the README)."""

    def __init__(self, **kwargs):
        # The parameter services are the node's own: a set request is one transaction
        # (see parameter_service.py for why).
        super().__init__(contract.NODE_NAME, start_parameter_services=False, **kwargs)
        # Not a sublogger registered with rosout: it prints only.
        self._console = rclpy.logging.get_logger(f'{self.get_logger().name}.shutdown')
        # ---- (a) made once, for the node's life ----------------------------------------
        # Where a relative terrain.grid.file is looked for: the parameters files' folders.
        self._base_dirs = tuple(
            os.path.dirname(os.path.abspath(f)) for f in lifetime.params_files(sys.argv)
        )
        self._declared = declare_parameters(self)  # ValueError when invalid
        self.scenario_given = False
        self.start = None  # the start of the next plan (from configure on)
        self.ids = itertools.count(1)
        # The world: bumped on every accepted change of WORLD_NAMES and every configure
        # after the first.
        # The lock makes "check against the current world, then publish" one step against
        # a parameter change or a deactivation.
        self.world = 0
        self._configured_before = False
        self.world_lock = threading.RLock()
        self.active = False  # goals and queries are planned (lifecycle: active)
        # What planned_path holds, the last goal and the re-planning decisions.
        self.world_state = WorldState()
        self.live = LiveStart()
        self.health = Health(False, self._start_age, self._not_active)
        self.dropped = DroppedGoals()
        self._answer_ready = self.create_guard_condition(lambda: None)
        normalise = normalise_empty_arrays(HILLS + THREATS)
        # The parameter transaction: validated, and a new world set up, on a thread of its
        # own; applied here (_apply_settings) in one step. No settings until configured.
        self._params = ParameterHandler(
            self,
            self._declared.names,
            None,
            self._apply_settings,
            normalise,
            self.wake,
            self.world_lock,
            self._base_dirs,
        )
        defaults = default_values()
        self._parameter_services = TransactionalParameterService(
            self,
            lambda ps: expand_world_request(ps, HILLS, THREATS, SCENARIO_NAMES, defaults),
            on_refused=lambda names, reason: self._report_refusal(
                names, reason, INVALID_PARAMETER, names
            ),
            prepare=self._params.prepare,
        )
        self.add_pre_set_parameters_callback(self._params.pre_set)  # normalise, box
        self.add_on_set_parameters_callback(self._params.on_set)
        self.add_post_set_parameters_callback(self._params.post_set)
        guard_change_state(self, lambda text: self.log().warn(text))
        self._has_interfaces = False
        self._failure = None  # why the last transition failed (an exception)
        self._autostarting = False
        # ---- (b) the lifecycle ---------------------------------------------------------
        if self._declared.autostart:
            self._autostart()
        else:
            self.log().info(
                'unconfigured (autostart is false): waiting to be configured '
                'and activated through ~/change_state'
            )

    def _autostart(self) -> None:
        """Configure and activate at once; raise why if the world is bad (exit 1)."""
        self._autostarting = True
        try:
            if self.trigger_configure() != SUCCESS or self.trigger_activate() != SUCCESS:
                self._params.request_stop()
                raise self._failure or RuntimeError('the node could not be started')
        finally:
            self._autostarting = False

    def _create_interfaces(self) -> None:
        """Create the publishers, subscriptions, service, timer and planning threads."""
        self._world_topics = WorldTopics(self, self.settings.scenario, self.health)
        self._status = StatusTopic(self, self._world_topics, lambda: self._plans.stopping)
        self._plans = Plans(self, self._status, self._world_topics)
        self._inputs = Inputs(self, self._status, self._plans, self._world_topics)
        # None without grkoa_interfaces (logged once at INFO): no ~/plan_path then.
        self._plan_path = plan_action.create(
            self,
            self._inputs.plan_path_request,
            self._inputs.submit_goal,
            lambda exc, goal: self._inputs.reject('plan_path', exc, goal.goal),
        )
        self._world_topics.world_changed(self.settings.scenario, self.start)
        self._has_interfaces = True

    def _destroy_interfaces(self) -> None:
        """Destroy what ``_create_interfaces`` made (``_stop_threads`` stopped the threads)."""
        if not self._has_interfaces:
            return
        self._has_interfaces = False
        if self._plan_path is not None:
            self._plan_path.destroy()
        self._inputs.destroy()
        self._plans.destroy()
        self._status.destroy()
        self._world_topics.destroy()

    # ---- the lifecycle's transitions (see lifecycle.py) -----------------------------------
    def on_configure(self, state):
        """Read and check the parameters, load the world, make the interfaces."""
        return self._transition('configure', self._configure, UNCONFIGURED)

    def on_activate(self, state):
        """Take goals and queries."""
        return self._transition('activate', self._activate, INACTIVE)

    def on_deactivate(self, state):
        """Stop the plans in progress and refuse goals and queries."""
        return self._transition('deactivate', self._deactivate, ACTIVE)

    def on_cleanup(self, state):
        """Withdraw the latched path, release the world and the interfaces."""
        return self._transition('cleanup', self._cleanup, INACTIVE)

    def on_shutdown(self, state):
        """Go down from ``state`` to nothing; the process stays until a signal."""
        return self._transition('shutdown', lambda: self._shut_down(state.label), state.label)

    def on_error(self, state):
        """Release what a failed transition left, as far as possible: unconfigured."""
        try:
            self._shut_down(state.label)
        except Exception as exc:  # noqa: BLE001 - FAILURE: rcl finalizes the node
            self.log().error(
                f'could not recover from the failed transition: '
                f'{type(exc).__name__}: {exc}; the node is finalized'
            )
            return FAILURE
        return SUCCESS

    def _transition(self, name: str, step, stays: str):
        """Run one transition's ``step``: SUCCESS, FAILURE on bad parameters, else ERROR."""
        try:
            step()
        except (ValueError, ParameterException, MemoryError) as exc:
            self._failure = exc
            if not self._autostarting:  # main says why, as it did before the lifecycle
                code = code_of(exc, INVALID_PARAMETER)
                self.log().error(f'{name} failed: [{code}] {exc}; the node stays {stays}')
            return FAILURE
        except Exception as exc:  # noqa: BLE001 - rclpy would swallow it without a word
            self._failure = exc
            self.log().error(f'{name} failed: [{INTERNAL_ERROR}] {type(exc).__name__}: {exc}')
            return ERROR
        return SUCCESS

    def _configure(self) -> None:
        self._params.quiet = True  # the node's own filling of the arrays
        try:
            loaded = load_world(self, self._declared, self._base_dirs)
        finally:
            self._params.quiet = False
        settings = loaded.settings
        with self.world_lock:
            if self._configured_before:  # a new world; the first one is world 0
                self.world += 1
            self._configured_before = True
            self.world_state = WorldState()
            self.start = settings.scenario.start  # the last start_pose, or `start`
            self.scenario_given = loaded.scenario_given
            self._params.settings = settings
        self.live = LiveStart()
        self.health.configured(loaded.scenario_given)
        self._create_interfaces()
        # A world that puts the start (or the default goal) inside a threat or under the
        # ground is still accepted, so that any node's dump starts an identical node.
        self._inputs.report_blocked(
            settings, 'at start-up' if self._autostarting else 'at configure'
        )
        if not self._autostarting:
            self.log().info(
                f'configured: {settings.scenario.terrain.describe()}, '
                f'{settings.scenario.n_threats} threats; inactive: goals are '
                'refused until the node is activated'
            )

    def _activate(self) -> None:
        with self.world_lock:
            self.active = True
        report_startup(self, self.settings, self.start, self.scenario_given)

    def _deactivate(self) -> None:
        with self.world_lock:
            self.active = False
        self._plans.cancel()
        if not self._plans.wait_idle(WORKER_JOIN_SECONDS):
            self.log().error('a plan did not stop on deactivation')
        self.log().info('deactivated: goals and get_plan are refused until the node is activated')

    def _cleanup(self) -> None:
        self._plans.withdraw(CLEANED_UP)
        self._stop_threads()
        self._destroy_interfaces()
        with self.world_lock:
            self._params.settings = None
            self.world_state = WorldState()
        self.log().info('cleaned up: unconfigured, the world released')

    def _shut_down(self, state: str) -> None:
        """Take the steps down from ``state`` (a primary state) to unconfigured."""
        if self.active:
            self._deactivate()
        if self._has_interfaces:
            self._cleanup()
        self.log().info(
            f'shut down from {state}: finalized; the node plans no more (end '
            'the process with SIGINT or SIGTERM)'
        )

    def _not_active(self):
        """Say why the node does not plan now (None when it is active)."""
        return None if self.active else not_active_reason(current_state(self))

    def _start_age(self):
        settings = self.settings
        if settings is None:
            return None, 0.0
        return self.live.age(self.start, time.monotonic()), settings.planner.start_timeout

    # ---- what the parts read ------------------------------------------------------------
    @property
    def settings(self) -> Settings:
        """Return the applied settings: one snapshot, owned by the parameter handler."""
        return self._params.settings

    def log(self):
        """
        Return the node's logger; once the context is shut down, a console-only one.

        A signal shuts the context down before the node hears of it; a log line sent to
        /rosout after that makes rcl complain on stderr, so the last lines go to the
        console only.
        """
        return ClippedLogger(self.get_logger() if self.context.ok() else self._console)

    def wake(self) -> None:
        """Wake the executor: an awaiting service coroutine resumes (from any thread)."""
        if self.context.ok():
            self._answer_ready.trigger()

    def report_dropped(self, force: bool = False) -> None:
        """Log the goals DDS dropped (at most once a second unless ``force``)."""
        text = self.dropped.report(time.monotonic(), force)
        if text:
            self.log().warn(text)

    # ---- parameters ---------------------------------------------------------------------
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
            reason, code, field = self._params.last_refusal or (
                result.reason,
                INVALID_PARAMETER,
                names,
            )
            self._report_refusal(names, result.reason, code, field)
        return result

    def _report_refusal(self, names: str, reason: str, code: str, field: str) -> None:
        self.log().warn(f'parameter change refused ({names}): {reason}')
        if self._has_interfaces:  # unconfigured: no ~/status, the log says it
            self._status.publish(
                REJECTED, f'parameters: {reason}', source='parameters', code=code, field=field
            )

    def _apply_settings(self, settings: Settings, names: frozenset) -> None:
        """Apply validated settings (the handler holds the world lock and swapped them)."""
        world = bool(names & WORLD_NAMES)
        with self.world_lock:
            if 'start' in names:
                self.start = settings.scenario.start
            withdrawn = ''
            if world:
                self.world += 1
                withdrawn = self._plans.recheck_latched(
                    f'parameters changed ({", ".join(sorted(names))})'
                )
            self.log().info(
                f'parameters set ({", ".join(sorted(names))}); they apply from the next plan'
            )
            if world:
                self._inputs.report_blocked(settings)
                self._plans.replan(
                    self.world_state.decide(settings.planner.replan_on_change, withdrawn), settings
                )
        self._plans.queries.patience = settings.planner.get_plan_timeout
        if names & DYNAMICS_NAMES:
            self._plans.retime_latched(settings)
        if names & SCENARIO_NAMES:
            self._world_topics.world_changed(settings.scenario, self.start)

    # ---- lifetime -----------------------------------------------------------------------
    def _stop_threads(self) -> list:
        """Stop the planning and markers threads; return the requests left unanswered."""
        # Every thread is told first, so that a plan in progress stops at its next check
        # whatever the others are doing; then they are joined.
        unfinished = [r for w in self._plans.workers for r in w.request_stop()]
        self._world_topics.stop(WORKER_JOIN_SECONDS)
        for worker in self._plans.workers:
            worker.join(WORKER_JOIN_SECONDS)
            if worker.is_alive():
                self.log().error('planning worker did not stop')
        for request in unfinished:
            self._plans.answer(request, None)
        return unfinished

    def shutdown(self) -> None:
        """Stop the plans in progress, join the workers and answer waiting service calls."""
        if self._has_interfaces:
            for worker in self._plans.workers:  # told before the set-up thread is joined
                worker.interrupt()
        set_ups = self._params.request_stop()
        if self._has_interfaces:
            self._stop_threads()
            if self._plan_path is not None:
                self._plan_path.shutdown()  # goals not ended: aborted, SHUTTING_DOWN
        self._params.join(WORKER_JOIN_SECONDS)
        self._params.abandon(set_ups)  # refused: the node is shutting down
        if self._params.is_alive():
            self.log().error('parameter set-up worker did not stop')
        # No more input: a pose now could only be refused, and a stream of them would keep
        # the executor's drain (main) from ever falling quiet. Services stay, to answer.
        for subscription in list(self.subscriptions):
            self.destroy_subscription(subscription)

    def interrupt(self) -> None:
        """
        Tell the plans in progress to stop now; from any thread (a signal's first step).

        ``shutdown`` does the rest; nothing is answered or joined here.
        """
        plans = getattr(self, '_plans', None) if self._has_interfaces else None
        for worker in plans.workers if plans is not None else ():
            worker.interrupt()

    def destroy_node(self) -> None:
        """Destroy the ROS interfaces, then the node."""
        self._destroy_interfaces()
        super().destroy_node()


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
            return 0  # stopped before it started: nothing to shut down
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
            watch = SignalWatch(
                STOP_SIGNALS,
                lambda _: (stop.set(), node.interrupt()),
                name='grkoa_planner_signals',
            )
        except ValueError:  # not the main thread (main() called by a test): no watch
            watch = None
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # A bounded wait: a Python signal handler runs only between waits, so the main
            # thread sees a stop within SPIN_PERIOD (the plans stopped already).
            while not stop.is_set() and node.context.ok():
                executor.spin_once(timeout_sec=SPIN_PERIOD)
        finally:
            node.shutdown()  # stops the plans in progress and joins the workers
            # Serve the backlog, then linger: the waiting ~/get_plan and set requests
            # resume and are answered, requests still in DDS are taken and refused ('the
            # node is shutting down'), and the answers have time to leave (rclpy cannot
            # say when a client has one).
            if node.context.ok():
                lifetime.drain(
                    lambda t: executor.spin_once(timeout_sec=t),
                    DRAIN_GAP_SECONDS,
                    DRAIN_LINGER_SECONDS,
                    DRAIN_SECONDS,
                )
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
            lifetime.release()  # the process ends now: a late signal changes nothing
    return 0


if __name__ == '__main__':
    sys.exit(main())
