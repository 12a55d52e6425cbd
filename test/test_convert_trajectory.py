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

"""grkoa_msgs_py.trajectory: timed paths as MultiDOFJointTrajectory, stamped Paths, odometry."""

import math

from builtin_interfaces.msg import Time
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import path_to_msg, stamp_after
from grkoa_msgs_py.trajectory import (
    msg_to_trajectory,
    odometry_to_pose_stamped,
    trajectory_to_msg,
    yaw_of,
)
from grkoa_planner.path.timing import time_spline
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import MultiDOFJointTrajectory

CTRL = np.array([[0.0, 0, 10], [20, 0, 10], [20, 20, 30], [40, 20, 30]])


@pytest.fixture(scope='module')
def timed():
    return time_spline(CTRL, 3.0, 1.0, samples=60, goal_yaw=2.0)


def test_the_trajectory_carries_every_sample_and_survives_cdr(timed):
    msg = trajectory_to_msg(timed, 'map', Time(sec=5, nanosec=7))
    msg = deserialize_message(serialize_message(msg), MultiDOFJointTrajectory)
    assert msg.header.frame_id == 'map' and msg.header.stamp == Time(sec=5, nanosec=7)
    assert msg.joint_names == [contract.TRAJECTORY_JOINT] and len(msg.points) == 60
    back = msg_to_trajectory(msg)
    np.testing.assert_allclose(back['t'], timed.t, atol=1e-9)
    for key in ('position', 'velocity', 'acceleration'):
        np.testing.assert_array_equal(back[key], getattr(timed, key))
    np.testing.assert_allclose(back['yaw'], timed.yaw, atol=1e-12)
    assert back['yaw'][-1] == pytest.approx(2.0)
    p = msg.points[10]
    assert p.velocities[0].angular.z == timed.yaw_rate[10]
    assert p.accelerations[0].angular.z == timed.yaw_acceleration[10]
    q = p.transforms[0].rotation
    assert q.x == q.y == 0.0 and math.isclose(q.z**2 + q.w**2, 1.0)


def test_the_empty_trajectory_withdraws_with_its_header():
    msg = trajectory_to_msg(None, 'map', Time(sec=1))
    assert msg.points == [] and msg.header.frame_id == 'map'


def test_path_poses_carry_the_stamp_plus_their_time(timed):
    stamp = Time(sec=10, nanosec=999_999_000)
    msg = path_to_msg(timed.position, 'map', stamp, times=timed.t)
    assert msg.header.stamp == stamp
    for pose, t in zip(msg.poses, timed.t):
        ns = (pose.header.stamp.sec - 10) * 10**9 + pose.header.stamp.nanosec - 999_999_000
        assert ns == round(t * 1e9)
        assert pose.header.frame_id == 'map' and pose.header.stamp.nanosec < 10**9
    with pytest.raises(ValueError, match='times has 3 entries'):
        path_to_msg(timed.position, 'map', stamp, times=[0.0, 1.0, 2.0])


def test_stamp_after_carries_the_nanoseconds():
    assert stamp_after(Time(sec=1, nanosec=900_000_000), 0.2) == Time(sec=2, nanosec=100_000_000)
    assert stamp_after(Time(sec=1, nanosec=5), 0.0) == Time(sec=1, nanosec=5)


@pytest.mark.parametrize('yaw', [0.0, 1.0, -2.5, math.pi])
def test_yaw_of_a_quaternion(yaw):
    q = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    assert math.remainder(yaw_of(q) - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_odometry_gives_its_header_and_pose():
    odom = Odometry()
    odom.header.frame_id = 'map'
    odom.pose.pose.position.x = 3.0
    pose = odometry_to_pose_stamped(odom)
    assert pose.header.frame_id == 'map' and pose.pose.position.x == 3.0
