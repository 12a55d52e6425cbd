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
The ``~/plan_path`` action (``grkoa_interfaces/action/PlanPath``) over real Fast DDS.

The node runs in its own process; an rclpy ActionClient on the test's client node sends
goals. A goal gives feedback per iteration and a feasible path; a cancel is acknowledged
and the goal ends canceled (the latency is printed, not asserted: the machine is shared);
a newer goal pre-empts the running one; a goal from an invalid start ends aborted with the
start's code. ``bash run.sh`` builds grkoa_interfaces into the venv
(tools/build_interfaces.py); without it these tests fail, saying so.
"""

import itertools
import os
import threading
import time

from action_msgs.msg import GoalStatus
from conftest import budget, EVERY_ITERATION
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.path.cost import check_path
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
from rclpy.action import ActionClient
from rclpy.parameter import Parameter

try:
    from grkoa_interfaces.action import PlanPath
except ImportError as exc:  # reported by the fixture, as a failure
    PlanPath, MISSING = None, exc
else:
    MISSING = None

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
GOAL = tuple(float(v) for v in FOREST.goal)
OTHER_GOAL = (90.0, 80.0, 150.0)
IN_THREAT_0 = (45.0, 30.0, 150.0)  # threats.x[0], threats.y[0]: inside its cylinder
SLOW = 10_000_000  # iterations: a plan that only ends when stopped
ITERATIONS = 20
_NAMESPACES = itertools.count()


class Action:
    """An ActionClient of ``~/plan_path`` on the PlannerClient's node (spun by its thread)."""

    def __init__(self, client: PlannerClient):
        self.planner = client
        self.client = ActionClient(
            client.node,
            PlanPath,
            client.name(contract.PLAN_PATH_ACTION),
            feedback_sub_qos_profile=contract.PLAN_PATH_FEEDBACK_QOS,
        )
        self._lock = threading.Lock()
        self.feedback = {}  # goal id (bytes) -> [(time.monotonic(), Feedback)]

    def send(self, goal_xyz=None, start_xyz=None, timeout: float = 20.0, **options):
        """Send a goal; return its ServerGoalHandle once accepted (or refused)."""
        goal = PlanPath.Goal(**options)
        if goal_xyz is not None:
            goal.goal = pose(goal_xyz)
        if start_xyz is not None:
            goal.start = pose(start_xyz)
        with self.planner.paused():  # ros2/rclpy#1123: see PlannerClient.paused
            future = self.client.send_goal_async(goal, feedback_callback=self._on_feedback)
        assert wait_until(future.done, budget(timeout)), 'the goal request was not answered'
        return future.result()

    def _on_feedback(self, msg) -> None:
        with self._lock:
            self.feedback.setdefault(bytes(msg.goal_id.uuid), []).append(
                (time.monotonic(), msg.feedback)
            )

    def feedback_of(self, handle) -> list:
        with self._lock:
            return [f for _, f in self.feedback.get(bytes(handle.goal_id.uuid), [])]

    def result(self, handle, timeout: float = 60.0):
        """Wait for a goal's result; return the GetResult response (status, result)."""
        with self.planner.paused():
            future = handle.get_result_async()
        assert wait_until(future.done, budget(timeout)), 'no result in time'
        return future.result()

    def cancel(self, handle, timeout: float = 10.0):
        """Ask to cancel a goal; return the CancelGoal response."""
        with self.planner.paused():
            future = handle.cancel_goal_async()
        assert wait_until(future.done, budget(timeout)), 'the cancel request was not answered'
        return future.result()

    def destroy(self) -> None:
        self.client.destroy()


@pytest.fixture
def node(ros_domain):
    if PlanPath is None:
        pytest.fail(
            f'grkoa_interfaces is not built ({MISSING}): bash run.sh builds it into '
            'the venv (tools/build_interfaces.py)'
        )
    ns = f'action{next(_NAMESPACES)}'
    with (
        NodeProcess(['-r', f'__ns:=/{ns}', '-p', 'planner.seed:=3', *EVERY_ITERATION]) as proc,
        PlannerClient(ros_domain, namespace=ns) as client,
    ):
        assert client.wait_for_planner(), proc.log()
        action = Action(client)
        try:
            assert action.client.wait_for_server(timeout_sec=20.0), proc.log()
            yield proc, client, action
        finally:
            action.destroy()


def _wait_feedback(action, handle, timeout: float = 20.0) -> bool:
    return wait_until(lambda: bool(action.feedback_of(handle)), budget(timeout))


