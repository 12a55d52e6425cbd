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
The node's safety rules over real Fast DDS, each test with a node process of its own.

- whatever is on planned_path is feasible in the current world: a plan whose world changed
  while it ran is re-checked and dropped; the latched path is re-checked on every world
  change and withdrawn (an empty Path) when it is no longer feasible;
- ~/get_plan is a query, answered at SIGINT; every request gets an answer (BUSY beyond the
  queue);
- no silent fallback to the built-in scenario; an unknown override stops the node;
- a world change is applied wherever the start is; goals from a start inside a threat
  are refused;
- hostile parameter sets are refused with a code, the node lives on.
"""

import contextlib
import os
import re
import tempfile
import time

from conftest import budget, EVERY_ITERATION
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner import errors
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import node_in_process, NodeProcess, wait_until
from grkoa_planner.world.scenario import Scenario
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

SEED = 7
GOAL = (94.0, 89.0, 150.0)
FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
ARR = Parameter.Type.DOUBLE_ARRAY


@contextlib.contextmanager
def own_node(ros_domain, ns, *args):
    """Run a planner process in namespace ``ns``; yield it and a client of it."""
    with NodeProcess(
        ['-r', f'__ns:=/{ns}', '-p', f'planner.seed:={SEED}', *EVERY_ITERATION, *args]
    ) as proc:
        c = PlannerClient(ros_domain, namespace=ns)
        try:
            assert c.wait_for_planner(), proc.log()
            yield proc, c
        finally:
            c.close()
        assert getattr(proc, 'stopped_by_test', False) or proc.proc.poll() is None, (
            'the node died; its log:\n' + proc.log()
        )


def with_state(state, source=None):
    return lambda s: s['state'] == state and (source is None or s['source'] == source)


def threats_plus(x, y, r):
    return [
        Parameter('threats.x', ARR, list(FOREST.threats_x) + [x]),
        Parameter('threats.y', ARR, list(FOREST.threats_y) + [y]),
        Parameter('threats.radius', ARR, list(FOREST.threats_radius) + [r]),
    ]


def crossing_threat(P):
    """Return a small threat centred on a path's middle sample, clear of its ends."""
    x, y = P[len(P) // 2, :2]
    return float(x), float(y), 2.0


# ---- whatever is on planned_path is feasible in the current world ------------------------
def test_a_plan_whose_world_changed_is_dropped_and_the_latched_path_withdrawn(ros_domain):
    # Without re-planning (planner.replan_on_change never): the rule alone, that nothing
    # the current world blocks stays on planned_path. test_node_world.py re-plans.
    with own_node(
        ros_domain,
        'world',
        '-p',
        'planner.iterations:=400',
        '-p',
        'planner.replan_on_change:=never',
    ) as (proc, c):
        since = c.mark()
        c.publish_goal(GOAL)
        first = c.wait_status(with_state('succeeded'), since, 60.0)
        assert first, c.statuses_since(since)
        assert c.wait_path(lambda m: len(m.poses) > 0, since)
        P = msg_to_path(c.paths_since(since)[-1][1])
        # The same request again (same seed: the same path) while a threat appears on it.
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(with_state('planning'), since)
        result = c.set_parameters(*threats_plus(*crossing_threat(P)), atomic=True)
        assert result.successful, result.reason
        withdrawn = c.wait_status(with_state('withdrawn'), since, 10.0)
        assert withdrawn and withdrawn['code'] == errors.WORLD_CHANGED
        assert 'threat 4' in withdrawn['reason']
        dropped = c.wait_status(with_state('failed'), since, 60.0)
        assert dropped, c.statuses_since(since)
        assert dropped['code'] == errors.WORLD_CHANGED and dropped['feasible'] is False
        time.sleep(0.3)
        paths = [m for _, m in c.paths_since(since)]
        # Only the withdrawal: an empty path in the same frame with a fresh stamp.
        assert len(paths) == 1 and len(paths[0].poses) == 0
        assert paths[0].header.frame_id == 'map'
        # A late subscriber gets the empty path, not the stale one.
        late = []
        sub = c.node.create_subscription(
            Path, c.name(contract.PATH_TOPIC), late.append, contract.PATH_QOS
        )
        try:
            assert wait_until(lambda: late, 10.0)
            assert len(late[-1].poses) == 0
        finally:
            c.node.destroy_subscription(sub)


def test_a_world_change_that_leaves_the_path_feasible_keeps_it(ros_domain):
    with own_node(ros_domain, 'keep') as (proc, c):
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(with_state('succeeded'), since, 30.0)
        since = c.mark()
        # A threat far from any path: in a corner, clear of start and goal.
        result = c.set_parameters(*threats_plus(95.0, 5.0, 2.0), atomic=True)
        assert result.successful, result.reason
        time.sleep(0.5)
        assert not c.wait_status(with_state('withdrawn'), since, 0.5)
        assert not c.paths_since(since)


def test_a_threat_over_the_live_start_is_applied_and_goals_are_refused(ros_domain):
    # The world is a fact: obstacle news is never refused for where the start is. The
    # change applies, the latched path that now starts in the threat is withdrawn,
    # ~/status says why, and goals are refused until the start moves out.
    with own_node(ros_domain, 'livestart') as (proc, c):
        c.publish_start((15.0, 12.0, 60.0))
        assert proc.wait_log('start set to (15, 12, 60)')
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(with_state('succeeded'), since, 30.0)
        since = c.mark()
        result = c.set_parameters(*threats_plus(15.0, 14.0, 3.0), atomic=True)
        assert result.successful, result.reason
        assert list(c.get_parameters('threats.x')[0])[-1] == 15.0
        blocked = c.wait_status(with_state('blocked', 'world'), since)
        assert blocked and blocked['code'] == errors.START_IN_THREAT, c.statuses_since(since)
        assert 'current start (15, 12, 60) is not valid' in blocked['reason']
        assert 'inside threat 4' in blocked['reason']
        assert c.wait_status(with_state('withdrawn'), since)
        since = c.mark()
        c.publish_goal(GOAL)
        refused = c.wait_status(with_state('rejected', 'goal_pose'), since)
        assert refused and refused['code'] == errors.START_IN_THREAT
        assert (
            'inside threat 4' in refused['reason'] and 'until the start moves' in refused['reason']
        )
        assert not c.paths_since(since)
        # The start moves out (a stream's later starts log at DEBUG: set it by parameter):
        # goals plan again, in the new world.
        (moved,) = c.set_parameters(Parameter('start', ARR, [15.0, 30.0, 60.0]))
        assert moved.successful, moved.reason
        since = c.mark()
        c.publish_goal(GOAL)
        done = c.wait_status(with_state('succeeded'), since, 30.0)
        assert done and np.allclose(done['start'], (15.0, 30.0, 60.0))
        assert done['world'] >= 1


# ---- get_plan is a query; every request is answered --------------------------------------
def test_a_waiting_get_plan_is_answered_at_sigint(ros_domain):
    with own_node(ros_domain, 'sigint', '-p', 'planner.iterations:=10000000') as (proc, c):
        since = c.mark()
        future = c.get_plan_client.call_async(GetPlan.Request(goal=pose(GOAL)))
        assert c.wait_status(with_state('planning', 'get_plan'), since)
        t0 = time.monotonic()
        proc.signal(2)
        assert wait_until(future.done, 5.0), proc.log()
        assert time.monotonic() - t0 < budget(2.0)
        assert len(future.result().plan.poses) == 0
        proc.stopped_by_test = True
        assert proc.wait(5.0) == 0, proc.log()


def test_every_get_plan_is_answered_busy_beyond_the_queue(ros_domain):
    n = 3 * contract.GET_PLAN_QUEUE
    # The queue is what is tested, not the plans: the paper's mode, a tenth of the CPU.
    paper = ('-p', 'planner.refine:=false', '-p', 'planner.seeding:=random')
    with own_node(ros_domain, 'busy', '-p', 'planner.iterations:=100', *paper) as (proc, c):
        since = c.mark()
        futures = [
            c.get_plan_client.call_async(GetPlan.Request(goal=pose(GOAL))) for _ in range(n)
        ]
        # Every call is answered: planned, BUSY at once, or (on a slow machine, where a
        # query plans longer than GET_PLAN_PATIENCE while others wait) stopped and answered
        # empty. How many of each depends on the machine's speed; the sum does not.
        assert wait_until(lambda: all(f.done() for f in futures), 300.0), (
            f'{sum(f.done() for f in futures)} of {n} answered'
        )
        planned = [f for f in futures if len(f.result().plan.poses)]
        # Why each answer was given is counted in the node's log, which keeps every line: a
        # burst of ~32 BUSY statuses can overrun a subscriber's queue (STATUS_QOS keeps 10).

        def lines(pattern):
            return re.findall(pattern, proc.log())

        busy = lines(r'get_plan refused: busy: ')
        accepted = lines(r'request \d+ \(get_plan\): ')
        assert len(busy) + len(accepted) == n, (len(busy), len(accepted), n)
        assert contract.GET_PLAN_QUEUE <= len(accepted) < n, (len(accepted), n)
        # The outcome lines follow the answers closely: wait for all of them.
        assert wait_until(
            lambda: len(lines(r'request \d+ (?:succeeded|preempted)')) >= len(accepted), 30.0
        ), proc.log()
        succeeded = lines(r'request \d+ succeeded')
        stopped = lines(r'request \d+ preempted: [^\n]*')
        assert len(planned) == len(succeeded) >= 1, (len(planned), len(succeeded))
        assert all('while other get_plan requests waited' in line for line in stopped), stopped
        assert len(planned) + len(stopped) == len(accepted), (
            len(planned),
            len(stopped),
            len(accepted),
        )
        # What did arrive on ~/status agrees with the log.
        statuses = [s for s in c.statuses_since(since) if s['source'] == 'get_plan']
        assert all(s['code'] == errors.BUSY for s in statuses if s['state'] == 'rejected')
        assert sum(s['state'] == 'succeeded' for s in statuses) <= len(succeeded)


# ---- startup: no silent built-in scenario ----------------------------------------------------
def _write(params, key='/**'):
    fh = tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False)
    with fh:
        yaml.safe_dump({key: {'ros__parameters': params}}, fh)
    return fh.name


