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
The node's health on ``/diagnostics``: conditions that persist, not the last event.

``~/status`` reports every event (a refused goal is ``rejected``, WARN, once). The
diagnostic aggregator and rqt_robot_monitor show a level that stays until it is cleared,
so ``/diagnostics`` carries the node's *health* instead, from the conditions that last:

=======  =============================================================================
level    condition (the first that holds, most severe first)
=======  =============================================================================
ERROR    the last goal plan failed (no feasible path), until a later goal succeeds or
         the node is configured again
WARN     the node is not active (lifecycle): unconfigured, inactive or finalized
WARN     the start is the last ``~/odom`` position and older than planner.start_timeout
WARN     no scenario was given: the node plans on the built-in forest
OK       ready: it can plan
=======  =============================================================================

A refused, pre-empted or withdrawn request changes nothing here. No graph and no clock:
the node feeds it outcomes (the state names of ``grkoa_msgs_py.convert``) and a function
that tells the live start's age.
"""

import threading
from typing import Callable, Optional, Tuple

from grkoa_msgs_py.convert import FAILED, SUCCEEDED

OK, WARN, ERROR = 0, 1, 2
GOAL_SOURCES = frozenset({'goal_pose', 'plan_path', 'replan'})


class Health:
    """Persistent conditions of one node; thread-safe."""

    def __init__(
        self,
        scenario_given: bool,
        start_age: Optional[Callable[[], Tuple[Optional[float], float]]] = None,
        not_active: Optional[Callable[[], Optional[str]]] = None,
    ):
        self._lock = threading.Lock()
        self._scenario_given = bool(scenario_given)
        self._start_age = start_age  # () -> (age of the live start or None, timeout)
        self._not_active = not_active  # () -> why the node does not plan, or None
        self._failed: Optional[str] = None  # why the last goal failed

    def configured(self, scenario_given: bool) -> None:
        """Start afresh on a newly loaded world (a lifecycle configure)."""
        with self._lock:
            self._scenario_given = bool(scenario_given)
            self._failed = None

    def finished(self, source: str, state: str, reason: str) -> None:
        """Record a request's outcome; only goals' successes and failures count."""
        if source not in GOAL_SOURCES:
            return
        with self._lock:
            if state == SUCCEEDED:
                self._failed = None
            elif state == FAILED:
                self._failed = reason or 'no reason given'

    def report(self) -> Tuple[int, str]:
        """Return the health now: (level, sentence)."""
        with self._lock:
            failed = self._failed
        if failed is not None:
            return ERROR, f'the last goal failed: {failed}'
        idle = self._not_active() if self._not_active is not None else None
        if idle:
            return WARN, idle
        if self._start_age is not None:
            age, timeout = self._start_age()
            if age is not None and timeout > 0 and age > timeout:
                return WARN, (
                    f'the start from ~/odom is {age:.1f} s old (planner.start_timeout'
                    f'={timeout:g} s): goals are refused until odometry arrives'
                )
        if not self._scenario_given:
            return WARN, 'no scenario given: planning on the built-in complex forest'
        return OK, 'ready'