def test_a_goal_gives_feedback_per_iteration_and_a_feasible_result(node):
    proc, client, action = node
    since = client.mark()
    handle = action.send(GOAL, iterations=ITERATIONS)
    assert handle.accepted
    response = action.result(handle)
    result = response.result
    assert response.status == GoalStatus.STATUS_SUCCEEDED, (result.error_code, result.message)
    assert result.error_code == ''
    points = msg_to_path(result.path)
    assert (
        len(points) > 2 and np.allclose(points[-1], GOAL) and np.allclose(points[0], FOREST.start)
    )
    assert check_path(FOREST, points).feasible
    assert len(result.trajectory.points) == len(points)
    assert result.trajectory.joint_names == [contract.TRAJECTORY_JOINT]
    planning_time = result.planning_time.sec + 1e-9 * result.planning_time.nanosec
    assert planning_time > 0.0
    # Feedback: initialisation, every iteration, the refinement (planner.refine is true).
    # A topic, not the result's service: its last messages may arrive after the result.
    wait_until(lambda: len(action.feedback_of(handle)) >= ITERATIONS + 2, 10.0)
    feedback = action.feedback_of(handle)
    assert [f.iteration for f in feedback] == list(range(ITERATIONS + 2))
    # The result is the path the node latched, and ~/status reports the same plan.
    latched = client.wait_path(lambda m: len(m.poses) == len(points), since, 10.0)
    assert latched is not None and np.allclose(msg_to_path(latched), points)
    status = client.wait_outcome(since, source='plan_path', timeout=10.0)
    assert status is not None and status['state'] == 'succeeded', status
    assert status['best_cost'] == pytest.approx(feedback[-1].best_cost)
    assert status['seconds'] == pytest.approx(planning_time, abs=1e-6)


def test_a_cancel_is_acknowledged_and_the_goal_ends_canceled(node):
    proc, client, action = node
    since = client.mark()
    handle = action.send(GOAL, iterations=SLOW)
    assert handle.accepted
    assert _wait_feedback(action, handle), proc.log()  # it plans
    t0 = time.monotonic()
    cancel = action.cancel(handle)
    acknowledged = time.monotonic() - t0
    assert [bytes(g.goal_id.uuid) for g in cancel.goals_canceling] == [bytes(handle.goal_id.uuid)]
    response = action.result(handle, timeout=10.0)
    ended = time.monotonic() - t0
    assert response.status == GoalStatus.STATUS_CANCELED
    assert response.result.error_code == 'CANCELED'
    assert response.result.path.poses == []
    line = proc.wait_line('after its cancel request', 5.0) or '(no line)'
    print(
        f'cancel latency (client, under load {os.getloadavg()[0]:.1f}): acknowledged after '
        f'{1e3 * acknowledged:.0f} ms, result after {1e3 * ended:.0f} ms; node: {line}'
    )
    status = client.wait_outcome(since, source='plan_path', timeout=10.0)
    assert status['state'] == 'preempted' and status['code'] == 'CANCELED', status
    assert not [m for _, m in client.paths_since(since) if m.poses]  # nothing published


def test_a_canceled_goal_is_not_planned_again_when_the_world_changes(node):
    # planner.replan_on_change if_blocked re-plans a last goal that has no path; a goal its
    # sender cancelled is not one to fly to any more.
    proc, client, action = node
    handle = action.send(GOAL, iterations=SLOW)
    assert handle.accepted and _wait_feedback(action, handle), proc.log()
    action.cancel(handle)
    assert action.result(handle, timeout=10.0).status == GoalStatus.STATUS_CANCELED
    since = client.mark()
    (result,) = client.set_parameters(Parameter('threats.radius', value=[6.0, 5.0, 5.0, 5.5]))
    assert result.successful, result.reason
    assert wait_until(lambda: 'parameters set (threats.radius)' in proc.log(), 10.0)
    assert client.wait_status(lambda s: s['source'] == 'replan', since, 3.0) is None, (
        client.statuses_since(since)
    )


def test_a_newer_goal_preempts_the_running_one(node):
    proc, client, action = node
    since = client.mark()
    first = action.send(GOAL, iterations=SLOW)
    assert first.accepted and _wait_feedback(action, first), proc.log()
    second = action.send(OTHER_GOAL, iterations=ITERATIONS)
    assert second.accepted
    preempted = action.result(first, timeout=20.0)
    assert preempted.status == GoalStatus.STATUS_ABORTED
    assert preempted.result.error_code == 'PREEMPTED'
    assert 'pre-empted' in preempted.result.message
    done = action.result(second)
    assert done.status == GoalStatus.STATUS_SUCCEEDED, done.result.message
    assert np.allclose(msg_to_path(done.result.path)[-1], OTHER_GOAL)
    path = client.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
    assert np.allclose(msg_to_path(path)[-1], OTHER_GOAL)  # only the second was published


