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
The ROS node over real Fast DDS: the planner runs as a subprocess, the client here.

One planner process serves the module (fixture ``planner``, seed fixed); tests that must
kill a node, or start one with other parameters, start their own in a namespace of their
own, so that the two never share a topic or a parameter service.
"""

import contextlib
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

from conftest import budget, EVERY_ITERATION
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.path.cost import check_path
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, ListParameters
import rclpy
from rclpy.parameter import Parameter
from rclpy.time import Time
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

SEED = 7
START = (10.0, 10.0, 50.0)  # the complex forest's default start
GOAL = (94.0, 89.0, 150.0)  # ... and default goal
SLOW = 10_000_000  # iterations: a plan that only ends when pre-empted
FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))


@pytest.fixture(scope='module')
def planner(ros_domain):
    """Run the node under test: default (complex forest) parameters, a fixed seed."""
    with NodeProcess(['-p', f'planner.seed:={SEED}', *EVERY_ITERATION]) as proc:
        yield proc


@pytest.fixture(scope='module')
def client(ros_domain, planner):
    c = PlannerClient(ros_domain)
    try:
        assert c.wait_for_planner(), 'planner not discovered; its log:\n' + planner.log()
        yield c
    finally:
        c.close()


@pytest.fixture(autouse=True)
def _planner_survives(request):
    """Every test that uses the module's node leaves it running."""
    yield
    if 'planner' in request.fixturenames:
        proc = request.getfixturevalue('planner')
        assert proc.proc.poll() is None, 'the node died; its log:\n' + proc.log()


# ---- helpers --------------------------------------------------------------------------
def stamp_seconds(header) -> float:
    return Time.from_msg(header.stamp).nanoseconds * 1e-9


def ends_at(xyz, z=True):
    """Predicate: a Path whose last pose is at xyz (x, y only when z is False)."""

    def check(msg):
        P = msg_to_path(msg)
        k = 3 if z else 2
        return len(P) > 0 and np.allclose(P[-1, :k], np.asarray(xyz, dtype=float)[:k])

    return check


def status_for(state, goal=None, source=None, z=True):
    def check(s):
        if s['state'] != state or (source is not None and s['source'] != source):
            return False
        k = 3 if z else 2
        return goal is None or np.allclose(s.get('goal', np.full(3, np.nan))[:k], goal[:k])

    return check


def plan_goal(client, goal, z=True, timeout=15.0):
    """Publish a goal; return (status, Path) of its success (asserting both arrive)."""
    since = client.mark()
    sent = time.time()
    client.publish_goal(goal)
    status = client.wait_status(status_for('succeeded', goal, 'goal_pose', z), since, timeout)
    assert status is not None, f'no success for goal {goal}: {client.statuses_since(since)}'
    path = client.wait_path(ends_at(goal, z), since, timeout)
    assert path is not None, f'no path to {goal}'
    assert stamp_seconds(path.header) >= sent - 0.5
    return status, path


def set_ok(client, *parameters, atomic=False):
    results = client.set_parameters(*parameters, atomic=atomic)
    for r in results if isinstance(results, list) else [results]:
        assert r.successful, r.reason


@contextlib.contextmanager
def parameters(client, *params, atomic=False):
    """Set parameters for the block, then restore the previous values."""
    old = client.get_parameters(*(p.name for p in params))
    set_ok(client, *params, atomic=atomic)
    try:
        yield
    finally:
        set_ok(
            client, *(Parameter(p.name, p.type_, v) for p, v in zip(params, old)), atomic=atomic
        )


def body_x_axis(q):
    """Rotate the body x axis by a unit quaternion (x, y, z, w): its world direction."""
    x, y, z, w = q
    return np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])