def _forest_params(**changes):
    with open(config_path('simple_forest.yaml'), encoding='utf-8') as fh:
        params = next(iter(yaml.safe_load(fh).values()))['ros__parameters']
    params.update(changes)
    return params


def test_require_scenario_refuses_to_start_without_one(ros_domain):
    wrong_key = _write(_forest_params(), key='uav1_planner')  # keyed to another node
    try:
        for args in (
            ['-p', 'require_scenario:=true'],
            ['-p', 'require_scenario:=true', '--params-file', wrong_key],
        ):
            with NodeProcess(['-r', '__ns:=/req', *args]) as proc:
                code = proc.wait(30.0)
                log = proc.log()
            assert code == 1, log
            assert errors.MISSING_PARAMETER in log and 'require_scenario' in log, log
            assert 'Traceback' not in log
    finally:
        os.unlink(wrong_key)


def test_a_misspelt_key_stops_the_node_unless_strict_parameters_is_false(ros_domain):
    misspelt = _write(_forest_params(**{'uav.clearence': 3.0}))
    try:
        with NodeProcess(['-r', '__ns:=/keys', '--params-file', misspelt]) as proc:
            code = proc.wait(30.0)
            log = proc.log()
        assert code == 1, log
        assert 'uav.clearence (did you mean uav.clearance?)' in log, log
        assert errors.UNKNOWN_PARAMETER in log and 'Traceback' not in log, log
        assert 'ready:' not in log
        with NodeProcess(
            ['-r', '__ns:=/keys', '--params-file', misspelt, '-p', 'strict_parameters:=false']
        ) as proc:
            assert proc.wait_log('ready:', 30.0), proc.log()
            assert 'uav.clearence (did you mean uav.clearance?)' in proc.log()
            assert 'NO SCENARIO GIVEN' not in proc.log()
    finally:
        os.unlink(misspelt)