def test_a_goal_pose_preempts_an_action_goal(node):
    proc, client, action = node
    first = action.send(GOAL, iterations=SLOW)
    assert first.accepted and _wait_feedback(action, first), proc.log()
    client.publish_goal(OTHER_GOAL)
    preempted = action.result(first, timeout=20.0)
    assert preempted.status == GoalStatus.STATUS_ABORTED
    assert preempted.result.error_code == 'PREEMPTED'


def test_a_goal_from_an_invalid_start_is_refused_with_its_code(node):
    proc, client, action = node
    since = client.mark()
    handle = action.send(GOAL, start_xyz=IN_THREAT_0)
    assert handle.accepted  # accepted, to carry the reason: it ends aborted
    response = action.result(handle, timeout=10.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.error_code == 'START_IN_THREAT'
    assert 'threat 0' in response.result.message, response.result.message
    assert response.result.path.poses == [] and action.feedback_of(handle) == []
    status = client.wait_outcome(since, source='plan_path', timeout=10.0)
    assert status['state'] == 'rejected' and status['code'] == 'START_IN_THREAT', status


def test_a_bad_option_is_refused_naming_it(node):
    proc, client, action = node
    handle = action.send(GOAL, algorithm='simulated_annealing')
    response = action.result(handle, timeout=10.0)
    assert response.status == GoalStatus.STATUS_ABORTED
    assert response.result.error_code == 'INVALID_PARAMETER'
    assert 'simulated_annealing' in response.result.message
    assert 'options' in response.result.message


def test_without_the_interface_the_node_runs_and_says_so_once(ros_domain, tmp_path):
    # A package of that name earlier on the path that cannot be imported hides the built one.
    shadow = tmp_path / 'grkoa_interfaces'
    shadow.mkdir()
    (shadow / '__init__.py').write_text("raise ImportError('hidden by the test')\n")
    env = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join(
            p for p in (str(tmp_path), os.environ.get('PYTHONPATH', '')) if p
        ),
    )
    ns = f'action{next(_NAMESPACES)}'
    with (
        NodeProcess(['-r', f'__ns:=/{ns}'], env=env) as proc,
        PlannerClient(ros_domain, namespace=ns) as client,
    ):
        assert client.wait_for_planner(), proc.log()
        assert client.plan_to(GOAL) is not None, proc.log()
        lines = [line for line in proc.log().splitlines() if 'plan_path' in line]
        assert len(lines) == 1 and '[INFO]' in lines[0] and 'hidden by the test' in lines[0], lines


def test_a_managed_node_serves_goals_only_while_active(ros_domain):
    # autostart:=false: the action comes with configure; inactive, a goal ends aborted with
    # NOT_ACTIVE; a deactivation stops the running goal the same way.
    if PlanPath is None:
        pytest.fail(f'grkoa_interfaces is not built ({MISSING})')
    ns = f'action{next(_NAMESPACES)}'
    with (
        NodeProcess(
            [
                '-r',
                f'__ns:=/{ns}',
                '-p',
                'autostart:=false',
                '-p',
                'planner.seed:=3',
                *EVERY_ITERATION,
            ]
        ) as proc,
        PlannerClient(ros_domain, namespace=ns, lifecycle=True) as client,
    ):
        assert client.wait_for_lifecycle(60.0), proc.log()
        assert client.change_state('configure') and client.wait_for_planner(60.0), proc.log()
        action = Action(client)
        try:
            assert action.client.wait_for_server(timeout_sec=20.0), proc.log()
            refused = action.result(action.send(GOAL), timeout=10.0)
            assert refused.status == GoalStatus.STATUS_ABORTED
            assert refused.result.error_code == 'NOT_ACTIVE'
            assert 'inactive' in refused.result.message, refused.result.message
            assert client.change_state('activate')
            running = action.send(GOAL, iterations=SLOW)
            assert running.accepted and _wait_feedback(action, running), proc.log()
            assert client.change_state('deactivate')
            stopped = action.result(running, timeout=10.0)
            assert stopped.status == GoalStatus.STATUS_ABORTED
            assert stopped.result.error_code == 'NOT_ACTIVE', stopped.result.message
            assert client.change_state('activate')
            done = action.result(action.send(GOAL, iterations=ITERATIONS))
            assert done.status == GoalStatus.STATUS_SUCCEEDED, done.result.message
        finally:
            action.destroy()
