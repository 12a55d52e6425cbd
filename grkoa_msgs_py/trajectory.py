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
Timed paths <-> messages: ``~/trajectory``, the stamps of ``planned_path``, odometry.

- ``trajectory_to_msg(timed, frame_id, stamp)``: a ``timing.TimedPath`` (times, positions,
  velocities, accelerations, heading) as a ``trajectory_msgs/MultiDOFJointTrajectory`` of
  one joint (``contract.TRAJECTORY_JOINT``). Per point: ``transforms[0]`` the position and
  the heading (a yaw-only rotation), ``velocities[0]`` the linear velocity and the yaw rate
  (``angular.z``), ``accelerations[0]`` the linear acceleration and the yaw acceleration,
  all in the path's frame (world-fixed, not the body's), and ``time_from_start``.
  ``header.stamp`` is the time of the first point. With ``timed`` None: the empty
  trajectory that withdraws one (header and joint name, no points).
- ``msg_to_trajectory``: back to arrays (tests, tools).
- ``stamp_after(stamp, seconds)``: a ``builtin_interfaces/Time`` plus seconds; the poses of
  ``planned_path`` carry ``stamp_after(header.stamp, t_i)``.
- ``yaw_of(quaternion)``, ``odometry_to_pose_stamped(Odometry)``, ``stamp_text(stamp)``
  (the exact 'sec.nanosec' text of ``request_stamp`` on ``~/status``).
"""

from typing import Dict, Optional

from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import PoseStamped, Transform, Twist
import numpy as np
from std_msgs.msg import Header
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from .contract import TRAJECTORY_JOINT
from .convert import quaternion_to_array, stamp_after  # noqa: F401 - re-exported

_NS = 1_000_000_000


def _split(seconds: float):
    ns = int(round(float(seconds) * _NS))
    return ns // _NS, ns % _NS


def duration(seconds: float) -> Duration:
    """Seconds (>= 0) as a builtin_interfaces/Duration."""
    sec, nanosec = _split(seconds)
    return Duration(sec=sec, nanosec=nanosec)


def yaw_of(q) -> float:
    """Yaw (rotation about z, radians) of a quaternion x, y, z, w (or a Quaternion)."""
    x, y, z, w = quaternion_to_array(q)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def trajectory_to_msg(
    timed, frame_id: str, stamp: Time, joint: str = TRAJECTORY_JOINT
) -> MultiDOFJointTrajectory:
    """Build the MultiDOFJointTrajectory of a TimedPath (None: the empty one)."""
    msg = MultiDOFJointTrajectory(
        header=Header(frame_id=frame_id, stamp=stamp), joint_names=[joint]
    )
    if timed is None:
        return msg
    half = 0.5 * np.asarray(timed.yaw, dtype=float)
    rows = zip(
        timed.position.tolist(),
        timed.velocity.tolist(),
        timed.acceleration.tolist(),
        np.sin(half).tolist(),
        np.cos(half).tolist(),
        timed.yaw_rate.tolist(),
        timed.yaw_acceleration.tolist(),
        timed.t.tolist(),
    )
    # Fields set in place: about a third faster than nested constructors, for 100s of points.
    for p, v, a, qz, qw, rate, yaw_acc, t in rows:
        point = MultiDOFJointTrajectoryPoint()
        transform = Transform()
        tr = transform.translation
        tr.x, tr.y, tr.z = p
        transform.rotation.z, transform.rotation.w = qz, qw  # the heading: yaw only
        velocity, acceleration = Twist(), Twist()
        lin = velocity.linear
        lin.x, lin.y, lin.z = v
        velocity.angular.z = rate
        lin = acceleration.linear
        lin.x, lin.y, lin.z = a
        acceleration.angular.z = yaw_acc
        point.transforms = [transform]
        point.velocities = [velocity]
        point.accelerations = [acceleration]
        point.time_from_start = duration(t)
        msg.points.append(point)
    return msg


def msg_to_trajectory(msg: MultiDOFJointTrajectory) -> Dict[str, np.ndarray]:
    """Return the arrays of a MultiDOFJointTrajectory: t, position, velocity, ..., yaw."""

    def vec(v):
        return [v.x, v.y, v.z]

    pts = msg.points
    return {
        't': np.array([p.time_from_start.sec + p.time_from_start.nanosec / _NS for p in pts]),
        'position': np.array([vec(p.transforms[0].translation) for p in pts]).reshape(-1, 3),
        'velocity': np.array([vec(p.velocities[0].linear) for p in pts]).reshape(-1, 3),
        'acceleration': np.array([vec(p.accelerations[0].linear) for p in pts]).reshape(-1, 3),
        'yaw': np.array([yaw_of(p.transforms[0].rotation) for p in pts]),
    }


def odometry_to_pose_stamped(msg) -> PoseStamped:
    """Return the PoseStamped of a nav_msgs/Odometry: its header and pose (no twist)."""
    return PoseStamped(header=msg.header, pose=msg.pose.pose)


def stamp_seconds(stamp: Optional[Time]) -> float:
    """Return a builtin_interfaces/Time as seconds (float)."""
    return 0.0 if stamp is None else stamp.sec + stamp.nanosec / _NS


def stamp_text(stamp: Optional[Time]) -> str:
    """Return a stamp as exact text, 'sec.nanosec' with 9 digits ('' for None)."""
    return '' if stamp is None else f'{stamp.sec}.{stamp.nanosec:09d}'
