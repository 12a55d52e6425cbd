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
The timed output over real Fast DDS: ``~/trajectory`` and the stamps of ``planned_path``.

The node runs in its own process (``NodeProcess``); a client node here subscribes as a
vehicle's tracker would, late (after the path is out) to see the latching.
"""

import threading

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path
from grkoa_msgs_py.trajectory import msg_to_trajectory
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.time import Time
from trajectory_msgs.msg import MultiDOFJointTrajectory

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
START, GOAL = tuple(FOREST.start), tuple(FOREST.goal)
TOL = 1e-9


class Trajectories:
    """A subscription to ~/trajectory that keeps every message."""

    def __init__(self, client: PlannerClient):
        self.messages = []
        self._lock = threading.Lock()
        self._sub = client.node.create_subscription(
            MultiDOFJointTrajectory,
            client.name(contract.TRAJECTORY_TOPIC),
            self._on,
            contract.TRAJECTORY_QOS,
        )

    def _on(self, msg):
        with self._lock:
            self.messages.append(msg)

    def wait(self, predicate, since: int = 0, timeout: float = 15.0):
        found = []

        def check():
            with self._lock:
                found[:] = [m for m in self.messages[since:] if predicate(m)]
            return bool(found)

        return found[0] if wait_until(check, timeout) else None

    def count(self) -> int:
        with self._lock:
            return len(self.messages)


@pytest.fixture(scope='module')
def node(ros_domain):
    args = [
        '-r',
        '__ns:=/timed',
        '-p',
        'planner.seed:=3',
        '-p',
        'planner.population:=20',
        '-p',
        'planner.iterations:=20',
        '-p',
        'planner.replan_on_change:=never',
    ]
    with NodeProcess(args) as proc:
        client = PlannerClient(ros_domain, namespace='timed')
        try:
            assert client.wait_for_planner(), proc.log()
            yield proc, client
        finally:
            client.close()


def _seconds(stamp, since=None) -> float:
    """Return a stamp in seconds (after ``since``: exact to the nanosecond, not 1e-7)."""
    ns = Time.from_msg(stamp).nanoseconds
    return (ns - (0 if since is None else Time.from_msg(since).nanoseconds)) * 1e-9


def _planned(client, goal=GOAL):
    since = client.mark()
    client.publish_goal(goal)
    path = client.wait_path(lambda m: len(m.poses) > 0, since, 30.0)
    assert path is not None, client.statuses_since(since)
    return path


def _assert_timed(traj, V, A):
    arrays = msg_to_trajectory(traj)
    speed = np.linalg.norm(arrays['velocity'], axis=1)
    acc = np.linalg.norm(arrays['acceleration'], axis=1)
    assert np.all(speed <= V * (1 + TOL)) and speed.max() > 0.9 * V
    assert np.all(acc <= A * (1 + TOL))
    assert np.all(np.diff(arrays['t']) > 0) and arrays['t'][0] == 0.0
    assert np.array_equal(arrays['velocity'][[0, -1]], np.zeros((2, 3)))  # at rest
    return arrays


def test_a_goal_gives_a_latched_trajectory_matching_the_stamped_path(node):
    proc, client = node
    path = _planned(client)
    trajectories = Trajectories(client)  # subscribed after: the latched one arrives
    traj = trajectories.wait(lambda m: len(m.points) > 0)
    assert traj is not None, proc.log()
    assert traj.header.frame_id == 'map' and traj.joint_names == [contract.TRAJECTORY_JOINT]
    arrays = _assert_timed(traj, FOREST.max_speed, FOREST.max_acceleration)
    P = msg_to_path(path)
    np.testing.assert_allclose(arrays['position'], P, atol=1e-9)
    np.testing.assert_allclose(arrays['position'][-1], GOAL)
    # planned_path's poses carry the trajectory's times after the path's stamp.
    offsets = np.array([_seconds(p.header.stamp, path.header.stamp) for p in path.poses])
    np.testing.assert_allclose(offsets, arrays['t'], atol=2e-9)
    assert traj.header.stamp == path.header.stamp


def test_new_limits_retime_the_latched_path(node):
    proc, client = node
    path = _planned(client)
    trajectories = Trajectories(client)
    slow = trajectories.wait(lambda m: len(m.points) > 0)
    assert slow is not None
    since, n = client.mark(), trajectories.count()
    results = client.set_parameters(
        Parameter('uav.max_speed', value=10.0),
        Parameter('uav.max_acceleration', value=8.0),
        atomic=True,
    )
    assert results.successful, results.reason
    try:
        fast = trajectories.wait(lambda m: len(m.points) > 0, since=n)
        assert fast is not None, proc.log()
        retimed = client.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
        assert retimed is not None
        a, b = msg_to_trajectory(slow), _assert_timed(fast, 10.0, 8.0)
        np.testing.assert_array_equal(b['position'], a['position'])  # same points
        np.testing.assert_allclose(b['t'], a['t'] / 2.0, rtol=1e-6, atol=2e-9)
        np.testing.assert_array_equal(msg_to_path(retimed), msg_to_path(path))
        end = _seconds(retimed.poses[-1].header.stamp, retimed.header.stamp)
        assert end == pytest.approx(b['t'][-1], abs=2e-9)
    finally:
        results = client.set_parameters(
            Parameter('uav.max_speed', value=FOREST.max_speed),
            Parameter('uav.max_acceleration', value=FOREST.max_acceleration),
            atomic=True,
        )
        assert results.successful


def test_bad_limits_are_refused_with_the_parameter_named(node):
    _, client = node
    since = client.mark()
    result = client.set_parameters(Parameter('uav.max_speed', value=0.0))[0]
    assert not result.successful and 'uav.max_speed' in result.reason
    status = client.wait_status(lambda s: s['state'] == 'rejected', since, 5.0)
    assert status is not None and status['field'] == 'uav.max_speed'


def test_a_withdrawn_path_withdraws_the_trajectory(node):
    proc, client = node
    P = msg_to_path(_planned(client))
    trajectories = Trajectories(client)
    assert trajectories.wait(lambda m: len(m.points) > 0) is not None
    n = trajectories.count()
    x, y = P[len(P) // 2, :2]
    threats = [
        list(FOREST.threats_x) + [float(x)],
        list(FOREST.threats_y) + [float(y)],
        list(FOREST.threats_radius) + [4.0],
    ]
    result = client.set_parameters(
        *(
            Parameter(name, value=v)
            for name, v in zip(('threats.x', 'threats.y', 'threats.radius'), threats)
        ),
        atomic=True,
    )
    assert result.successful, result.reason
    try:
        empty = trajectories.wait(lambda m: len(m.points) == 0, since=n)
        assert empty is not None, proc.log()
        assert empty.header.frame_id == 'map'
    finally:
        result = client.set_parameters(
            *(
                Parameter(name, value=list(v))
                for name, v in zip(
                    ('threats.x', 'threats.y', 'threats.radius'),
                    (FOREST.threats_x, FOREST.threats_y, FOREST.threats_radius),
                )
            ),
            atomic=True,
        )
        assert result.successful


def test_get_plan_answers_carry_the_times_too(node):
    _, client = node
    path = client.get_plan(None, pose(GOAL))
    assert len(path.poses) > 1
    t = np.array([_seconds(p.header.stamp, path.header.stamp) for p in path.poses])
    assert np.all(np.diff(t) > 0)
    length = np.linalg.norm(np.diff(msg_to_path(path), axis=0), axis=1).sum()
    assert t[-1] - t[0] >= length / FOREST.max_speed


# ---- the start from odometry ------------------------------------------------------------------
def _odometry(xyz, frame='map'):
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.header.frame_id = frame
    msg.child_frame_id = 'base_link'
    p = msg.pose.pose.position
    p.x, p.y, p.z = map(float, xyz)
    msg.pose.pose.orientation.w = 1.0
    return msg


def test_odometry_is_the_live_start_and_a_stale_one_is_refused(ros_domain):
    from nav_msgs.msg import Odometry

    args = [
        '-r',
        '__ns:=/odom_test',
        '-p',
        'planner.seed:=3',
        '-p',
        'planner.population:=10',
        '-p',
        'planner.iterations:=5',
        '-p',
        'planner.start_timeout:=0.5',
    ]
    with NodeProcess(args) as proc, PlannerClient(ros_domain, namespace='odom_test') as client:
        assert client.wait_for_planner(), proc.log()
        pub = client.node.create_publisher(
            Odometry, client.name(contract.ODOM_TOPIC), contract.ODOM_QOS
        )
        assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
        here = (20.0, 12.0, 60.0)
        # A 20 Hz stream: the goal plans from the latest odometry.
        since = client.mark()
        for i in range(10):
            pub.publish(_odometry((here[0], here[1] + 0.1 * i, here[2])))
            wait_until(lambda: False, 0.05)
        client.publish_goal(GOAL)
        path = client.wait_path(lambda m: len(m.poses) > 0, since, 30.0)
        assert path is not None, client.statuses_since(since)
        np.testing.assert_allclose(msg_to_path(path)[0], (here[0], here[1] + 0.9, here[2]))
        # The stream was quiet: one INFO line for its first start, DEBUG for the others.
        assert proc.log().count('(odom); it applies') == 1, proc.log()
        # The odometry stops: a goal 0.5 s later is refused, with the reason.
        wait_until(lambda: False, 0.8)
        since = client.mark()
        client.publish_goal(GOAL)
        refused = client.wait_status(lambda s: s['source'] == 'goal_pose', since, 10.0)
        assert refused is not None and refused['state'] == 'rejected', refused
        assert refused['code'] == 'START_STALE' and 'has the odometry stopped' in refused['reason']
        # A bad odometry (wrong frame) is refused like a start_pose, and reported once.
        since = client.mark()
        for _ in range(5):
            pub.publish(_odometry(here, frame='odom'))
            wait_until(lambda: False, 0.02)
        wait_until(lambda: False, 0.5)
        refusals = [s for s in client.statuses_since(since) if s['source'] == 'odom']
        assert len(refusals) == 1 and refusals[0]['code'] == 'BAD_FRAME', refusals
        # A start_pose replaces the live start: it is not stale, however old.
        client.publish_start(here)
        wait_until(lambda: False, 0.8)
        since = client.mark()
        client.publish_goal(GOAL)
        status = client.wait_outcome(since, timeout=30.0)
        assert status is not None and status['state'] == 'succeeded', status