def test_a_start_under_the_terrain_at_start_up_is_reported_and_goals_refused(ros_domain):
    with own_node(ros_domain, 'badstart', '-p', 'start:=[52.0, 52.0, 30.0]') as (proc, c):
        assert proc.wait_log('at start-up: the current start (52, 52, 30) is not valid'), (
            proc.log()
        )
        since = c.mark()
        c.publish_goal(GOAL)
        refused = c.wait_status(with_state('rejected', 'goal_pose'), since)
        assert refused and refused['code'] == errors.START_BELOW_TERRAIN, refused


def test_built_in_fallback_warns(ros_domain):
    with NodeProcess(['-r', '__ns:=/fallback']) as proc:
        assert proc.wait_log('NO SCENARIO GIVEN', 30.0), proc.log()
        assert '[WARN]' in [line for line in proc.log().splitlines() if 'ready:' in line][0]


# ---- hostile parameters ---------------------------------------------------------------------
HOSTILE = {
    'population 20000': ([Parameter('planner.population', value=20000)], None),
    'samples 1e6': ([Parameter('planner.samples', value=1_000_000)], None),
    'a 200 km box': ([Parameter('bounds.max', ARR, [2e5, 2e5, 250.0])], errors.RESOURCE_LIMIT),
    'a 1e300 box': ([Parameter('bounds.max', ARR, [1e300, 100.0, 250.0])], errors.RESOURCE_LIMIT),
    'spread 1e-300': (
        [Parameter('terrain.hills.spread_x', ARR, [1e-300] * 12)],
        errors.RESOURCE_LIMIT,
    ),
    '10000 hills': (
        [
            Parameter(f'terrain.hills.{k}', ARR, [50.0] * 10000)
            for k in ('x', 'y', 'height', 'spread_x', 'spread_y')
        ],
        errors.RESOURCE_LIMIT,
    ),
    'a start of 2 numbers': ([Parameter('start', ARR, [10.0, 10.0])], None),
    'waypoints then samples': (
        [Parameter('planner.waypoints', value=100), Parameter('planner.samples', value=10000)],
        errors.RESOURCE_LIMIT,
    ),
}


