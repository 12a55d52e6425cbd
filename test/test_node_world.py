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
The node as ROS tools meet it, over real Fast DDS (the node in its own process).

- Parameters dump and load: a dump (what ``ros2 param dump`` writes) starts an identical
  node, also for forests without threats or hills; the one SetParameters request that
  ``ros2 param load`` sends switches the forest completely or is refused as a whole.
- ``~/markers``, ``/initialpose``, the latched ``~/status``, ``/diagnostics``.
- Re-planning when the world changes (``planner.replan_on_change``).

Tests with the real ``ros2`` command line skip when it is not installed.
"""

import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseWithCovarianceStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path, parse_status
from grkoa_msgs_py.markers import NS_GOAL, NS_PATH, NS_START, NS_TERRAIN, NS_THREATS, NS_WAYPOINTS
from grkoa_planner.path.cost import check_path
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.expand_topic_name import expand_topic_name
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from visualization_msgs.msg import MarkerArray
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def _private_name(name: str, namespace: str = '') -> str:
    """'~/status' -> '/NS/grkoa_planner/status', as rclpy expands the node's names."""
    return expand_topic_name(name, contract.NODE_NAME, '/' + namespace.strip('/'))


SEED = 7
START = (10.0, 10.0, 50.0)
GOAL = (94.0, 89.0, 150.0)
COMPLEX = Scenario.from_yaml(config_path('complex_forest.yaml'))
SIMPLE = Scenario.from_yaml(config_path('simple_forest.yaml'))
ARR = Parameter.Type.DOUBLE_ARRAY
# The ros2 command line on PATH, or in the venv that runs the tests.
ROS2 = shutil.which('ros2') or shutil.which(os.path.join(os.path.dirname(sys.executable), 'ros2'))


# ---- helpers ----------------------------------------------------------------------------
@contextlib.contextmanager
def planner(ros_domain, namespace, *ros_args):
    """Run a node in ``namespace`` and yield (process, a ready client of it)."""
    with NodeProcess(['-r', f'__ns:=/{namespace}', *ros_args]) as proc:
        client = PlannerClient(ros_domain, namespace=namespace)
        try:
            assert client.wait_for_planner(), 'planner not discovered; its log:\n' + proc.log()
            yield proc, client
        finally:
            client.close()


def full_name(namespace):
    return f'/{namespace.strip("/")}/{contract.NODE_NAME}'


def dump(client):
    """
    Return what ``ros2 param dump`` writes for the client's planner, as a dict.

    The same two requests the command line makes (list every name, then get every value in
    one request) and the same nesting of dotted names.
    """
    node = client.node
    lister = node.create_client(ListParameters, client.name('~/list_parameters'))
    getter = node.create_client(GetParameters, client.name('~/get_parameters'))
    try:
        assert lister.wait_for_service(10.0) and getter.wait_for_service(10.0)
        names = sorted(client.call(lister, ListParameters.Request()).result.names)
        values = client.call(getter, GetParameters.Request(names=names)).values
        assert len(values) == len(names), f'{len(values)} values for {len(names)} names'
        params = {}
        for name, value in zip(names, values):
            node_dict = params
            parts = name.split('.')
            for part in parts[:-1]:
                node_dict = node_dict.setdefault(part, {})
            node_dict[parts[-1]] = parameter_value_to_python(value)
        return {full_name(client.namespace): {'ros__parameters': params}}
    finally:
        node.destroy_client(lister)
        node.destroy_client(getter)


def write_yaml(data):
    fh = tempfile.NamedTemporaryFile('w', suffix='.yaml', prefix='grkoa_test_', delete=False)
    with fh:
        yaml.safe_dump(data, fh, default_flow_style=False)
    return fh.name


def load(client, path):
    """Send a parameters file as ``ros2 param load`` does: ONE SetParameters request."""
    remote = AsyncParameterClient(client.node, full_name(client.namespace))
    assert remote.wait_for_services(10.0)
    future = remote.load_parameter_file(path, use_wildcard=True)  # as ros2 param load
    assert wait_until(future.done, 30.0), 'load_parameter_file got no answer'
    return future.result().results


