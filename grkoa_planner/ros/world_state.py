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
What is on planned_path, the last goal, and what a world change does to them: one owner.

``WorldState`` holds the latched path (stored here only), the last goal and the goal plan
in progress, in named states, as the re-planning state machines of EGO-Planner and
Fast-Planner do (Zhou et al., "EGO-Planner", RA-L 2021; "Robust and efficient quadrotor
trajectory generation for fast autonomous flight", RA-L 2019):

============  ===========================================================================
state         meaning
============  ===========================================================================
ready         nothing latched, no goal plan running (no goal yet, or it found no path)
planning      a plan for a new goal is running
replanning    a plan for the last goal is running again, after a world change
latched       planned_path holds a path, feasible in the current world
withdrawn     the latched path was withdrawn by a world change, and nothing re-plans it
============  ===========================================================================

The node reports what happens (``goal_requested``, ``path_published``, ``finished``) and
asks what to do on a world change (``recheck``, then ``decide``) and when a goal plan ends
in a world that changed while it ran (``plan_ended``). ``planner.replan_on_change`` decides:

- whatever the mode, a latched path that is no longer feasible is withdrawn at once;
- a running plan is never restarted by a world change: it finishes, is re-checked against
  the world current at that moment, is published if still feasible, and the last goal is
  re-planned from the new world if it is not (modes ``if_blocked`` and ``always``);
- ``if_blocked`` (default): with no plan running, the last goal is re-planned when its path
  was withdrawn or it has none;
- ``always``: the last goal is re-planned after every world change (once the running plan,
  if any, has ended);
- ``never``: never re-planned.

No ROS here; thread-safe (the executor and the worker thread both report).
"""

from dataclasses import dataclass
import threading
from typing import Optional

import numpy as np

from .requests import recheck
from ..settings import REPLAN_MODES
from ..world.scenario import Scenario

IF_BLOCKED, ALWAYS, NEVER = REPLAN_MODES

READY = 'ready'
PLANNING = 'planning'
REPLANNING = 'replanning'
LATCHED = 'latched'
WITHDRAWN = 'withdrawn'
STATES = (READY, PLANNING, REPLANNING, LATCHED, WITHDRAWN)


@dataclass(frozen=True)
class Decision:
    """What to do now: withdraw the latched path, plan the last goal again."""

    withdraw: bool = False  # publish an empty path now: the latched one is infeasible
    replan: bool = False  # plan the last goal again from the current start
    reason: str = ''  # why, for ~/status and the log ('path crosses threat 4')
    goal: Optional[np.ndarray] = None  # the goal to plan to (when replan)
    orientation: Optional[np.ndarray] = None  # its x, y, z, w (None: the identity)


class WorldState:
    """The latched path, the last goal and the plan in progress; see the module text."""

    def __init__(self):
        self._lock = threading.Lock()
        self._state = READY
        self._goal: Optional[np.ndarray] = None
        self._orientation: Optional[np.ndarray] = None
        self._path: Optional[np.ndarray] = None  # the latched path (M, 3), if any
        self._frame = ''  # ... and its frame
        self._running: Optional[int] = None  # number of the goal plan in progress
        self._last = 0  # number of the last goal request
        self._served = False  # the last goal has a latched path
        self._withdrawn = False  # a world change withdrew the path

    # ---- what the node reads ------------------------------------------------------------
    @property
    def state(self) -> str:
        with self._lock:
            return self._state

    @property
    def path(self) -> Optional[np.ndarray]:
        """Return the latched path, a read-only (M, 3) array; None when nothing is latched."""
        with self._lock:
            return self._path

    @property
    def frame(self) -> str:
        with self._lock:
            return self._frame

    @property
    def goal(self) -> Optional[np.ndarray]:
        with self._lock:
            return self._goal

    @property
    def last_request(self) -> int:
        """Return the number of the last goal or re-plan request (0: none yet)."""
        with self._lock:
            return self._last

    # ---- what the node reports ----------------------------------------------------------
    def goal_requested(self, number: int, goal, orientation=None, replan: bool = False) -> None:
        """Request ``number`` plans to ``goal``: a new goal, or (``replan``) the last one."""
        with self._lock:
            self._goal = np.array(goal, dtype=float)
            self._orientation = None if orientation is None else np.array(orientation)
            self._running = self._last = number
            self._served = False
            self._state = REPLANNING if replan else PLANNING

    def path_published(self, number: int, path, frame_id: str = '') -> None:
        """Request ``number`` put ``path`` (M, 3) in ``frame_id`` on planned_path."""
        p = np.array(path, dtype=float)
        p.setflags(write=False)
        with self._lock:
            self._path, self._frame = p, frame_id
            self._served = number == self._running or self._served
            self._withdrawn = False
            if self._running is None:
                self._state = LATCHED

    def canceled(self, number: int) -> None:
        """
        Request ``number`` was cancelled by its sender: if it is the last goal, forget it.

        A world change then re-plans nothing (a latched path, from an earlier goal, stays
        and is still re-checked).
        """
        with self._lock:
            if self._last == number:
                self._goal = self._orientation = None
                self._served = False

    def finished(self, number: int) -> None:
        """Request ``number`` ended, whatever its outcome."""
        with self._lock:
            if self._running != number:
                return
            self._running = None
            self._state = (
                LATCHED if self._path is not None else WITHDRAWN if self._withdrawn else READY
            )

    # ---- what the node asks -------------------------------------------------------------
    def recheck(self, scenario: Scenario) -> str:
        """
        Re-check the latched path against ``scenario``; forget it and say why if it fails.

        Returns '' when nothing is latched or the path is still feasible. Fails closed: a
        check that raises counts as a failure. (The node then publishes the empty path.)
        """
        with self._lock:
            path, frame = self._path, self._frame
        if path is None:
            return ''
        reason = recheck(scenario, path, frame)
        if reason:
            with self._lock:
                if self._path is path:
                    self._path = None
                    self._served = False
                    self._withdrawn = True
                    if self._running is None:
                        self._state = WITHDRAWN
        return reason

    def decide(self, mode: str, withdrawn: str = '') -> Decision:
        """
        Say what to do after a world change; ``withdrawn``: why the path was withdrawn.

        A running plan is left alone: ``plan_ended`` decides when it ends.
        """
        with self._lock:
            goal, running, served = self._goal, self._running, self._served
            orientation = self._orientation
        if goal is None or mode == NEVER or running is not None:
            return Decision(withdraw=bool(withdrawn), reason=withdrawn)
        if mode == ALWAYS:
            why = withdrawn or 'the world changed'
        elif withdrawn:
            why = withdrawn
        elif not served:
            why = 'the last goal had no feasible path'
        else:
            return Decision()
        return Decision(bool(withdrawn), True, why, goal, orientation)

    def plan_ended(self, number: int, published: bool, world_reason: str, mode: str) -> Decision:
        """
        Say what to do after goal plan ``number`` ended in a world that changed as it ran.

        ``published``: it was feasible in the current world and is latched now;
        ``world_reason``: why it is not feasible in the current world ('' if it is, or if
        it failed in its own world).
        """
        with self._lock:
            goal, orientation = self._goal, self._orientation
            current = self._running == number
        if goal is None or mode == NEVER or not current:
            return Decision()
        if published:
            if mode != ALWAYS:
                return Decision()
            why = 'the world changed while the last goal was planned'
        else:
            why = world_reason or (
                'the world changed while the last goal was planned, and it had no feasible path'
            )
        return Decision(False, True, why, goal, orientation)
