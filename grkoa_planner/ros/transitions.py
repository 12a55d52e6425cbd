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
What each lifecycle transition does to the node's parts (the states are ``lifecycle``).

``Transitions`` is a base of ``node.PlannerNode``: rclpy calls its ``on_configure``,
``on_activate``, ``on_deactivate``, ``on_cleanup``, ``on_shutdown`` and ``on_error``, and
``_autostart`` runs the first two at start-up. Each runs one step (``_transition``):
SUCCESS; FAILURE on bad parameters (the reason logged, or at start-up kept in ``_failure``
for ``_autostart`` to raise: ``main`` says it and exits 1); ERROR on anything else.

- configure: read the parameters and load the world (``startup.load_world``), number the
  world, reset what is latched (``world_state``) and the live start, then make the ROS
  interfaces (the node's ``_create_interfaces``) and report a blocked start or goal.
- activate: goals and queries are taken; logs ``ready:`` (``startup.report_startup``).
- deactivate: the plans in progress stop; the node waits for them to be idle.
- cleanup: the latched path is withdrawn, the threads stopped (the node's
  ``_stop_threads``), the interfaces destroyed and the settings released.
- shutdown and error: the steps down from where the node is to unconfigured.

The state they change is the node's (``__init__`` makes it): ``world``, ``world_lock``,
``world_state``, ``active``, ``start``, ``scenario_given``, ``live``, ``health`` and the
parameter handler's ``settings``.
"""

from rclpy.exceptions import ParameterException

from .lifecycle import (
    ACTIVE,
    current_state,
    ERROR,
    FAILURE,
    INACTIVE,
    not_active_reason,
    SUCCESS,
    UNCONFIGURED,
)
from .live_start import LiveStart
from .startup import load_world, report_startup
from .world_state import WorldState
from ..errors import code_of, INTERNAL_ERROR, INVALID_PARAMETER

WORKER_JOIN_SECONDS = 5.0
CLEANED_UP = (
    'the node was cleaned up (lifecycle cleanup): it no longer checks the path against the world'
)


class Transitions:
    """The lifecycle transitions' steps, on the node's parts (a base of PlannerNode)."""

    def _autostart(self) -> None:
        """Configure and activate at once; raise why if the world is bad (exit 1)."""
        self._autostarting = True
        try:
            if self.trigger_configure() != SUCCESS or self.trigger_activate() != SUCCESS:
                self._params.request_stop()
                raise self._failure or RuntimeError('the node could not be started')
        finally:
            self._autostarting = False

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
