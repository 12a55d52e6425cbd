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
A sender matches its request to the outcome; the query timeout; pre-emption at INFO.

Over real Fast DDS, the node in its own process. Each outcome on ``~/status`` carries
``request_stamp``, the header stamp of the goal that asked for it (exact text), so a sender
that stamps its goals finds the answer to each one, for ``goal_pose`` and ``~/get_plan``
alike, refusals included.
"""

import itertools

from conftest import EVERY_ITERATION
from grkoa_msgs_py.trajectory import stamp_text
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
from nav_msgs.srv import GetPlan
import pytest
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
GOAL = tuple(FOREST.goal)
SLOW = 10_000_000  # iterations: a plan that only ends when stopped


_NAMESPACES = itertools.count()


@pytest.fixture
def node(ros_domain):
    ns = f'outcomes{next(_NAMESPACES)}'
    with (
        NodeProcess(['-r', f'__ns:=/{ns}', '-p', 'planner.seed:=3', *EVERY_ITERATION]) as proc,
        PlannerClient(ros_domain, namespace=ns) as client,
    ):
        assert client.wait_for_planner(), proc.log()
        yield proc, client


def _goal(client, xyz, frame='map'):
    msg = pose(xyz, frame)
    msg.header.stamp = client.node.get_clock().now().to_msg()
    return msg


def test_a_refused_get_plan_says_why_under_its_request_stamp(node):
    _, client = node
    goal = _goal(client, GOAL, frame='elsewhere')
    since = client.mark()
    answer = client.call(client.get_plan_client, GetPlan.Request(goal=goal))
    assert answer.plan.poses == []
    status = client.wait_status(
        lambda s: s.get('request_stamp') == stamp_text(goal.header.stamp), since, 5.0
    )
    assert status is not None, client.statuses_since(since)
    assert status['state'] == 'rejected' and status['code'] == 'BAD_FRAME'
    assert status['source'] == 'get_plan' and 'elsewhere' in status['reason']


def test_each_goal_outcome_carries_its_goal_stamp(node):
    _, client = node
    goal = _goal(client, GOAL)
    since = client.mark()
    client.goal_pub.publish(goal)
    status = client.wait_outcome(since, timeout=30.0)
    assert status is not None and status['state'] == 'succeeded', status
    assert status['request_stamp'] == stamp_text(goal.header.stamp)
    answer_goal = _goal(client, GOAL)
    since = client.mark()
    assert client.call(client.get_plan_client, GetPlan.Request(goal=answer_goal)).plan.poses
    done = client.wait_status(
        lambda s: s['source'] == 'get_plan' and s['state'] == 'succeeded', since, 10.0
    )
    assert done['request_stamp'] == stamp_text(answer_goal.header.stamp)


def test_a_query_is_cut_after_the_get_plan_timeout_with_its_reason(node):
    proc, client = node
    result = client.set_parameters(
        Parameter('planner.iterations', value=SLOW),
        Parameter('planner.get_plan_timeout', value=0.3),
        atomic=True,
    )
    assert result.successful, result.reason
    first, second = _goal(client, GOAL), _goal(client, GOAL)
    since = client.mark()
    cut = client.get_plan_client.call_async(GetPlan.Request(goal=first))
    assert wait_until(
        lambda: any(s['state'] == 'planning' for s in client.statuses_since(since)), 10.0
    )
    client.get_plan_client.call_async(GetPlan.Request(goal=second))  # waits behind it
    assert wait_until(cut.done, 10.0), proc.log()
    assert cut.result().plan.poses == []
    status = client.wait_status(
        lambda s: (
            s.get('request_stamp') == stamp_text(first.header.stamp) and s['state'] == 'preempted'
        ),
        since,
        5.0,
    )
    assert status is not None, client.statuses_since(since)
    assert 'planner.get_plan_timeout=0.3 s' in status['reason']
    assert status['seconds'] < 2.0  # not the old fixed 2 s


def test_a_preempted_goal_is_logged_at_info(node):
    proc, client = node
    assert client.set_parameters(Parameter('planner.iterations', value=SLOW))[0].successful
    since = client.mark()
    client.goal_pub.publish(_goal(client, GOAL))
    assert wait_until(
        lambda: any(s['state'] == 'planning' for s in client.statuses_since(since)), 10.0
    )
    client.goal_pub.publish(_goal(client, (90.0, 80.0, 150.0)))
    assert client.wait_status(lambda s: s['state'] == 'preempted', since, 10.0)
    assert wait_until(
        lambda: any('preempted' in line and '[INFO]' in line for line in proc.log().splitlines()),
        5.0,
    ), proc.log()
    lines = proc.log().splitlines()
    assert not [line for line in lines if 'preempted' in line and '[WARN]' in line]


# ---- /diagnostics: health -----------------------------------------------------------------
def _health(client):
    """Subscribe to /diagnostics; return a function giving (level, message) of the last."""
    import threading

    from diagnostic_msgs.msg import DiagnosticArray
    from grkoa_msgs_py import contract

    seen = []
    lock = threading.Lock()
    name = client.name(f'/{client.namespace.strip("/")}/grkoa_planner')

    def on(msg):
        for s in msg.status:
            if s.name == name:
                with lock:
                    seen.append((int.from_bytes(s.level, 'little'), s.message))

    client.node.create_subscription(
        DiagnosticArray, contract.DIAGNOSTICS_TOPIC, on, contract.DIAGNOSTICS_QOS
    )

    def last():
        with lock:
            return seen[-1] if seen else None

    return last, seen


def test_diagnostics_report_persisting_health_not_the_last_event(node):
    from grkoa_msgs_py import contract
    from nav_msgs.msg import Odometry

    proc, client = node
    last, seen = _health(client)
    assert wait_until(lambda: last() is not None, 20.0)
    # The module's node was given no scenario file: that persists, as a WARN.
    assert last() == (1, 'no scenario given: planning on the built-in complex forest')
    # A failed goal: ERROR until a goal succeeds; a refusal in between changes nothing.
    failing = [
        Parameter('planner.population', value=2),
        Parameter('planner.iterations', value=0),
        Parameter('planner.refine', value=False),
        Parameter('planner.seeding', value='random'),
        Parameter('planner.seed', value=1),
    ]
    assert client.set_parameters(*failing, atomic=True).successful
    since = client.mark()
    client.goal_pub.publish(_goal(client, GOAL))
    outcome = client.wait_outcome(since, timeout=30.0)
    assert outcome is not None and outcome['state'] == 'failed', outcome
    assert wait_until(lambda: last()[0] == 2 and 'the last goal failed' in last()[1], 20.0)
    client.goal_pub.publish(_goal(client, GOAL, frame='elsewhere'))  # refused
    n = len(seen)
    assert wait_until(lambda: len(seen) > n + 1, 20.0) and last()[0] == 2
    fine = [
        Parameter('planner.population', value=20),
        Parameter('planner.iterations', value=10),
        Parameter('planner.refine', value=True),
        Parameter('planner.seeding', value='corridors'),
    ]
    assert client.set_parameters(*fine, atomic=True).successful
    since = client.mark()
    client.goal_pub.publish(_goal(client, GOAL))
    assert client.wait_outcome(since, timeout=30.0)['state'] == 'succeeded'
    assert wait_until(lambda: last()[0] == 1, 20.0), last()  # back to the WARN above
    # A live start that goes stale: WARN while it is stale.
    pub = client.node.create_publisher(
        Odometry, client.name(contract.ODOM_TOPIC), contract.ODOM_QOS
    )
    assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
    odom = Odometry()
    odom.header.frame_id = 'map'
    odom.pose.pose.position.x, odom.pose.pose.position.y = 20.0, 12.0
    odom.pose.pose.position.z = 60.0
    odom.pose.pose.orientation.w = 1.0
    # Best effort, as odometry is: sent until the node has it (a message sent before the
    # node's subscription matched this publisher is lost), then no more, so it goes stale.
    assert wait_until(
        lambda: pub.publish(odom) or 'start set to (20, 12, 60) (odom)' in proc.log(),
        20.0,
        period=0.2,
    ), proc.log()
    assert wait_until(lambda: 'from ~/odom' in last()[1], 20.0), last()
    assert last()[0] == 1