def flat(data):
    """Return the dotted parameters of a parameters file (its only node key)."""
    (body,) = data.values()
    out = {}

    def walk(prefix, d):
        for k, v in d.items():
            name = f'{prefix}.{k}' if prefix else k
            if isinstance(v, dict):
                walk(name, v)
            else:
                out[name] = v

    walk('', body['ros__parameters'])
    return out


def scenario_file(scenario, **extra):
    params = scenario.to_parameters()
    params.update(extra)
    return write_yaml({'/**': {'ros__parameters': params}})


def plan_goal(client, goal, source='goal_pose', timeout=20.0):
    since = client.mark()
    client.publish_goal(goal)
    status = client.wait_status(
        lambda s: s['state'] == 'succeeded' and s['source'] == source, since, timeout
    )
    assert status is not None, client.statuses_since(since)
    path = client.wait_path(lambda m: len(m.poses) > 0, since, timeout)
    assert path is not None
    return status, path


@contextlib.contextmanager
def subscription(client, msg_type, topic, qos):
    got = []
    sub = client.node.create_subscription(msg_type, topic, got.append, qos)
    try:
        yield got
    finally:
        client.node.destroy_subscription(sub)


def threats_of(markers):
    return sorted(m.id for m in markers.markers if m.ns == NS_THREATS)


# ---- dump and load ----------------------------------------------------------------------
FORESTS = {
    'complex forest': COMPLEX,
    'simple forest (no threats)': SIMPLE,
    'flat, no hills, no threats': SIMPLE.replace(
        hills_x=(), hills_y=(), hills_height=(), hills_spread_x=(), hills_spread_y=()
    ),
}


@pytest.mark.parametrize('forest', FORESTS, ids=list(FORESTS))
def test_dump_starts_an_identical_node(ros_domain, forest):
    source = scenario_file(FORESTS[forest])
    first = second = None
    try:
        with planner(
            ros_domain, 'dump', '--params-file', source, '-p', f'planner.seed:={SEED}'
        ) as (_, client):
            first = dump(client)
        params = flat(first)
        assert params['threats.x'] == [] or len(params['threats.x']) == COMPLEX.n_threats
        assert params['terrain.hills.x'] == list(FORESTS[forest].hills_x)
        path = write_yaml(first)
        with planner(ros_domain, 'dump', '--params-file', path) as (proc, client):
            second = dump(client)
            assert (
                f'{FORESTS[forest].n_hills} hills, {FORESTS[forest].n_threats} threats'
                in proc.log()
            )
        assert second == first
    finally:
        os.unlink(source)
        if first is not None:
            os.unlink(path)


def test_one_request_load_switches_the_forest_completely(ros_domain):
    with planner(ros_domain, 'load', '-p', f'planner.seed:={SEED}') as (_, client):
        before = flat(dump(client))
        assert len(before['threats.x']) == COMPLEX.n_threats
        # A bad file (one hill array short) is refused as a whole: nothing changes.
        bad = scenario_file(SIMPLE, **{'terrain.hills.y': [60.0], 'planner.population': 40})
        try:
            results = load(client, bad)
        finally:
            os.unlink(bad)
        assert results and not any(r.successful for r in results)
        assert all('terrain.hills arrays must have equal lengths' in r.reason for r in results)
        assert flat(dump(client)) == before
        # The simple forest (threats left out) replaces the whole scenario: no threats.
        results = load(client, config_path('simple_forest.yaml'))
        assert all(r.successful for r in results), [r.reason for r in results]
        after = flat(dump(client))
        expected = SIMPLE.to_parameters()
        for name in (
            'terrain.hills.x',
            'terrain.hills.y',
            'terrain.hills.height',
            'terrain.hills.spread_x',
            'terrain.hills.spread_y',
            'bounds.min',
            'bounds.max',
            'start',
            'goal',
            'uav.clearance',
        ):
            assert after[name] == expected[name], name
        assert after['threats.x'] == after['threats.y'] == after['threats.radius'] == []
        assert after['planner.seed'] == -1  # the file's value
        # And a plan runs in the simple forest: the straight line is clear there.
        _, msg = plan_goal(client, GOAL)
        assert check_path(SIMPLE, msg_to_path(msg)).feasible