def test_hostile_parameters_are_refused_within_1_s_with_a_code(ros_domain):
    with own_node(ros_domain, 'hostile') as (proc, c):
        before = c.get_parameters('bounds.max', 'planner.population', 'planner.samples')
        for case, (params, code) in HOSTILE.items():
            since = c.mark()
            t0 = time.monotonic()
            result = c.set_parameters(*params, atomic=True)
            elapsed = time.monotonic() - t0
            assert not result.successful, case
            assert 'array(' not in result.reason, result.reason  # no Python reprs
            assert elapsed < budget(1.0), f'{case}: {elapsed:.2f} s'
            refused = c.wait_status(with_state('rejected', 'parameters'), since)
            assert refused, case
            assert refused['code'] == (code or errors.INVALID_PARAMETER), (case, refused)
            assert proc.proc.poll() is None, proc.log()
        after = c.get_parameters('bounds.max', 'planner.population', 'planner.samples')
        assert [list(np.atleast_1d(v)) for v in after] == [list(np.atleast_1d(v)) for v in before]
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(with_state('succeeded'), since, 30.0)


def test_declared_ranges_are_the_budget(ros_domain):
    from grkoa_planner.limits import PARAMETER_CAPS
    from grkoa_planner.ros.parameters import declarations

    ranges = {
        name: d.integer_range[0].to_value for name, _, d in declarations() if d.integer_range
    }
    for name in ('planner.population', 'planner.waypoints', 'planner.samples'):
        assert ranges[name] == PARAMETER_CAPS[name]


