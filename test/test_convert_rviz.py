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

"""What RViz users send and ROS tools read: /initialpose, goal orientation, /diagnostics."""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped, Quaternion
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import (
    diagnostics_array,
    direction_quaternions,
    goal_orientation_or_none,
    initial_pose_to_pose_stamped,
    parse_status,
    path_to_msg,
    pose_to_array,
    status_msg,
)
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

PATH = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 1.0, 2.0]])
STAMP = Time(sec=3, nanosec=4)


def initial_pose(xyz, frame_id='map'):
    msg = PoseWithCovarianceStamped(header=Header(frame_id=frame_id, stamp=STAMP))
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = xyz
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = 0.6, 0.8
    msg.pose.covariance[0] = 0.25
    return msg


def orientations(msg):
    return np.array(
        [
            [
                p.pose.orientation.x,
                p.pose.orientation.y,
                p.pose.orientation.z,
                p.pose.orientation.w,
            ]
            for p in msg.poses
        ]
    )


def pose_bits(msg):
    """Every number of every pose of ``msg``, as bytes (-0.0 and 0.0 differ)."""
    return np.array(
        [
            [
                *(p.pose.position.x, p.pose.position.y, p.pose.position.z),
                *(p.pose.orientation.x, p.pose.orientation.y),
                *(p.pose.orientation.z, p.pose.orientation.w),
            ]
            for p in msg.poses
        ]
    ).tobytes()


def test_initial_pose_gives_the_position_and_keeps_the_frame():
    msg = initial_pose((12.5, -3.0, 0.0), frame_id='odom')
    np.testing.assert_array_equal(pose_to_array(msg), [12.5, -3.0, 0.0])
    stamped = initial_pose_to_pose_stamped(msg)
    assert stamped.header.frame_id == 'odom' and stamped.header.stamp == STAMP
    np.testing.assert_array_equal(pose_to_array(stamped), [12.5, -3.0, 0.0])
    assert (stamped.pose.orientation.z, stamped.pose.orientation.w) == (0.6, 0.8)
    assert math.isnan(pose_to_array(initial_pose((math.nan, 0.0, 0.0)))[0])


def test_without_a_goal_orientation_the_path_is_what_it_was():
    base = path_to_msg(PATH, 'map', STAMP)
    np.testing.assert_array_equal(orientations(base), direction_quaternions(PATH))
    for identity in (
        None,
        Quaternion(),
        (0.0, 0.0, 0.0, 1.0),
        (0.0, 0.0, 0.0, -2.0),
        (0.0, 0.0, 0.0, 0.0),
        (math.nan, 0.0, 0.0, 1.0),
    ):
        msg = path_to_msg(PATH, 'map', STAMP, goal_orientation=identity)
        # Messages and every pose's bits, not serialised bytes: CDR's alignment padding
        # is whatever the serialiser's buffer held, so two equal messages may differ there.
        assert msg == base, identity
        assert pose_bits(msg) == pose_bits(base), identity


def test_a_goal_orientation_is_kept_on_the_last_pose_only():
    yaw = math.radians(120)
    q = Quaternion(z=2 * math.sin(yaw / 2), w=2 * math.cos(yaw / 2))  # not normalised
    msg = path_to_msg(PATH, 'map', STAMP, goal_orientation=q)
    got = orientations(msg)
    np.testing.assert_array_equal(got[:-1], direction_quaternions(PATH)[:-1])
    np.testing.assert_allclose(got[-1], [0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])
    np.testing.assert_allclose(
        goal_orientation_or_none([0, 0, 1, 1]), [0, 0, math.sqrt(0.5), math.sqrt(0.5)]
    )
    empty = path_to_msg(np.zeros((0, 3)), 'map', STAMP, goal_orientation=q)
    assert empty.poses == [] and empty.header.frame_id == 'map'
    with pytest.raises(ValueError):
        goal_orientation_or_none((0.0, 1.0, 0.0))


def test_diagnostics_array_names_the_status_after_the_node():
    status = status_msg(
        'rejected',
        'goal z=-1 is below the terrain',
        name='grkoa_planner',
        source='goal_pose',
        code='below_terrain',
    )
    array = diagnostics_array(status, '/uav1/grkoa_planner', STAMP)
    assert isinstance(array, DiagnosticArray) and array.header.stamp == STAMP
    (named,) = array.status
    assert named.name == '/uav1/grkoa_planner' and named.hardware_id == '/uav1/grkoa_planner'
    assert named.level == DiagnosticStatus.WARN and named.message == status.message
    assert parse_status(named) == dict(parse_status(status), name='/uav1/grkoa_planner')
    assert status.name == 'grkoa_planner'  # the input is not changed
    back = deserialize_message(serialize_message(array), DiagnosticArray)
    assert back.status[0].name == '/uav1/grkoa_planner'


def test_contract_names_and_qos_of_the_new_endpoints():
    assert contract.MARKERS_TOPIC.startswith('~/')
    assert contract.INITIAL_POSE_TOPIC == 'initialpose'  # /initialpose at the root
    assert contract.DIAGNOSTICS_TOPIC == '/diagnostics'  # absolute, for aggregators
    for latched in (contract.MARKERS_QOS, contract.STATUS_LATCHED_QOS):
        assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL and latched.depth == 1
        assert latched.reliability == ReliabilityPolicy.RELIABLE
    for volatile in (contract.INITIAL_POSE_QOS, contract.DIAGNOSTICS_QOS):
        assert volatile.durability == DurabilityPolicy.VOLATILE
        assert volatile.reliability == ReliabilityPolicy.RELIABLE
