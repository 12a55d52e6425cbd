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
The managed (lifecycle) node over real Fast DDS, driven as Nav2's lifecycle manager does.

Every node runs in its own process (``NodeProcess``); a client node here calls the
``lifecycle_msgs`` services (``~/change_state``, ``~/get_state``,
``~/get_available_states``, ``~/get_available_transitions``) and records
``~/transition_event``:

- ``autostart:=false``: the node waits unconfigured, with its parameter and lifecycle
  services only (as a Nav2 server, it makes its topics and ``~/get_plan`` at configure);
  every transition (configure, activate, deactivate, cleanup and the three shutdowns) is
  driven through the service, each with its pair of events; an inactive node refuses a
  goal and ``~/get_plan`` with the reason (code ``NOT_ACTIVE``), an active one plans the
  goal; deactivation stops a plan in progress; cleanup withdraws the latched path and
  takes the topics down; a transition not possible from the current state is answered
  ``success: false`` and the node carries on;
- a configure on a bad world answers ``success: false``, logs the reason and leaves the
  node unconfigured, with the parameters still settable; a good world then configures;
- ``autostart`` (the default): active on its own, no driving; with a bad world it exits 1
  as before.
"""

import signal

from conftest import EVERY_ITERATION
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import PREEMPTED, REJECTED, SUCCEEDED
from grkoa_planner import errors
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import ends_at, PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
from lifecycle_msgs.msg import Transition
import pytest
from rcl_interfaces.srv import DescribeParameters
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
GOAL = tuple(float(v) for v in FOREST.goal)
FAST = ['-p', 'planner.seed:=3', '-p', 'planner.population:=20', '-p', 'planner.iterations:=20']
FAST += EVERY_ITERATION  # a plan of planner.iterations 5000 is long
MANAGED = ['-p', 'autostart:=false']
PRIMARY = ('unconfigured', 'inactive', 'active', 'finalized')
# (transition label, the events it gives: (start, goal) state labels)
EVENTS = {
    'configure': [('unconfigured', 'configuring'), ('configuring', 'inactive')],
    'activate': [('inactive', 'activating'), ('activating', 'active')],
    'deactivate': [('active', 'deactivating'), ('deactivating', 'inactive')],
    'cleanup': [('inactive', 'cleaningup'), ('cleaningup', 'unconfigured')],
}


def _client(ros_domain, namespace: str, proc: NodeProcess, planner: bool) -> PlannerClient:
    """Return a client once the node answers (its lifecycle only, or as a planner)."""
    client = PlannerClient(ros_domain, namespace=namespace, lifecycle=True)
    if not (client.wait_for_planner(60.0) if planner else client.wait_for_lifecycle(60.0)):
        client.close()
        pytest.fail(f'the node did not come up: {proc.log()}')
    return client


@pytest.fixture(scope='module')
def managed(ros_domain):
    """One node with autostart:=false, driven through the tests of this module in turn."""
    with NodeProcess(['-r', '__ns:=/managed', *MANAGED, *FAST]) as proc:
        client = _client(ros_domain, 'managed', proc, planner=False)
        try:
            yield proc, client
        finally:
            client.close()


def _drive(client: PlannerClient, label: str, then: str) -> None:
    """Make one transition through ~/change_state; check the answer, the state, the events."""
    seen = len(client.transitions)
    assert client.change_state(label), f'{label} refused'
    assert client.lifecycle_state() == then
    expected = EVENTS[label]
    assert wait_until(lambda: len(client.transitions_since(seen)) >= len(expected), 10.0)
    assert client.transitions_since(seen) == expected
    if label == 'configure':
        assert client.wait_for_planner(60.0)  # its topics and services are up


def _no_interfaces(client: PlannerClient) -> None:
    """Check that the node has no goal subscription, no ~/get_plan and no ~/status."""
    assert wait_until(
        lambda: (
            client.goal_pub.get_subscription_count() == 0
            and client.status_sub.get_publisher_count() == 0
            and not client.get_plan_client.service_is_ready()
        ),
        10.0,
    )


def _refused(client: PlannerClient, state: str) -> None:
    """Check that a goal and a get_plan call are refused, each with the state in the reason."""
    since = client.mark()
    sent = client.publish_goal(GOAL)
    stamp = f'{sent.header.stamp.sec}.{sent.header.stamp.nanosec:09d}'
    goal = client.wait_outcome(since, timeout=20.0)
    assert goal is not None, client.statuses_since(since)
    assert goal['state'] == REJECTED and goal['code'] == errors.NOT_ACTIVE, goal
    assert state in goal['reason'] and goal['request_stamp'] == stamp, goal
    since = client.mark()
    answer = client.get_plan(None, pose(GOAL))
    assert len(answer.poses) == 0
    query = client.wait_outcome(since, source='get_plan', timeout=20.0)
    assert query is not None and query['state'] == REJECTED, client.statuses_since(since)
    assert query['code'] == errors.NOT_ACTIVE and state in query['reason'], query
    assert not [s for s in client.statuses_since(since) if s['state'] == 'planning']


def test_the_node_waits_unconfigured_and_refuses_goals_with_the_reason(managed):
    proc, client = managed
    assert client.lifecycle_state() == 'unconfigured'
    assert set(PRIMARY) <= set(client.available_states())
    assert sorted(client.available_transitions()) == [
        ('configure', 'configuring'),
        ('shutdown', 'shuttingdown'),
    ]
    _no_interfaces(client)
    assert client.get_parameters('planner.population') == [20]  # parameters answer
    assert 'unconfigured' in proc.log() and 'ready:' not in proc.log()


def test_a_transition_not_possible_now_is_refused_and_the_node_carries_on(managed):
    proc, client = managed
    seen = len(client.transitions)
    assert not client.change_state('activate')
    assert not client.change_state(Transition.TRANSITION_DEACTIVATE)
    assert not client.change_state('no_such_transition')
    assert client.lifecycle_state() == 'unconfigured' and proc.alive()
    assert proc.wait_log('not possible from unconfigured', 10.0), proc.log()
    assert client.transitions_since(seen) == []


def test_configure_loads_the_world_and_an_inactive_node_refuses_goals(managed):
    proc, client = managed
    _drive(client, 'configure', 'inactive')
    assert sorted(label for label, _ in client.available_transitions()) == [
        'activate',
        'cleanup',
        'shutdown',
    ]
    # The world is loaded and checked: the parameters answer, and a bad start is refused.
    since = client.mark()
    client.publish_start((GOAL[0], GOAL[1], -50.0))  # below the box
    refused = client.wait_outcome(since, source=contract.START_TOPIC, timeout=20.0)
    assert refused is not None and refused['code'] == errors.START_OUTSIDE_BOUNDS, refused
    _refused(client, 'inactive')


def test_an_active_node_plans_a_goal_and_answers_get_plan(managed):
    proc, client = managed
    _drive(client, 'activate', 'active')
    assert proc.wait_log('ready:', 10.0), proc.log()
    since = client.mark()
    client.publish_goal(GOAL)
    done = client.wait_outcome(since, timeout=60.0)
    assert done is not None and done['state'] == SUCCEEDED, client.statuses_since(since)
    assert client.wait_path(ends_at(GOAL), since, 10.0) is not None
    path = client.get_plan(None, pose(GOAL), timeout=60.0)
    assert len(path.poses) > 0


def test_deactivate_stops_the_plan_in_progress_and_refuses_goals(managed):
    proc, client = managed
    result = client.set_parameters(
        Parameter('planner.population', value=400),
        Parameter('planner.iterations', value=5000),
        atomic=True,
    )
    assert result.successful, result.reason
    since = client.mark()
    client.publish_goal((GOAL[0] - 5.0, GOAL[1] - 5.0, GOAL[2]))
    assert client.wait_status(lambda s: s['state'] == 'planning', since, 20.0)
    _drive(client, 'deactivate', 'inactive')
    stopped = client.wait_outcome(since, timeout=20.0)
    assert stopped is not None and stopped['state'] == PREEMPTED, client.statuses_since(since)
    assert stopped['code'] == errors.NOT_ACTIVE and 'deactivated' in stopped['reason']
    result = client.set_parameters(
        Parameter('planner.population', value=20),
        Parameter('planner.iterations', value=20),
        atomic=True,
    )
    assert result.successful, result.reason
    _refused(client, 'inactive')


def test_cleanup_releases_the_world_and_withdraws_the_latched_path(managed):
    proc, client = managed
    since = client.mark()
    _drive(client, 'cleanup', 'unconfigured')
    assert client.wait_path(lambda m: len(m.poses) == 0, since, 10.0) is not None
    withdrawn = client.wait_status(lambda s: s['state'] == 'withdrawn', since, 10.0)
    assert withdrawn is not None and 'cleanup' in withdrawn['reason'], withdrawn
    _no_interfaces(client)
    # Configured and active again, as Nav2's lifecycle manager's reset and startup do.
    _drive(client, 'configure', 'inactive')
    _drive(client, 'activate', 'active')
    assert client.plan_to(GOAL, timeout=60.0) is not None


def test_shutdown_from_active_finalizes_and_the_process_stays_until_a_signal(managed):
    proc, client = managed
    seen = len(client.transitions)
    assert client.change_state('shutdown')
    assert client.lifecycle_state() == 'finalized'
    assert wait_until(lambda: len(client.transitions_since(seen)) >= 2, 10.0)
    assert client.transitions_since(seen) == [
        ('active', 'shuttingdown'),
        ('shuttingdown', 'finalized'),
    ]
    assert client.available_transitions() == []
    _no_interfaces(client)
    assert not client.change_state('configure') and proc.alive()
    proc.signal(signal.SIGINT)
    assert proc.wait(20.0) == 0, proc.log()
    assert 'Traceback' not in proc.log()


@pytest.mark.parametrize(
    'before, path',
    [
        ('unconfigured', []),
        ('inactive', ['configure']),
    ],
)
def test_shutdown_from_every_other_primary_state(ros_domain, before, path):
    """Nav2's lifecycle manager shuts nodes down from unconfigured; a user may from inactive."""
    ns = f'shutdown_{before}'
    with NodeProcess(['-r', f'__ns:=/{ns}', *MANAGED, *FAST]) as proc:
        client = _client(ros_domain, ns, proc, planner=False)
        try:
            for label in path:
                _drive(client, label, 'inactive')
            assert client.lifecycle_state() == before
            seen = len(client.transitions)
            assert client.change_state(
                Transition.TRANSITION_UNCONFIGURED_SHUTDOWN
                if before == 'unconfigured'
                else Transition.TRANSITION_INACTIVE_SHUTDOWN
            )
            assert client.lifecycle_state() == 'finalized'
            assert wait_until(lambda: len(client.transitions_since(seen)) >= 2, 10.0)
            assert client.transitions_since(seen) == [
                (before, 'shuttingdown'),
                ('shuttingdown', 'finalized'),
            ]
            _no_interfaces(client)
        finally:
            client.close()
        assert proc.stop() == 0 and not proc.killed, proc.log()