def test_empty_threat_lists_of_any_type_remove_the_threats(ros_domain):
    with planner(ros_domain, 'empty') as (_, client):
        # ros2 param load / set give [] as a bool array, a params file as an unset value.
        path = write_yaml(
            {'/**': {'ros__parameters': {'threats.x': [], 'threats.y': [], 'threats.radius': []}}}
        )
        try:
            results = load(client, path)
        finally:
            os.unlink(path)
        assert all(r.successful for r in results), [r.reason for r in results]
        assert [list(v) for v in client.get_parameters('threats.x', 'threats.radius')] == [[], []]
        (result,) = client.set_parameters(Parameter('threats.y', Parameter.Type.BOOL_ARRAY, []))
        assert result.successful, result.reason
        # A scalar cannot be deleted: every parameter keeps a value.
        (result,) = client.set_parameters(Parameter('planner.seed', Parameter.Type.NOT_SET))
        assert not result.successful
        assert client.get_parameters('planner.seed') == [-1]


@pytest.mark.skipif(
    not ROS2,
    reason='the ros2 command line (ros2cli, ros2param) is not '
    'installed: it has no PyPI wheel; on a ROS 2 Jazzy install it is there',
)
def test_real_ros2_param_dump_and_load(ros_domain):
    env = dict(os.environ)

    def ros2(verb, *args):
        # No daemon: it would outlive the test. A discovery timeout for a loaded machine.
        return subprocess.run(
            [ROS2, 'param', verb, '--no-daemon', '--timeout', '10', *args],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
            stdin=subprocess.DEVNULL,
        )

    source = config_path('simple_forest.yaml')
    with planner(ros_domain, 'cli', '--params-file', source) as (_, client):
        out = ros2('dump', full_name('cli'))
        assert out.returncode == 0, out.stderr
        data = yaml.safe_load(out.stdout)
        params = flat(data)
        assert params['threats.x'] == [] and len(params['terrain.hills.x']) == 5
        path = write_yaml(data)
        try:
            complex_dump = write_yaml(
                {full_name('cli'): {'ros__parameters': COMPLEX.to_parameters()}}
            )
            out = ros2('load', full_name('cli'), complex_dump)
            assert out.returncode == 0 and 'failed' not in out.stderr, out.stderr
            assert len(client.get_parameters('threats.x')[0]) == COMPLEX.n_threats
            out = ros2('load', full_name('cli'), path)  # the dump back: identical
            assert out.returncode == 0 and 'failed' not in out.stderr, out.stderr
            assert flat(dump(client)) == params
        finally:
            os.unlink(path)
            os.unlink(complex_dump)


# ---- topics for tools -------------------------------------------------------------------
def test_markers_show_the_world_and_follow_changes(ros_domain):
    with planner(ros_domain, 'markers', '-p', f'planner.seed:={SEED}') as (_, client):
        topic = _private_name(contract.MARKERS_TOPIC, 'markers')
        plan_topic = _private_name(contract.PLAN_MARKERS_TOPIC, 'markers')
        with (
            subscription(client, MarkerArray, topic, contract.MARKERS_QOS) as got,
            subscription(client, MarkerArray, plan_topic, contract.PLAN_MARKERS_QOS) as plan,
        ):
            assert wait_until(lambda: got and plan, 10.0), 'no latched markers'
            assert threats_of(got[-1]) == list(range(COMPLEX.n_threats))
            assert any(m.ns == NS_TERRAIN for m in got[-1].markers)
            assert {m.ns for m in plan[-1].markers} >= {NS_START, NS_GOAL}
            _, path = plan_goal(client, GOAL)
            assert wait_until(lambda: any(m.ns == NS_WAYPOINTS for m in plan[-1].markers), 10.0)
            (line,) = [m for m in plan[-1].markers if m.ns == NS_PATH]
            np.testing.assert_allclose([[p.x, p.y, p.z] for p in line.points], msg_to_path(path))
            # A stream of starts moves the start marker, and never re-sends the world.
            n, k = len(got), len(plan)
            for i in range(20):
                client.publish_start((10.0 + 0.1 * i, 10.0, 50.0))
                time.sleep(0.02)
            assert wait_until(lambda: np.isclose(_start_of(plan[-1])[0], 11.9), 10.0)
            assert len(got) == n and len(plan) - k < 10  # at most one per 0.25 s
            results = load(client, config_path('simple_forest.yaml'))
            assert all(r.successful for r in results)
            assert wait_until(lambda: len(got) > n and not threats_of(got[-1]), 10.0)


