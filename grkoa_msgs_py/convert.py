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
numpy <-> ROS messages: the one place where arrays become messages and back.

- ``pose_to_array(PoseStamped or PoseWithCovarianceStamped) -> (3,)`` and
  ``path_to_msg((M, 3), frame_id, stamp) -> Path`` / ``msg_to_path(Path) -> (M, 3)``. Every
  pose of a Path carries the Path's header, and is oriented along the direction of travel
  (yaw and pitch of its outgoing segment; the last pose keeps the direction of the segment
  that reaches it, or the goal's own orientation when one is given and is not the
  identity; roll is zero).
- ``initial_pose_to_pose_stamped``: RViz's "2D Pose Estimate" (PoseWithCovarianceStamped)
  as the PoseStamped a start pose is checked as.
- ``status_msg(state, reason, **values) -> DiagnosticStatus`` and ``parse_status`` back to a
  dict. Values travel as KeyValue strings: floats in ``repr`` form (exact round trip, 'nan'
  for "not known yet"), booleans as 'true'/'false', points as 'x y z'.
  ``diagnostics_array`` wraps one in the DiagnosticArray of ``/diagnostics``.

No optimiser, no planning: just message construction.
"""

from typing import Any, Dict, Optional, Union

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Quaternion
from nav_msgs.msg import Path
import numpy as np
from scipy.spatial.transform import Rotation
from std_msgs.msg import Header

# The states of ~/status (README, "The ROS contract"), and the diagnostic level of each.
PLANNING = 'planning'
SUCCEEDED = 'succeeded'
FAILED = 'failed'
PREEMPTED = 'preempted'
REJECTED = 'rejected'
WITHDRAWN = 'withdrawn'  # the latched path is no longer feasible: an empty path replaced it
BLOCKED = 'blocked'  # the world changed under the start (or the default goal)
STATE_LEVELS = {
    PLANNING: DiagnosticStatus.OK,
    SUCCEEDED: DiagnosticStatus.OK,
    PREEMPTED: DiagnosticStatus.OK,
    REJECTED: DiagnosticStatus.WARN,
    FAILED: DiagnosticStatus.ERROR,
    WITHDRAWN: DiagnosticStatus.WARN,
    BLOCKED: DiagnosticStatus.WARN,
}
# Keys whose values stay strings when parsed back, whatever they look like.
_TEXT_KEYS = frozenset(
    {
        'state',
        'reason',
        'source',
        'algorithm',
        'field',
        'frame_id',
        'code',
        'request_stamp',
        'terrain',
    }
)


def pose_to_array(msg: Union[PoseStamped, PoseWithCovarianceStamped]) -> np.ndarray:
    """
    Position of a PoseStamped as a (3,) float array (non-finite values kept as they are).

    A PoseWithCovarianceStamped (``/initialpose``) gives its pose's position the same way;
    the frame is in ``msg.header.frame_id`` for both.
    """
    pose = msg.pose.pose if isinstance(msg, PoseWithCovarianceStamped) else msg.pose
    p = pose.position
    return np.array([p.x, p.y, p.z], dtype=float)


def initial_pose_to_pose_stamped(msg: PoseWithCovarianceStamped) -> PoseStamped:
    """
    Return the PoseStamped of a PoseWithCovarianceStamped: same header and pose.

    The covariance is dropped: a start is a point. RViz's "2D Pose Estimate" publishes at
    z = 0 in the fixed frame, like its "2D Goal Pose".
    """
    return PoseStamped(header=msg.header, pose=msg.pose.pose)


QuaternionLike = Union[Quaternion, np.ndarray, tuple, list]
IDENTITY_TOLERANCE = 1e-9  # |angle| / 2 below which a rotation counts as the identity


def quaternion_to_array(q: QuaternionLike) -> np.ndarray:
    """Return a geometry_msgs/Quaternion, or 4 numbers x, y, z, w, as a (4,) array."""
    if isinstance(q, Quaternion):
        return np.array([q.x, q.y, q.z, q.w], dtype=float)
    a = np.asarray(q, dtype=float).reshape(-1)
    if a.size != 4:
        raise ValueError(f'orientation must have 4 numbers (x, y, z, w), not {a.size}')
    return a


def goal_orientation_or_none(q: Optional[QuaternionLike]) -> Optional[np.ndarray]:
    """
    Return the unit quaternion (x, y, z, w) a path should end with, or None.

    None when ``q`` is None, not finite, all zeros (an orientation never set) or the
    identity rotation (either sign of w): then the path keeps its direction of travel.
    """
    if q is None:
        return None
    a = quaternion_to_array(q)
    norm = float(np.linalg.norm(a)) if np.all(np.isfinite(a)) else 0.0
    if norm == 0.0:
        return None
    a = a / norm
    if np.linalg.norm(a[:3]) <= IDENTITY_TOLERANCE:
        return None
    return a


def direction_quaternions(path: np.ndarray) -> np.ndarray:
    """
    Orientation of each point of a polyline (M, 3) along its travel: (M, 4) as x, y, z, w.

    Point i faces along segment i -> i + 1; the last point keeps the previous direction.
    Zero-length segments (repeated points) take the direction of the nearest real segment
    before them (after them at the start); a path with no extent faces +x. The rotation is
    yaw about z then pitch about the new y (ROS convention: positive pitch points the nose
    down), so the body x axis points along the segment.
    """
    P = np.asarray(path, dtype=float).reshape(-1, 3)
    M = P.shape[0]
    q = np.zeros((M, 4))
    q[:, 3] = 1.0
    if M < 2:
        return q
    d = np.diff(P, axis=0)  # (M-1, 3) segment vectors
    seg = np.vstack([d, d[-1:]])  # (M, 3): the last keeps d[-1]
    moving = np.linalg.norm(seg, axis=1) > 0.0
    if not moving.any():
        return q
    # Forward-fill zero-length segments from the last moving one, back-fill the head.
    idx = np.where(moving, np.arange(M), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(moving))
    seg = seg[idx]
    yaw = np.arctan2(seg[:, 1], seg[:, 0])
    pitch = -np.arctan2(seg[:, 2], np.hypot(seg[:, 0], seg[:, 1]))
    # Intrinsic z then y: q = q_z(yaw) * q_y(pitch), as x, y, z, w.
    return Rotation.from_euler('ZY', np.stack([yaw, pitch], axis=1)).as_quat()


def path_to_msg(
    path: np.ndarray,
    frame_id: str,
    stamp,
    goal_orientation: Optional[QuaternionLike] = None,
    times: Optional[np.ndarray] = None,
) -> Path:
    """
    (M, 3) points -> nav_msgs/Path; header (frame_id, stamp) on the path and every pose.

    ``stamp`` is a builtin_interfaces/Time (e.g. ``node.get_clock().now().to_msg()``).
    An empty array gives an empty Path that still carries the header. Poses face along
    the path (``direction_quaternions``); ``goal_orientation`` (the goal pose's
    orientation), when it is not the identity (``goal_orientation_or_none``), replaces
    the last pose's, normalised: the UAV ends facing the way the goal asked. ``times``
    (M,), seconds from the start (the timed trajectory's), stamp pose i with ``stamp`` +
    ``times[i]``; without them every pose carries ``stamp``.
    """
    P = np.asarray(path, dtype=float).reshape(-1, 3)
    msg = Path(header=Header(frame_id=frame_id, stamp=stamp))
    quats = direction_quaternions(P)
    final = goal_orientation_or_none(goal_orientation)
    if final is not None and len(P):
        quats[-1] = final
    if times is not None and len(times) != len(P):
        raise ValueError(f'times has {len(times)} entries for a path of {len(P)} points')
    for i, (point, quat) in enumerate(zip(P, quats)):
        when = stamp if times is None else stamp_after(stamp, times[i])
        pose = PoseStamped(header=Header(frame_id=frame_id, stamp=when))
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, point)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = map(float, quat)
        msg.poses.append(pose)
    return msg


def stamp_after(stamp, seconds: float) -> Time:
    """``stamp`` + ``seconds`` (>= 0) as a builtin_interfaces/Time."""
    ns = stamp.nanosec + int(round(float(seconds) * 1e9))
    return Time(sec=stamp.sec + ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def msg_to_path(msg: Path) -> np.ndarray:
    """nav_msgs/Path -> (M, 3) positions ((0, 3) for an empty path)."""
    if not msg.poses:
        return np.zeros((0, 3))
    return np.array(
        [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in msg.poses], dtype=float
    )


def _format(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.ndarray) or isinstance(value, (list, tuple)):
        return ' '.join(_format(v) for v in np.asarray(value, dtype=float).reshape(-1))
    return str(value)


def status_msg(
    state: str, reason: str = '', name: str = 'grkoa_planner', **values: Any
) -> DiagnosticStatus:
    """
    Build the DiagnosticStatus of ``state``: KeyValues 'state', 'reason', then ``values``.

    ``message`` holds the reason (or the state when there is none), ``level`` follows the
    state (``STATE_LEVELS``). Values keep their keyword order.
    """
    if state not in STATE_LEVELS:
        raise ValueError(f'state={state!r} is not one of {", ".join(STATE_LEVELS)}')
    kv = [KeyValue(key='state', value=state), KeyValue(key='reason', value=str(reason))]
    kv += [KeyValue(key=str(k), value=_format(v)) for k, v in values.items()]
    return DiagnosticStatus(
        level=STATE_LEVELS[state], name=name, message=str(reason) or state, values=kv
    )


def diagnostics_array(status: DiagnosticStatus, node_full_name: str, stamp) -> DiagnosticArray:
    """
    Wrap a ``~/status`` message for ``/diagnostics``: one status, named ``node_full_name``.

    ``node_full_name`` is the node's fully qualified name (``node.get_fully_qualified_name()``,
    e.g. '/uav1/grkoa_planner'), so the diagnostic aggregator and rqt_robot_monitor list
    each planner of a fleet apart; it is also the hardware_id when the status has none.
    Level, message and values are copied; ``status`` itself is not changed.
    """
    named = DiagnosticStatus(
        level=status.level,
        name=str(node_full_name),
        message=status.message,
        hardware_id=status.hardware_id or str(node_full_name),
        values=[KeyValue(key=kv.key, value=kv.value) for kv in status.values],
    )
    return DiagnosticArray(header=Header(stamp=stamp), status=[named])


def _parse(key: str, text: str) -> Any:
    if key in _TEXT_KEYS:
        return text
    if text in ('true', 'false'):
        return text == 'true'
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    parts = text.split()
    if len(parts) > 1:
        try:
            return np.array([float(p) for p in parts])
        except ValueError:
            pass
    return text


def parse_status(msg: DiagnosticStatus) -> Dict[str, Any]:
    """
    Parse a DiagnosticStatus into a dict of its KeyValues, typed back (``status_msg``).

    Adds 'level' (int) and 'name'. Numbers come back as int or float, 'true'/'false' as
    bool, 'x y z' as a float array; 'state', 'reason' and other text keys stay strings.
    """
    out: Dict[str, Any] = {
        'level': int.from_bytes(msg.level, 'little')
        if isinstance(msg.level, bytes)
        else int(msg.level),
        'name': msg.name,
    }
    for kv in msg.values:
        out[kv.key] = _parse(kv.key, kv.value)
    return out