def test_a_file_beyond_the_budget_is_refused_at_startup_without_a_traceback(ros_domain):
    path = _write(_forest_params(**{'bounds.max': [2e5, 2e5, 250.0]}))
    try:
        with NodeProcess(['-r', '__ns:=/bigfile', '--params-file', path]) as proc:
            code = proc.wait(30.0)
            log = proc.log()
        assert code == 1, log
        assert errors.RESOURCE_LIMIT in log and 'bounds.max' in log, log
        assert 'Traceback' not in log and 'MemoryError' not in log
    finally:
        os.unlink(path)


# ---- a world's costly set-up runs off the executor -----------------------------------------
def test_a_new_world_is_set_up_off_the_executor_which_keeps_serving(ros_domain, monkeypatch):
    # In-process, with real rclpy over DDS: the node's executor spins on a thread of the
    # test's, and the terrain curvature bound (the costly set-up of a world) is held on
    # the set-up thread until the test releases it. Meanwhile the executor must answer a
    # parameter query and take a goal, and it must never compute a bound itself.
    from functools import cached_property
    import threading

    original = Scenario.__dict__['curvature_bound'].func
    computed, hold, release = [], threading.Event(), threading.Event()

    def held(scenario):
        name = threading.current_thread().name
        computed.append(name)
        if hold.is_set() and name == 'grkoa_planner_setup':
            release.wait(30.0)
        return original(scenario)

    bound = cached_property(held)
    bound.__set_name__(Scenario, 'curvature_bound')
    monkeypatch.setattr(Scenario, 'curvature_bound', bound)

    overrides = [Parameter('planner.seed', value=SEED), Parameter('planner.iterations', value=30)]
    with node_in_process(ros_domain, 'setup_off_executor', overrides):
        _set_up_off_the_executor(ros_domain, computed, hold, release)


def _set_up_off_the_executor(ros_domain, computed, hold, release):
    c = PlannerClient(ros_domain, namespace='setup_off_executor')
    try:
        assert c.wait_for_planner()
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(with_state('succeeded'), since, 60.0), c.statuses_since(since)
        # A new terrain: one hill higher. Its bound is computed on the set-up thread, held.
        hold.set()
        heights = list(FOREST.hills_height)
        heights[0] += 1.0
        future = c.set_client.call_async(
            SetParameters.Request(
                parameters=[Parameter('terrain.hills.height', ARR, heights).to_parameter_msg()]
            )
        )
        assert wait_until(lambda: 'grkoa_planner_setup' in computed, 10.0), computed
        # The executor is free: a query is answered with the old world, a goal is taken.
        assert c.get_parameters('terrain.hills.height')[0][0] == FOREST.hills_height[0]
        since = c.mark()
        c.publish_goal((92.0, 88.0, 150.0))
        assert c.wait_status(with_state('succeeded'), since, 60.0), c.statuses_since(since)
        assert not future.done()
        release.set()
        assert wait_until(future.done, 10.0)
        assert all(r.successful for r in future.result().results), future.result()
        assert c.get_parameters('terrain.hills.height')[0][0] == heights[0]
        # The latched path was re-checked in the new world with the bound set up for it.
        assert computed.count('grkoa_planner_setup') == 1, computed
        assert 'test_executor' not in computed, computed
        # A threat-only change keeps the terrain: its bound is reused, not computed again.
        n = len(computed)
        result = c.set_parameters(*threats_plus(95.0, 5.0, 2.0), atomic=True)
        assert result.successful, result.reason
        assert len(computed) == n, computed[n:]
    finally:
        release.set()
        c.close()