def _start_of(markers):
    (start,) = [m for m in markers.markers if m.ns == NS_START]
    return np.array([start.pose.position.x, start.pose.position.y, start.pose.position.z])


def test_initialpose_sets_the_start(ros_domain):
    with planner(ros_domain, 'initial', '-p', f'planner.seed:={SEED}') as (_, client):
        pub = client.node.create_publisher(
            PoseWithCovarianceStamped,
            _private_name(contract.INITIAL_POSE_TOPIC, 'initial'),
            contract.INITIAL_POSE_QOS,
        )
        assert wait_until(lambda: pub.get_subscription_count() > 0, 10.0)
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = 'wrong_frame'
        msg.pose.pose = pose((20.0, 12.0, 60.0)).pose
        since = client.mark()
        pub.publish(msg)  # refused like a start_pose
        refused = client.wait_status(lambda s: s['source'] == 'initialpose', since)
        assert refused and refused['state'] == 'rejected'
        msg.header.frame_id = 'map'
        pub.publish(msg)
        time.sleep(0.5)
        _, path = plan_goal(client, GOAL)
        np.testing.assert_allclose(msg_to_path(path)[0], (20.0, 12.0, 60.0))


def test_status_is_latched_for_a_late_subscriber(ros_domain):
    with planner(ros_domain, 'late', '-p', f'planner.seed:={SEED}') as (_, client):
        status, _ = plan_goal(client, GOAL)
        topic = _private_name(contract.STATUS_TOPIC, 'late')
        with subscription(client, DiagnosticStatus, topic, contract.STATUS_LATCHED_QOS) as got:
            assert wait_until(lambda: got, 10.0), 'a late subscriber got no status'
            late = parse_status(got[0])
            assert late['state'] == 'succeeded'
            assert late['request_id'] == status['request_id']


def test_diagnostics_carry_the_status_under_the_node_full_name(ros_domain):
    with planner(ros_domain, 'uav7', '-p', f'planner.seed:={SEED}') as (_, client):
        with subscription(
            client, DiagnosticArray, contract.DIAGNOSTICS_TOPIC, contract.DIAGNOSTICS_QOS
        ) as got:
            status, _ = plan_goal(client, GOAL)

            def ours():
                return [s for a in got for s in a.status if s.name == '/uav7/grkoa_planner']

            assert wait_until(
                lambda: any(parse_status(s)['state'] == 'succeeded' for s in ours()), 10.0
            ), got
            n = len(ours())
            assert wait_until(lambda: len(ours()) > n, 3.0), 'the status is not repeated'


def test_goal_orientation_is_kept_on_the_last_pose(ros_domain):
    with planner(ros_domain, 'yaw', '-p', f'planner.seed:={SEED}') as (_, client):
        goal = pose(GOAL)
        yaw = 1.0
        goal.pose.orientation.z, goal.pose.orientation.w = np.sin(yaw / 2), np.cos(yaw / 2)
        since = client.mark()
        client.goal_pub.publish(goal)
        path = client.wait_path(lambda m: len(m.poses) > 0, since, 20.0)
        assert path is not None, client.statuses_since(since)
        o = path.poses[-1].pose.orientation
        np.testing.assert_allclose(
            [o.x, o.y, o.z, o.w], [0.0, 0.0, np.sin(0.5), np.cos(0.5)], atol=1e-12
        )


# ---- re-planning ------------------------------------------------------------------------
def threat_file(xs, ys, rs):
    return write_yaml(
        {
            '/**': {
                'ros__parameters': {
                    'threats.x': [float(v) for v in xs],
                    'threats.y': [float(v) for v in ys],
                    'threats.radius': [float(v) for v in rs],
                }
            }
        }
    )