# ---- a goal in, a path out ------------------------------------------------------------
def test_goal_yields_feasible_path_with_frame_stamp_start_and_goal(client):
    since = client.mark()
    sent = time.time()
    status, msg = plan_goal(client, GOAL)
    received = time.time()
    assert msg.header.frame_id == 'map'
    t = stamp_seconds(msg.header)
    assert sent - 0.5 <= t <= received + 0.5
    P = msg_to_path(msg)
    assert P.shape == (100, 3)  # planner.samples
    np.testing.assert_allclose(P[0], START)
    np.testing.assert_allclose(P[-1], GOAL)
    # Every pose in the path's frame, stamped with its time along the trajectory.
    assert msg.poses[0].header.stamp == msg.header.stamp
    ns = [Time.from_msg(p.header.stamp).nanoseconds for p in msg.poses]
    assert all(p.header.frame_id == 'map' for p in msg.poses) and np.all(np.diff(ns) > 0)
    assert check_path(FOREST, P).feasible  # judged here, independently
    assert status['feasible'] is True and status['iteration'] == 50
    assert status['length'] == pytest.approx(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    assert status['seconds'] > 0 and math.isfinite(status['best_cost'])
    # The same request was announced as planning first.
    states = [
        s['state'] for s in client.statuses_since(since) if s['request_id'] == status['request_id']
    ]
    assert states == ['planning', 'succeeded']


def test_poses_face_along_the_direction_of_travel(client):
    _, msg = plan_goal(client, GOAL)
    P = msg_to_path(msg)
    Q = np.array(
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
    np.testing.assert_allclose(np.linalg.norm(Q, axis=1), 1.0, atol=1e-12)
    seg = np.diff(P, axis=0)
    seg = np.vstack([seg, seg[-1:]])  # the last keeps the direction
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    axes = np.array([body_x_axis(q) for q in Q])
    np.testing.assert_allclose(axes, seg, atol=1e-9)


def test_late_subscriber_receives_the_last_path(client):
    _, msg = plan_goal(client, GOAL)
    late = rclpy.create_node('grkoa_late_joiner', context=client.context)
    got = []
    late.create_subscription(
        type(msg), client.name(contract.PATH_TOPIC), got.append, contract.PATH_QOS
    )
    client.executor.add_node(late)
    try:
        assert wait_until(lambda: got, 10.0), 'the latched path did not reach a late joiner'
        assert len(got) == 1
        np.testing.assert_array_equal(msg_to_path(got[0]), msg_to_path(msg))
        assert got[0].header == msg.header
    finally:
        client.executor.remove_node(late)
        late.destroy_node()


def test_cost_has_one_message_per_iteration_and_never_increases(client):
    with parameters(client, Parameter('planner.iterations', value=30)):
        with client.cost_messages() as costs:
            plan_goal(client, GOAL)  # proves the node's writer reaches us
            assert wait_until(lambda: costs, 5.0)
            _settle(costs)
            costs.clear()
            status, _ = plan_goal(client, (90.0, 89.0, 150.0))
            # initialisation + 30 iterations + one after the refinement (plan()'s default)
            n = status['iteration'] + 2
            assert n == 32
            assert wait_until(lambda: len(costs) >= n, 5.0), costs
            time.sleep(0.3)  # nothing more may follow
            assert len(costs) == n
            assert np.all(np.diff(costs) <= 0), costs
            assert costs[-1] == status['best_cost']


def _settle(values, quiet=0.3, timeout=5.0):
    """Wait until a list stops growing for ``quiet`` seconds."""
    last = [len(values), time.monotonic()]

    def still():
        if len(values) != last[0]:
            last[:] = [len(values), time.monotonic()]
        return time.monotonic() - last[1] > quiet

    assert wait_until(still, timeout)


def test_get_plan_returns_the_topic_path_for_the_same_seed(client):
    _, topic = plan_goal(client, GOAL)
    t0 = time.monotonic()
    answer = client.get_plan(pose(START), pose(GOAL))
    latency = time.monotonic() - t0
    assert answer.header.frame_id == 'map'
    np.testing.assert_array_equal(msg_to_path(answer), msg_to_path(topic))
    assert [p.pose.orientation for p in answer.poses] == [p.pose.orientation for p in topic.poses]
    assert latency < 5.0
    # An empty frame_id stands for the node's current start / default goal.
    np.testing.assert_array_equal(msg_to_path(client.get_plan(None, None)), msg_to_path(topic))


def test_get_plan_is_a_query_it_neither_preempts_nor_publishes(client):
    # A long query: a goal sent meanwhile is planned at once, beside it, and only the
    # goal's path reaches planned_path; the query is answered in full.
    since = client.mark()
    with parameters(client, Parameter('planner.iterations', value=600)):
        future = client.get_plan_client.call_async(GetPlan.Request(goal=pose(GOAL)))
        started = client.wait_status(
            lambda s: (
                status_for('planning', GOAL, 'get_plan')(s) and s['iterations_budget'] == 600
            ),
            since,
        )
        assert started
    # The executor still serves parameters (above) and goals while the service waits.
    status, goal_path = plan_goal(client, (92.0, 89.0, 150.0))
    assert not future.done(), 'the query ended before the goal: make it longer'
    assert wait_until(future.done, 60.0)
    answer = future.result().plan
    assert len(answer.poses) == 100 and answer.header.frame_id == 'map'
    done = client.wait_status(
        lambda s: s['request_id'] == started['request_id'] and s['state'] == 'succeeded', since
    )
    assert done and done['iteration'] == 600
    assert not [
        s
        for s in client.statuses_since(since)
        if s['state'] == 'preempted' and s['source'] == 'get_plan'
    ]
    time.sleep(0.3)
    paths = client.paths_since(since)
    assert len(paths) == 1 and ends_at((92.0, 89.0, 150.0))(paths[0][1])


# ---- pre-emption ---------------------------------------------------------------------
def test_new_goal_preempts_and_only_the_latest_path_is_published(client):
    a, b, c = (94.0, 89.0, 150.0), (92.0, 88.0, 150.0), (90.0, 87.0, 150.0)
    since = client.mark()
    set_ok(client, Parameter('planner.iterations', value=SLOW))
    try:
        with client.cost_messages() as costs:
            client.publish_goal(a)
            assert client.wait_status(status_for('planning', a), since)
            # Pre-empt a mid-optimisation: after its first iterations, not during the
            # corridor search that comes before them.
            assert wait_until(lambda: len(costs) >= 3, 30.0), costs
        client.publish_goal(b)
        assert client.wait_status(status_for('preempted', a), since), client.statuses_since(since)
        assert client.wait_status(status_for('planning', b), since)
    finally:
        set_ok(client, Parameter('planner.iterations', value=50))  # from the next plan on
    client.publish_goal(c)
    assert client.wait_status(status_for('preempted', b), since)
    done = client.wait_status(status_for('succeeded', c), since)
    assert done and done['iteration'] == 50
    assert client.wait_path(ends_at(c), since)
    time.sleep(0.3)
    paths = client.paths_since(since)
    assert len(paths) == 1 and ends_at(c)(paths[0][1])
    pre_a = client.wait_status(status_for('preempted', a), since)
    assert 0 < pre_a['iteration'] < SLOW and pre_a['reason']


def test_goals_in_quick_succession_leave_only_the_last(client):
    goals = [(94.0, 80.0 + k, 150.0) for k in range(5)]
    since = client.mark()
    for g in goals:
        client.publish_goal(g)
    assert client.wait_status(status_for('succeeded', goals[-1]), since)
    time.sleep(0.5)
    for g in goals[:-1]:  # each earlier goal ended as preempted or succeeded
        assert client.wait_status(
            lambda s, g=g: status_for('preempted', g)(s) or status_for('succeeded', g)(s),
            since,
            2.0,
        )
    assert ends_at(goals[-1])(client.paths_since(since)[-1][1])


# ---- bad input -------------------------------------------------------------------------
NAN, INF = float('nan'), float('inf')
BAD_GOALS = {
    'x not finite': ((NAN, 50.0, 150.0), 'map', 'position.x=nan'),
    'z infinite': ((50.0, 50.0, INF), 'map', 'position.z=inf'),
    'wrong frame': (GOAL, 'odom', "frame_id is 'odom'"),
    'empty frame': (GOAL, '', 'frame_id is empty'),
    'outside bounds': ((150.0, 50.0, 150.0), 'map', 'x=150 is outside the bounds'),
    'under the terrain': ((52.0, 52.0, 30.0), 'map', 'z=30 is below the terrain'),
    'in the clearance band': (
        (94.0, 89.0, FOREST.terrain_height(94.0, 89.0) + 1.0),
        'map',
        'plus clearance 2',
    ),
    'inside a threat': ((45.0, 31.0, 150.0), 'map', 'inside threat 0'),
    'equal to the start': (START, 'map', 'equals the start'),
}


@pytest.mark.parametrize('case', BAD_GOALS, ids=list(BAD_GOALS))
def test_bad_goal_is_refused_and_the_next_goal_answered(client, planner, case):
    xyz, frame, expected = BAD_GOALS[case]
    since = client.mark()
    client.publish_goal(xyz, frame)
    status = client.wait_status(status_for('rejected', source='goal_pose'), since)
    assert status is not None, client.statuses_since(since)
    assert 'goal_pose' in status['reason'] and expected in status['reason'], status['reason']
    assert planner.wait_log(f'goal_pose refused: {status["reason"]}')
    time.sleep(0.1)
    assert not [s for s in client.statuses_since(since) if s['state'] == 'planning']
    assert not client.paths_since(since)
    _, msg = plan_goal(client, GOAL)
    np.testing.assert_allclose(msg_to_path(msg)[0], START)


@pytest.mark.parametrize(
    'xyz, expected',
    [
        ((52.0, 52.0, 30.0), 'start_pose z=30 is below the terrain'),
        ((10.0, NAN, 50.0), 'start_pose position.y=nan'),
        ((45.0, 30.0, 150.0), 'start_pose (45, 30) is inside threat 0'),
    ],
)
def test_bad_start_is_refused_and_the_previous_start_kept(client, xyz, expected):
    since = client.mark()
    client.publish_start(xyz)
    status = client.wait_status(status_for('rejected', source='start_pose'), since)
    assert status is not None and expected in status['reason'], status
    _, msg = plan_goal(client, GOAL)
    np.testing.assert_allclose(msg_to_path(msg)[0], START)


def test_start_pose_sets_the_start_of_later_plans(client):
    try:
        client.publish_start((15.0, 12.0, 60.0))
        time.sleep(0.2)
        _, msg = plan_goal(client, GOAL)
        np.testing.assert_allclose(msg_to_path(msg)[0], (15.0, 12.0, 60.0))
    finally:
        client.publish_start(START)
        time.sleep(0.2)


@pytest.mark.parametrize('z', [0.0, -5.0])
def test_ground_level_goal_is_lifted_above_the_terrain(client, planner, z):
    goal = (94.0, 89.0, z)
    lifted = FOREST.terrain_height(94.0, 89.0) + 10.0  # goal_height_above_ground
    status, msg = plan_goal(client, goal, z=False)
    assert msg_to_path(msg)[-1, 2] == pytest.approx(lifted)
    assert status['goal'][2] == pytest.approx(lifted)
    assert planner.wait_log(f'goal_pose z={z:g} is at or below ground level: lifted')


def test_refused_get_plan_answers_an_empty_path_with_a_header(client):
    since = client.mark()
    answer = client.get_plan(pose(START), pose((150.0, 50.0, 150.0)))
    assert len(answer.poses) == 0
    assert answer.header.frame_id == 'map' and stamp_seconds(answer.header) > 0
    status = client.wait_status(status_for('rejected', source='get_plan'), since)
    assert status and 'get_plan.goal x=150 is outside the bounds' in status['reason']


def test_infeasible_best_path_is_not_published(client, planner):
    # Two samples make the path the straight start-goal line, which cuts through the
    # hills whatever the optimiser finds: the best path is infeasible.
    with parameters(
        client, Parameter('planner.samples', value=2), Parameter('planner.iterations', value=0)
    ):
        since = client.mark()
        client.publish_goal(GOAL)
        status = client.wait_status(status_for('failed', GOAL), since)
        answer = client.get_plan(None, None)  # ~/get_plan answers an empty path
        assert len(answer.poses) == 0 and answer.header.frame_id == 'map'
        assert client.wait_status(status_for('failed', GOAL, 'get_plan'), since)
    assert status is not None, client.statuses_since(since)
    assert status['feasible'] is False
    assert status['reason'].startswith('best path is infeasible: ')
    assert 'below terrain' in status['reason']
    time.sleep(0.2)
    assert not client.paths_since(since)


# ---- parameters -------------------------------------------------------------------------
def test_valid_parameter_update_applies_from_the_next_plan(client):
    with parameters(
        client,
        Parameter('planner.iterations', value=20),
        Parameter('planner.population', value=12),
    ):
        assert client.get_parameters('planner.iterations', 'planner.population') == [20, 12]
        status, _ = plan_goal(client, GOAL)
        assert status['iteration'] == 20 and status['evaluations'] == 12 * 21
    status, _ = plan_goal(client, GOAL)
    assert status['iteration'] == 50 and status['evaluations'] == 30 * 51


INVALID_UPDATES = {
    'out of range': ([Parameter('planner.population', value=1)], 'planner.population'),
    'wrong type': ([Parameter('uav.clearance', value='high')], 'Wrong parameter type'),
    'hill arrays of unequal length': (
        [Parameter('terrain.hills.x', value=[1.0, 2.0])],
        'terrain.hills arrays must have equal lengths',
    ),
    'negative spread': (
        [Parameter('terrain.hills.spread_x', value=[-1.0] + [9.0] * 11)],
        'terrain.hills.spread_x[0]=-1.0 must be > 0',
    ),
    'needle hill': (
        [Parameter('terrain.hills.spread_x', value=[1e-300] + [9.0] * 11)],
        'terrain.hills.spread_x[0]=1e-300 is narrower than a physical hill; the limit is 0.01',
    ),
    'population beyond the node budget': (
        [Parameter('planner.population', value=20000)],
        'Max: 1000',
    ),
    'unknown algorithm': ([Parameter('planner.algorithm', value='foo')], 'planner.algorithm'),
    'bad hyper-parameter': (
        [Parameter('planner.grkoa.partner_mode', value='nope')],
        'planner.grkoa.partner_mode',
    ),
    'lift below clearance': (
        [Parameter('planner.goal_height_above_ground', value=1.0)],
        'planner.goal_height_above_ground=1 must be >= uav.clearance',
    ),
    'a default start under the terrain': (
        [Parameter('start', value=[10.0, 10.0, 1.0])],
        'start z=1 is below the terrain',
    ),
    'a default goal in a threat': (
        [Parameter('goal', value=[45.0, 30.0, 150.0])],
        'goal (45, 30) is inside threat 0',
    ),
    'bounds reversed': ([Parameter('bounds.min', value=[0.0, 0.0, 300.0])], 'bounds.min z'),
}


@pytest.mark.parametrize('case', INVALID_UPDATES, ids=list(INVALID_UPDATES))
def test_invalid_parameter_update_is_rejected_and_the_scenario_kept(client, case):
    params, expected = INVALID_UPDATES[case]
    names = [p.name for p in params]
    before = client.get_parameters(*names)
    since = client.mark()
    (result,) = client.set_parameters(*params)
    assert not result.successful and expected in result.reason, result.reason
    assert _same(client.get_parameters(*names), before)
    status, msg = plan_goal(client, GOAL)
    assert status['iteration'] == 50 and check_path(FOREST, msg_to_path(msg)).feasible
    # Every refusal is reported on ~/status, also those rclpy makes itself (a wrong type, a
    # value out of the descriptor's range) before the node's validation sees them.
    rejected = client.wait_status(status_for('rejected', source='parameters'), since)
    assert rejected and expected in rejected['reason']


def _same(a, b):
    return all(
        np.array_equal(np.asarray(x), np.asarray(y)) if not isinstance(x, str) else x == y
        for x, y in zip(a, b)
    )


def test_atomic_scenario_change_applies_and_threats_can_be_removed(client):
    arr = Parameter.Type.DOUBLE_ARRAY
    xs, ys, rs = (list(FOREST.threats_x), list(FOREST.threats_y), list(FOREST.threats_radius))
    # A fifth threat at (90, 60): a goal inside it is now refused.
    with parameters(
        client,
        Parameter('threats.x', arr, xs + [90.0]),
        Parameter('threats.y', arr, ys + [60.0]),
        Parameter('threats.radius', arr, rs + [4.0]),
        atomic=True,
    ):
        since = client.mark()
        client.publish_goal((90.0, 61.0, 150.0))
        status = client.wait_status(status_for('rejected', source='goal_pose'), since)
        assert status and 'inside threat 4' in status['reason']
    # No threats at all (explicitly typed empty arrays): the old threat 0 is open sky.
    with parameters(
        client,
        Parameter('threats.x', arr, []),
        Parameter('threats.y', arr, []),
        Parameter('threats.radius', arr, []),
        atomic=True,
    ):
        plan_goal(client, (45.0, 30.0, 150.0))
    since = client.mark()
    client.publish_goal((45.0, 30.0, 150.0))  # restored: refused again
    assert client.wait_status(status_for('rejected', source='goal_pose'), since)


def test_setting_the_start_parameter_moves_the_start(client):
    with parameters(client, Parameter('start', value=[12.0, 10.0, 55.0])):
        _, msg = plan_goal(client, GOAL)
        np.testing.assert_allclose(msg_to_path(msg)[0], (12.0, 10.0, 55.0))
    _, msg = plan_goal(client, GOAL)
    np.testing.assert_allclose(msg_to_path(msg)[0], START)


def test_every_parameter_is_described(client, planner):
    node = client.node
    lister = node.create_client(ListParameters, client.name('~/list_parameters'))
    describer = node.create_client(DescribeParameters, client.name('~/describe_parameters'))
    try:
        assert lister.wait_for_service(10.0) and describer.wait_for_service(10.0)
        names = client.call(lister, ListParameters.Request()).result.names
        ours = [n for n in names if n != 'use_sim_time' and not n.startswith('qos_')]
        for required in (
            'terrain.hills.x',
            'threats.radius',
            'uav.clearance',
            'bounds.min',
            'start',
            'goal',
            'frame_id',
            'planner.algorithm',
            'planner.seed',
            'planner.goal_height_above_ground',
            'planner.grkoa.mu0',
            'planner.pso.c1',
            'planner.woa.b',
            'planner.koa.Tc',
            'cost.penalty',
        ):
            assert required in ours
        described = client.call(describer, DescribeParameters.Request(names=ours))
        for d in described.descriptors:
            assert d.description, d.name
            scalar = d.type in (ParameterType.PARAMETER_INTEGER, ParameterType.PARAMETER_DOUBLE)
            assert not scalar or d.integer_range or d.floating_point_range, d.name
    finally:
        node.destroy_client(lister)
        node.destroy_client(describer)


def test_describe_shows_the_true_limits_of_the_settings(client, planner):
    """ros2 param describe's data: ranges and allowed values generated from settings.py."""
    node = client.node
    describer = node.create_client(DescribeParameters, client.name('~/describe_parameters'))
    try:
        assert describer.wait_for_service(10.0)
        names = [
            'planner.grkoa.levy_beta',
            'planner.grkoa.partner_mode',
            'planner.population',
            'planner.koa.update_order',
            'cost.penalty',
        ]
        got = {
            d.name: d
            for d in client.call(describer, DescribeParameters.Request(names=names)).descriptors
        }
        beta = got['planner.grkoa.levy_beta']
        r = beta.floating_point_range[0]
        assert (r.from_value, r.to_value) == (0.0, 2.0)
        assert beta.additional_constraints == 'in (0, 2)'
        assert got['planner.grkoa.partner_mode'].additional_constraints == 'one of single, mean'
        assert (
            got['planner.koa.update_order'].additional_constraints == 'one of snapshot, sequential'
        )
        pop = got['planner.population'].integer_range[0]
        assert (pop.from_value, pop.to_value) == (2, 1000)  # the node's budget
        assert got['cost.penalty'].additional_constraints == '> 0'
        assert got['cost.penalty'].floating_point_range[0].from_value == 0.0
    finally:
        node.destroy_client(describer)


# ---- in-process: a goal during shutdown ---------------------------------------------------
def test_goal_during_shutdown_is_refused_without_error(ros_domain, capfd):
    from grkoa_planner.ros.node import PlannerNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        node = PlannerNode(context=context, namespace='shutdown_test')
        node.shutdown()
        node._inputs.on_goal(pose(GOAL))  # the subscription's callback
        assert not node._plans.worker.is_alive()
        node.destroy_node()
    finally:
        context.try_shutdown()
    err = capfd.readouterr().err
    assert 'goal_pose refused: goal_pose arrived during shutdown' in err, err


# ---- process lifetime: own nodes, own namespaces -------------------------------------------
def _ros_args(namespace, *extra):
    return ['-r', f'__ns:=/{namespace}', *extra]


def test_signal_to_an_idle_node_exits_0_within_2_s(ros_domain):
    # An idle node's executor waits up to spin.IDLE_SPIN_PERIOD (5 s) at a time; the signal
    # ends the wait (a guard condition), else the next /diagnostics repeat (1 s) would.
    with NodeProcess(_ros_args('idle')) as proc:
        c = PlannerClient(ros_domain, namespace='idle')
        try:
            assert c.wait_for_planner(), proc.log()
        finally:
            c.close()
        time.sleep(0.3)
        t0 = time.monotonic()
        proc.signal(signal.SIGINT)
        code = proc.wait(10.0)
        elapsed = time.monotonic() - t0
        assert code == 0, proc.log()
        assert elapsed < budget(2.0), f'{elapsed:.2f} s'


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_during_a_plan_exits_0_within_2_s(ros_domain, sig):
    ns = f'sig{int(sig)}'
    with NodeProcess(_ros_args(ns, '-p', f'planner.iterations:={SLOW}', *EVERY_ITERATION)) as proc:
        c = PlannerClient(ros_domain, namespace=ns)
        try:
            assert c.wait_for_planner(), proc.log()
            since = c.mark()
            c.publish_goal(GOAL)
            assert c.wait_status(status_for('planning', GOAL), since), proc.log()
            time.sleep(0.3)  # well into the plan
            t0 = time.monotonic()
            proc.signal(sig)
            code = proc.wait(5.0)
            elapsed = time.monotonic() - t0
        finally:
            c.close()
        log = proc.log()
        assert code == 0, log
        assert elapsed < budget(2.0), f'{elapsed:.2f} s'
        assert 'Traceback' not in log and '[ERROR]' not in log, log
        # Nothing but log lines: no rcl complaint about /rosout after the context went down.
        assert all(line.startswith('[') for line in log.splitlines() if line.strip()), log
        assert 'abandoned: shutting down' in log


def _start_and_exit(ros_domain, ns, *args, timeout=120.0):  # a hang guard, not a bound
    cmd = [sys.executable, '-m', 'grkoa_planner.node', '--ros-args', *_ros_args(ns, *args)]
    return subprocess.run(
        cmd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=dict(os.environ),
        stdin=subprocess.DEVNULL,
    )


STARTUP_ERRORS = {
    'hill arrays of unequal length': (['-p', 'terrain.hills.x:=[1.0]'], 'terrain.hills.x has 1'),
    'population out of range': (['-p', 'planner.population:=1'], 'planner.population'),
    'integer for a double': (['-p', 'uav.diameter:=1'], "parameter 'uav.diameter'"),
    'unknown algorithm': (['-p', 'planner.algorithm:=foo'], "planner.algorithm='foo'"),
    'threat arrays of unequal length': (
        ['-p', 'threats.x:=[1.0]'],
        'threats arrays must have equal lengths',
    ),
    'lift below clearance': (
        ['-p', 'planner.goal_height_above_ground:=0.5'],
        'planner.goal_height_above_ground=0.5',
    ),
}


@pytest.mark.parametrize('case', STARTUP_ERRORS, ids=list(STARTUP_ERRORS))
def test_invalid_startup_parameters_exit_nonzero_naming_the_parameter(ros_domain, case):
    args, expected = STARTUP_ERRORS[case]
    run = _start_and_exit(ros_domain, 'bad', *args)
    out = run.stdout + run.stderr
    assert run.returncode != 0, out
    assert 'invalid parameters' in out and expected in out, out
    assert 'Traceback' not in out, out


def _params_file(source, **changes):
    """Copy a bundled scenario file under the wildcard node key (for namespaces)."""
    with open(config_path(source), encoding='utf-8') as fh:
        params = next(iter(yaml.safe_load(fh).values()))['ros__parameters']
    params.update(changes)
    fh = tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False)
    with fh:
        yaml.safe_dump({'/**': {'ros__parameters': params}}, fh)
    return fh.name


@pytest.mark.parametrize(
    'source, expected',
    [
        ('simple_forest.yaml', 'ready: 5 hills, 0 threats'),  # threats left out: none
        ('complex_forest.yaml', 'ready: 12 hills, 4 threats'),
    ],
)
def test_params_file_sets_the_scenario_and_absent_threats_mean_none(ros_domain, source, expected):
    path = _params_file(source)
    try:
        with NodeProcess(_ros_args('files', '--params-file', path)) as proc:
            assert proc.wait_log('ready:', 20.0), proc.log()
            assert expected in proc.log()
    finally:
        os.unlink(path)


def test_defaults_are_the_complex_forest(planner):
    assert planner.wait_log('ready:', 20.0)
    assert "ready: 12 hills, 4 threats, frame 'map', grkoa N=30 K=50" in planner.log()


def test_worker_thread_keeps_the_executor_responsive(client):
    # While a slow plan runs, the parameter services answer quickly.
    with parameters(client, Parameter('planner.iterations', value=SLOW)):
        since = client.mark()
        client.publish_goal(GOAL)
        assert client.wait_status(status_for('planning', GOAL), since)
        t0 = time.monotonic()
        for _ in range(5):
            client.get_parameters('planner.iterations')
        assert (time.monotonic() - t0) / 5 < 0.5
    plan_goal(client, GOAL)  # pre-empts the slow plan
