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
The timed output of a plan: the stamps of ``planned_path`` and ``~/trajectory``.

A published plan is timed under the current ``uav.max_speed`` and ``uav.max_acceleration``
(``grkoa_planner.path.timing``). Its ``planned_path`` poses carry ``header.stamp + t_i``, and
``~/trajectory`` (``trajectory_msgs/MultiDOFJointTrajectory``, latched like the path) the
same samples with velocities, accelerations and heading. The two always go together:

- a path put on ``planned_path`` puts its trajectory on ``~/trajectory``;
- a withdrawn path (the empty Path) withdraws the trajectory the same way: an empty
  trajectory (header and joint name, no points) replaces it;
- a change of the limits re-times the latched plan: the same positions, new stamps on a
  new ``planned_path`` and a new trajectory.

``TrajectoryTopic`` owns the publisher and what was latched; ``plans.Plans`` calls it under
the node's world lock, next to its ``planned_path`` publisher.
"""

from dataclasses import dataclass
import threading
from typing import Optional, Tuple

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import goal_orientation_or_none, path_to_msg
from grkoa_msgs_py.trajectory import trajectory_to_msg, yaw_of
from nav_msgs.msg import Path
import numpy as np
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..path.timing import time_waypoints, TimedPath


@dataclass(frozen=True, eq=False)
class _Latched:
    """What ``planned_path`` holds, enough to time it again."""

    control: np.ndarray  # (n + 2, 3): start, waypoints, goal
    path: np.ndarray  # (M, 3): the published points
    frame_id: str
    orientation: Optional[np.ndarray]


def timed_plan(scenario, start, waypoints, goal, path: np.ndarray, orientation=None) -> TimedPath:
    """Time a plan's spline under the scenario's limits; the samples are ``path``'s."""
    final = goal_orientation_or_none(orientation)
    timed = time_waypoints(
        start,
        waypoints,
        goal,
        scenario.max_speed,
        scenario.max_acceleration,
        samples=len(path),
        goal_yaw=None if final is None else yaw_of(final),
    )
    gap = float(np.max(np.abs(timed.position - path)))
    if not gap <= 1e-6 * max(1.0, float(np.max(np.abs(path)))):
        raise ValueError(f'the timed spline is {gap:.3g} away from the path it times')
    return timed


class TrajectoryTopic:
    """Publisher of ``~/trajectory``; builds the stamped Path that goes with it."""

    def __init__(self, node):
        self._node = node
        self._lock = threading.Lock()
        self._latched: Optional[_Latched] = None
        self._pub = node.create_publisher(
            MultiDOFJointTrajectory, contract.TRAJECTORY_TOPIC, contract.TRAJECTORY_QOS
        )

    @property
    def publisher(self):
        return self._pub

    def destroy(self) -> None:
        self._node.destroy_publisher(self._pub)

    def messages(
        self,
        scenario,
        start,
        waypoints,
        goal,
        path: np.ndarray,
        frame_id: str,
        stamp,
        orientation=None,
    ) -> Tuple[Path, MultiDOFJointTrajectory]:
        """Return the stamped Path and the trajectory of a plan (nothing is published)."""
        timed = timed_plan(scenario, start, waypoints, goal, path, orientation)
        msg = path_to_msg(path, frame_id, stamp, goal_orientation=orientation, times=timed.t)
        return msg, trajectory_to_msg(timed, frame_id, stamp)

    def publish(
        self,
        trajectory: MultiDOFJointTrajectory,
        start,
        waypoints,
        goal,
        path: np.ndarray,
        orientation=None,
    ) -> None:
        """Publish the trajectory of a path just put on planned_path; keep it to re-time."""
        control = np.vstack(
            [np.reshape(start, (1, 3)), np.reshape(waypoints, (-1, 3)), np.reshape(goal, (1, 3))]
        ).astype(float)
        with self._lock:
            self._latched = _Latched(
                control,
                np.array(path, dtype=float),
                trajectory.header.frame_id,
                None if orientation is None else np.array(orientation),
            )
        self._pub.publish(trajectory)

    def withdraw(self, frame_id: str, stamp) -> None:
        """Replace the latched trajectory by the empty one (planned_path was emptied)."""
        with self._lock:
            self._latched = None
        self._pub.publish(trajectory_to_msg(None, frame_id, stamp))

    def retime(self, scenario, stamp) -> Optional[Path]:
        """
        Time the latched plan again under the scenario's limits; publish its trajectory.

        Return the newly stamped Path for planned_path (None when nothing is latched).
        """
        with self._lock:
            latched = self._latched
        if latched is None:
            return None
        c = latched.control
        path, trajectory = self.messages(
            scenario,
            c[0],
            c[1:-1],
            c[-1],
            latched.path,
            latched.frame_id,
            stamp,
            latched.orientation,
        )
        self._pub.publish(trajectory)
        return path