def add_threats(client, x, y, r):
    path = threat_file(
        list(COMPLEX.threats_x) + list(x),
        list(COMPLEX.threats_y) + list(y),
        list(COMPLEX.threats_radius) + list(r),
    )
    try:
        results = load(client, path)
    finally:
        os.unlink(path)
    assert all(r.successful for r in results), [r.reason for r in results]
    return COMPLEX.replace(
        threats_x=list(COMPLEX.threats_x) + list(x),
        threats_y=list(COMPLEX.threats_y) + list(y),
        threats_radius=list(COMPLEX.threats_radius) + list(r),
    )


def test_threat_across_the_path_gives_a_new_feasible_path(ros_domain):
    with planner(ros_domain, 'replan', '-p', f'planner.seed:={SEED}') as (_, client):
        _, old = plan_goal(client, GOAL)
        P = msg_to_path(old)
        x, y = P[len(P) // 2, :2]
        since = client.mark()
        world = add_threats(client, [x], [y], [4.0])
        assert not check_path(world, P).feasible
        # The old path is withdrawn at once, and a new one planned from the same start.
        withdrawn = client.wait_path(lambda m: len(m.poses) == 0, since, 10.0)
        assert withdrawn is not None and withdrawn.header.frame_id == 'map'
        status = client.wait_status(
            lambda s: s['source'] == 'replan' and s['state'] in ('succeeded', 'failed'),
            since,
            30.0,
        )
        assert status is not None, client.statuses_since(since)
        assert status['state'] == 'succeeded', status
        assert 'path crosses threat 4' in status['reason']
        new = client.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
        Q = msg_to_path(new)
        assert check_path(world, Q).feasible
        np.testing.assert_allclose(Q[0], START)
        np.testing.assert_allclose(Q[-1], GOAL)
        # (The statuses in between, "planned_path withdrawn: ..." and "re-planning: ...",
        # follow each other within a millisecond: a depth-1 latched topic may keep only the
        # second for a subscriber, so they are not required here.)


def test_threats_that_box_in_the_goal_give_a_status_and_an_empty_path(ros_domain):
    with planner(ros_domain, 'boxed', '-p', f'planner.seed:={SEED}') as (_, client):
        plan_goal(client, GOAL)
        # Eight threats on a ring of radius 8 around the goal: their R + D bands overlap,
        # the goal itself stays outside every one, and no path reaches it.
        angles = np.arange(8) * np.pi / 4
        xs, ys = GOAL[0] + 8.0 * np.cos(angles), GOAL[1] + 8.0 * np.sin(angles)
        since = client.mark()
        add_threats(client, xs, ys, [3.5] * 8)
        assert client.wait_path(lambda m: len(m.poses) == 0, since, 10.0) is not None
        status = client.wait_status(
            lambda s: s['source'] == 'replan' and s['state'] in ('succeeded', 'failed'),
            since,
            30.0,
        )
        assert status is not None and status['state'] == 'failed', status
        assert status['reason'].startswith('no feasible path to the goal any more')
        assert status['code'] == 'NO_FEASIBLE_PATH'
        time.sleep(0.3)
        assert not [m for _, m in client.paths_since(since) if m.poses]


def test_replan_never_withdraws_without_planning(ros_domain):
    with planner(
        ros_domain, 'never', '-p', f'planner.seed:={SEED}', '-p', 'planner.replan_on_change:=never'
    ) as (_, client):
        _, old = plan_goal(client, GOAL)
        P = msg_to_path(old)
        since = client.mark()
        add_threats(client, [P[len(P) // 2, 0]], [P[len(P) // 2, 1]], [4.0])
        assert client.wait_path(lambda m: len(m.poses) == 0, since, 10.0) is not None
        time.sleep(1.0)
        assert not [s for s in client.statuses_since(since) if s['source'] == 'replan']
        (result,) = client.set_parameters(Parameter('planner.replan_on_change', value='maybe'))
        assert not result.successful and 'planner.replan_on_change' in result.reason
