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

"""grkoa_msgs_py.convert: numpy <-> Path, PoseStamped and DiagnosticStatus (no ROS graph)."""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from grkoa_msgs_py.convert import (
    direction_quaternions,
    msg_to_path,
    parse_status,
    path_to_msg,
    pose_to_array,
    status_msg,
)
from grkoa_planner.ros.client import pose
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message


def x_axis(q):
    """Rotate the body x axis by a unit quaternion (x, y, z, w)."""
    x, y, z, w = q
    return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])


def test_pose_to_array_reads_the_position():
    np.testing.assert_array_equal(pose_to_array(pose((1.5, -2.0, 3.25))), [1.5, -2.0, 3.25])
    assert np.isnan(pose_to_array(pose((math.nan, 0.0, 0.0)))[0])  # kept, for the caller


def test_path_to_msg_puts_the_header_on_the_path_and_every_pose():
    P = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 1.0, 2.0]])
    stamp = Time(sec=12, nanosec=345)
    msg = path_to_msg(P, 'map', stamp)
    assert msg.header.frame_id == 'map' and msg.header.stamp == stamp
    assert len(msg.poses) == 3
    for p in msg.poses:
        assert p.header.frame_id == 'map' and p.header.stamp == stamp
    np.testing.assert_array_equal(msg_to_path(msg), P)
    # It survives CDR serialisation (what DDS and rosbag2 carry), exactly.
    back = deserialize_message(serialize_message(msg), type(msg))
    np.testing.assert_array_equal(msg_to_path(back), P)


def test_empty_path_keeps_its_header():
    msg = path_to_msg(np.zeros((0, 3)), 'map', Time(sec=1))
    assert msg.header.frame_id == 'map' and msg.poses == []
    assert msg_to_path(msg).shape == (0, 3)


@pytest.mark.parametrize(
    'd', [(1, 0, 0), (0, 1, 0), (-1, 0, 0), (1, 1, 1), (0.3, -2, -1), (0, 0, 1), (0, 0, -1)]
)
def test_orientation_points_along_the_segment(d):
    d = np.asarray(d, dtype=float)
    P = np.stack([np.zeros(3), d, 2 * d])
    Q = direction_quaternions(P)
    np.testing.assert_allclose(np.linalg.norm(Q, axis=1), 1.0)
    for q in Q:  # the last pose keeps the previous direction
        np.testing.assert_allclose(x_axis(q), d / np.linalg.norm(d), atol=1e-12)


def test_orientation_has_no_roll():
    Q = direction_quaternions(np.array([[0.0, 0, 0], [1, 2, 3]]))
    for q in Q:
        x, y, z, w = q
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        assert abs(roll) < 1e-12


def test_repeated_points_take_the_nearest_real_direction():
    P = np.array([[0.0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 1, 0], [1, 1, 0]])
    axes = np.array([x_axis(q) for q in direction_quaternions(P)])
    expected = [[1, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]]
    np.testing.assert_allclose(axes, expected, atol=1e-12)


def test_a_path_without_extent_faces_x():
    np.testing.assert_array_equal(
        direction_quaternions(np.ones((3, 3))), np.tile([0.0, 0, 0, 1], (3, 1))
    )
    np.testing.assert_array_equal(direction_quaternions(np.ones((1, 3))), [[0.0, 0, 0, 1]])


def test_status_round_trip_keeps_types():
    msg = status_msg(
        'succeeded',
        '',
        iteration=50,
        best_cost=172.72890834904203,
        length=float('nan'),
        feasible=True,
        seconds=0.05,
        goal=np.array([94.0, 89.0, 150.0]),
        algorithm='grkoa',
        source='goal_pose',
    )
    assert isinstance(msg, DiagnosticStatus)
    assert msg.level == DiagnosticStatus.OK and msg.message == 'succeeded'
    s = parse_status(msg)
    assert s['state'] == 'succeeded' and s['reason'] == '' and s['level'] == 0
    assert s['iteration'] == 50 and isinstance(s['iteration'], int)
    assert s['best_cost'] == 172.72890834904203  # exact: repr round trip
    assert math.isnan(s['length'])
    assert s['feasible'] is True and s['seconds'] == 0.05
    np.testing.assert_array_equal(s['goal'], [94.0, 89.0, 150.0])
    assert s['algorithm'] == 'grkoa' and s['source'] == 'goal_pose'
    assert [kv.key for kv in msg.values][:3] == ['state', 'reason', 'iteration']


def test_status_levels_and_reasons():
    failed = status_msg('failed', 'best path is infeasible: 3 points below terrain')
    assert failed.level == DiagnosticStatus.ERROR
    assert failed.message == 'best path is infeasible: 3 points below terrain'
    assert parse_status(failed)['reason'] == failed.message
    assert status_msg('rejected', 'x').level == DiagnosticStatus.WARN
    assert parse_status(status_msg('rejected', '12'))['reason'] == '12'  # text stays text


def test_unknown_state_is_refused():
    with pytest.raises(ValueError, match="state='done' is not one of"):
        status_msg('done')