def test_configure_on_a_bad_world_fails_and_leaves_the_node_unconfigured(ros_domain, tmp_path):
    missing = tmp_path / 'no_such_site.tif'
    with NodeProcess(
        [
            '-r',
            '__ns:=/bad_world',
            *MANAGED,
            *FAST,
            '-p',
            'terrain.source:=grid',
            '-p',
            f'terrain.grid.file:={missing}',
        ]
    ) as proc:
        client = _client(ros_domain, 'bad_world', proc, planner=False)
        try:
            seen = len(client.transitions)
            assert not client.change_state('configure')
            assert client.lifecycle_state() == 'unconfigured' and proc.alive()
            assert wait_until(lambda: len(client.transitions_since(seen)) >= 2, 10.0)
            assert client.transitions_since(seen) == [
                ('unconfigured', 'configuring'),
                ('configuring', 'unconfigured'),
            ]
            # The reason, on the log with its code, naming the file.
            assert proc.wait_log('configure failed', 10.0), proc.log()
            line = [x for x in proc.log().splitlines() if 'configure failed' in x][0]
            assert 'no_such_site.tif' in line and '[' in line, line
            _no_interfaces(client)
            # Unconfigured, the parameters are taken as they come and checked at configure.
            result = client.set_parameters(Parameter('terrain.source', value='hills'), atomic=True)
            assert result.successful, result.reason
            _drive(client, 'configure', 'inactive')
            _drive(client, 'activate', 'active')
            assert client.plan_to(GOAL, timeout=60.0) is not None
        finally:
            client.close()


