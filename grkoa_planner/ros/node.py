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

A managed node (``rclpy.lifecycle``; the states and ``autostart`` are ``lifecycle``, what
each transition does is ``transitions``). What is made once, for the node's life
(``__init__``): the parameters (``startup.declare_parameters``), their transaction
(``parameter_handler``, ``parameter_service``), the lifecycle services, the world's number
and lock, the live start and the health. What a configure loads (``startup.load_world``):
the settings, the start of the next plan and what is latched in the world
(``world_state``); then the ROS interfaces (``_create_interfaces``, torn down by
``_destroy_interfaces`` at cleanup): ``~/status`` (``status``), ``~/markers`` and
``/diagnostics`` (``world_topics``), ``planned_path``, ``~/trajectory``, ``~/cost`` and the
two planning threads (``plans``), the pose subscriptions and ``~/get_plan`` (``inputs``),
the ``~/plan_path`` action when grkoa_interfaces is built (``plan_action``). ``active``
lets goals and queries in. The checks and verdicts are ``requests``, the planning is
``planner.plan``, the messages are ``grkoa_msgs_py``; ``main`` is ``spin.run``.

Threads. One SingleThreadedExecutor runs every callback: the pose subscriptions, the
parameter and lifecycle services and ``~/get_plan``. Goals and queries are planned on two
worker threads (``plans``). A parameter set request is validated, and a new world's costly
set-up (the terrain curvature bound) computed, on a third thread (``grkoa_planner_setup``)
while its coroutine waits; the executor then applies the prepared change in one step
(``_apply_settings``), so it is never blocked by a world's set-up. A stop signal reaches
the planning threads at once (``interrupt``, from ``spin``'s signal watch); the main thread
then calls ``shutdown``, from whatever lifecycle state the node is in.

The world. Every accepted change of the world's parameters (``scenario.WORLD_NAMES``,
derived from the scenario's parameter table) is a new world, numbered (``world``), and so
is every configure after the first. What is latched and what a change does to it is
``world_state.WorldState``; ``world_lock`` makes a plan's "check against the current
world, then publish" one step against a change or a deactivation.
"""

import itertools
import os
import sys
import threading
import time
from typing import Tuple

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import REJECTED
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.lifecycle import LifecycleNode

from . import lifetime, plan_action, spin
from .dropped import DroppedGoals
from .health import Health
from .inputs import Inputs
from .lifecycle import guard_change_state
from .live_start import LiveStart
from .parameter_handler import ParameterHandler
from .parameter_service import (
    expand_world_request,
    normalise_empty_arrays,
    TransactionalParameterService,
)
from .parameters import default_values, HILLS, SCENARIO_NAMES, Settings, THREATS
from .plans import Plans
from .startup import declare_parameters
from .status import ClippedLogger, StatusTopic
from .transitions import Transitions, WORKER_JOIN_SECONDS
from .world_state import WorldState
from .world_topics import WorldTopics
from ..errors import INVALID_PARAMETER
from ..world.scenario import DYNAMICS_NAMES, WORLD_NAMES


class PlannerNode(Transitions, LifecycleNode):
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

    def world_snapshot(self) -> Tuple[Settings, int]:
        """
        Return the applied settings and the number of their world, read together.

        A request must carry both from one moment: with settings of one world and the
        number of the next, its plan would be judged in a world it was not planned in.
        """
        with self.world_lock:  # held while the handler swaps settings and counts the world
            return self._params.settings, self.world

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
    return spin.run(PlannerNode, args)


if __name__ == '__main__':
    sys.exit(main())