def test_autostart_is_the_default_and_needs_no_driving(ros_domain):
    with NodeProcess(['-r', '__ns:=/auto', *FAST]) as proc:
        client = _client(ros_domain, 'auto', proc, planner=True)
        try:
            assert client.lifecycle_state() == 'active'
            assert sorted(label for label, _ in client.available_transitions()) == [
                'deactivate',
                'shutdown',
            ]
            assert client.plan_to(GOAL, timeout=60.0) is not None
            (autostart,) = client.get_parameters('autostart')
            assert autostart is True
            describe = client.node.create_client(
                DescribeParameters, client.name('~/describe_parameters')
            )
            (descriptor,) = client.call(
                describe, DescribeParameters.Request(names=['autostart'])
            ).descriptors
            assert descriptor.read_only and 'unconfigured' in descriptor.description
            # Still a managed node: it can be driven down and up again.
            _drive(client, 'deactivate', 'inactive')
            _refused(client, 'inactive')
            _drive(client, 'activate', 'active')
        finally:
            client.close()


def test_autostart_on_a_bad_world_exits_1_with_the_reason(ros_domain, tmp_path):
    missing = tmp_path / 'no_such_site.tif'
    with NodeProcess(
        ['-p', 'terrain.source:=grid', '-p', f'terrain.grid.file:={missing}']
    ) as proc:
        assert proc.wait(60.0) == 1, proc.log()
        assert 'no_such_site.tif' in proc.log() and 'Traceback' not in proc.log()
