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
The node in a live world, over real Fast DDS.

- every world parameter changed at run time is seen by the next plan (the set of world
  parameters is derived from the scenario's table, so none can be forgotten);
- hill threats switched on at run time keep the next path out of them, by the stress
  suite's independent checker;
- a running plan is not restarted by a world change: it finishes, is judged in the world
  of that moment, published if feasible, re-planned if not.
"""

import contextlib
import os

from conftest import EVERY_ITERATION
from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.path.cost import check_path
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient, TERMINAL_STATES
from grkoa_planner.ros.launching import node_in_process, NodeProcess, wait_until
from grkoa_planner.world.scenario import PARAMETERS_BY_NAME, Scenario, WORLD_NAMES
import numpy as np
import pytest
from rclpy.parameter import Parameter
from stress.feasibility import World

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

SEED = 7
GOAL = (94.0, 89.0, 150.0)
FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
SIMPLE = config_path('simple_forest.yaml')
SITE_TIF = os.path.join(os.path.dirname(config_path('site_grid.yaml')), 'site_grid.tif')
ARR = Parameter.Type.DOUBLE_ARRAY


def _nudged(values, i=0, by=0.5):
    out = [float(v) for v in values]
    out[i] += by
    return out


# One valid change of every world parameter of the complex forest, applied in this order
# (hill threats are switched on before their radius scale changes). The start (10, 10, 50)
# and the goal stay valid in every world on the way.
CHANGES = [
    ('frame_id', 'odom'),
    ('bounds.min', [0.0, 0.0, 5.0]),
    ('bounds.max', [100.0, 100.0, 240.0]),
    ('terrain.hills.x', _nudged(FOREST.hills_x, 3)),
    ('terrain.hills.y', _nudged(FOREST.hills_y, 3)),
    ('terrain.hills.height', _nudged(FOREST.hills_height, 3, 2.0)),
    ('terrain.hills.spread_x', _nudged(FOREST.hills_spread_x, 3)),
    ('terrain.hills.spread_y', _nudged(FOREST.hills_spread_y, 3)),
    ('threats.x', _nudged(FOREST.threats_x, 0)),
    ('threats.y', _nudged(FOREST.threats_y, 0)),
    ('threats.radius', _nudged(FOREST.threats_radius, 0, -0.5)),
    ('threats.from_hills', True),
    ('threats.hill_radius_scale', 0.6),
    ('uav.diameter', 1.5),
    ('uav.safety_margin', 4.0),
    ('uav.clearance', 2.5),
    ('uav.max_height_agl', 220.0),
    # The raster's settings are held with hill terrain too; the last change switches to it.
    ('terrain.grid.offset', 1.0),
    ('terrain.grid.nodata', 'fill'),
    ('terrain.grid.resolution', [2.0, 2.0]),
    ('terrain.grid.origin', [1.0, 1.0]),
    ('terrain.grid.canopy_file', 'none.tif'),
    ('terrain.grid.file', SITE_TIF),
    ('terrain.source', 'grid'),
]
# What must change with a switch to the site's raster: no hills, no canopy, its box, and a
# start and goal above it (the site's own).
SITE_WORLD = Scenario.from_yaml(config_path('site_grid.yaml'))
# (A request that names terrain.source is a new world: what it leaves out takes its start-up
# value, as `ros2 param load` of a site's file would.)
WITH = {
    'terrain.source': [
        Parameter('terrain.grid.file', value=SITE_TIF),
        Parameter('bounds.min', ARR, [float(v) for v in SITE_WORLD.bounds_min]),
        Parameter('bounds.max', ARR, [float(v) for v in SITE_WORLD.bounds_max]),
        Parameter('start', ARR, [float(v) for v in SITE_WORLD.start]),
        Parameter('goal', ARR, [float(v) for v in SITE_WORLD.goal]),
        Parameter('threats.x', ARR, [float(v) for v in SITE_WORLD.threats_x]),
        Parameter('threats.y', ARR, [float(v) for v in SITE_WORLD.threats_y]),
        Parameter('threats.radius', ARR, [float(v) for v in SITE_WORLD.threats_radius]),
        Parameter('uav.clearance', value=float(SITE_WORLD.clearance)),
        Parameter('uav.max_height_agl', value=float(SITE_WORLD.max_height_agl)),
    ]
}


def _field(scenario, name):
    value = getattr(scenario, PARAMETERS_BY_NAME[name].field)
    return value if isinstance(value, (str, bool)) else np.asarray(value, dtype=float)


def test_the_changes_cover_every_world_parameter():
    assert {name for name, _ in CHANGES} == WORLD_NAMES


@contextlib.contextmanager
def in_process_node(ros_domain, namespace, overrides, monkeypatch):
    """Run a PlannerNode in this process; record the scenario each ``plan`` call gets."""
    from grkoa_planner.ros import plans as plans_module

    seen = []
    original = plans_module.plan

    def recording(scenario, **kwargs):
        seen.append(scenario)
        return original(scenario, **kwargs)

    monkeypatch.setattr(plans_module, 'plan', recording)
    with node_in_process(ros_domain, namespace, overrides):
        client = PlannerClient(ros_domain, namespace=namespace)
        try:
            assert client.wait_for_planner()
            yield client, seen
        finally:
            client.close()


def test_every_world_parameter_changed_at_run_time_reaches_the_next_plan(ros_domain, monkeypatch):
    # The paper's planner at a tiny budget: what is checked is the world each plan gets.
    overrides = [
        Parameter('planner.seed', value=SEED),
        Parameter('planner.iterations', value=5),
        Parameter('planner.refine', value=False),
        Parameter('planner.seeding', value='random'),
    ]
    with in_process_node(ros_domain, 'every_world', overrides, monkeypatch) as (c, seen):
        for name, value in CHANGES:
            before = len(seen)
            kind = ARR if isinstance(value, list) else None
            result = c.set_parameters(
                Parameter(name, kind, value) if kind else Parameter(name, value=value),
                *WITH.get(name, ()),
                atomic=True,
            )
            assert result.successful, (name, result.reason)
            since = c.mark()
            path = c.get_plan(None, None, timeout=120.0)  # its own start and default goal
            assert wait_until(lambda: len(seen) > before, 60.0), name
            planned = _field(seen[-1], name)
            if isinstance(value, (str, bool)):
                assert planned == value, name
            else:
                np.testing.assert_array_equal(planned, value, err_msg=name)
            assert path.header.frame_id == _field(seen[-1], 'frame_id'), name
            status = c.wait_status(
                lambda s: s['source'] == 'get_plan' and s['state'] in ('succeeded', 'failed'),
                since,
                30.0,
            )
            assert status is not None, name
            if status['state'] == 'succeeded':
                assert check_path(seen[-1], msg_to_path(path)).feasible, name


def test_hill_threats_switched_on_at_run_time_keep_the_next_path_out(ros_domain):
    world = World.from_file(SIMPLE)
    with NodeProcess(
        ['-r', '__ns:=/from_hills', '--params-file', SIMPLE, '-p', f'planner.seed:={SEED}']
    ) as proc:
        c = PlannerClient(ros_domain, namespace='from_hills')
        try:
            assert c.wait_for_planner(), proc.log()
            since = c.mark()
            c.publish_goal(world.params['goal'])
            assert c.wait_status(lambda s: s['state'] == 'succeeded', since, 60.0)
            before = msg_to_path(c.wait_path(lambda m: len(m.poses) > 0, since, 10.0))
            hills = World({**world.params, 'threats.from_hills': True})
            assert not hills.check(before).ok  # the paper's threats cross it
            since = c.mark()
            (result,) = c.set_parameters(Parameter('threats.from_hills', value=True))
            assert result.successful, result.reason
            # The latched path crosses the hill threats now: it is withdrawn and re-planned.
            assert c.wait_path(lambda m: len(m.poses) == 0, since, 10.0) is not None
            since = c.mark()
            c.publish_goal(world.params['goal'])
            status = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] in ('succeeded', 'failed'),
                since,
                60.0,
            )
            assert status is not None, c.statuses_since(since)
            for _, msg in c.paths_since(since):
                if msg.poses:
                    verdict = hills.check(msg_to_path(msg))
                    assert verdict.ok, verdict.problems[:3]
        finally:
            c.close()


def test_a_harmless_world_change_does_not_restart_a_running_plan(ros_domain):
    with NodeProcess(
        ['-r', '__ns:=/harmless', '-p', f'planner.seed:={SEED}', '-p', 'planner.iterations:=2000']
        + list(EVERY_ITERATION)
    ) as proc:
        c = PlannerClient(ros_domain, namespace='harmless')
        try:
            assert c.wait_for_planner(), proc.log()
            since = c.mark()
            c.publish_goal(GOAL)
            assert c.wait_status(lambda s: s['state'] == 'planning', since, 10.0)
            # Changes far from any path, while the plan runs: none may restart it.
            for k in range(5):
                result = c.set_parameters(
                    Parameter('threats.x', ARR, list(FOREST.threats_x) + [95.0]),
                    Parameter('threats.y', ARR, list(FOREST.threats_y) + [5.0]),
                    Parameter(
                        'threats.radius', ARR, list(FOREST.threats_radius) + [1.0 + 0.01 * k]
                    ),
                    atomic=True,
                )
                assert result.successful, result.reason
            done = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] != 'planning', since, 120.0
            )
            assert done is not None and done['state'] == 'succeeded', c.statuses_since(since)
            assert done['iteration'] >= 2000 and done['world'] == 5
            states = [(s['source'], s['state']) for s in c.statuses_since(since)]
            assert ('goal_pose', 'preempted') not in states
            assert not [s for s in states if s[0] == 'replan']
            assert [m for _, m in c.paths_since(since) if m.poses]
        finally:
            c.close()


# Iterations of a plan long enough (1.7 s of CPU here) for a parameter change to land
# while it runs; it runs three times.
LONG = 800


def test_a_blocking_world_change_is_judged_when_the_plan_ends_and_replanned(ros_domain):
    with NodeProcess(
        [
            '-r',
            '__ns:=/blocking',
            '-p',
            f'planner.seed:={SEED}',
            '-p',
            f'planner.iterations:={LONG}',
            *EVERY_ITERATION,
        ]
    ) as proc:
        c = PlannerClient(ros_domain, namespace='blocking')
        try:
            assert c.wait_for_planner(), proc.log()
            since = c.mark()
            c.publish_goal(GOAL)
            assert c.wait_status(lambda s: s['state'] == 'succeeded', since, 120.0)
            first = msg_to_path(c.wait_path(lambda m: len(m.poses) > 0, since, 10.0))
            # The same goal again, with the same seed in the same world: the same path.
            # While it runs, a threat is put across that path.
            since = c.mark()
            c.publish_goal(GOAL)
            assert c.wait_status(
                lambda s: s['state'] == 'planning' and s['source'] == 'goal_pose', since, 10.0
            )
            x, y = first[len(first) // 2, :2]
            world = FOREST.replace(
                threats_x=list(FOREST.threats_x) + [x],
                threats_y=list(FOREST.threats_y) + [y],
                threats_radius=list(FOREST.threats_radius) + [4.0],
            )
            result = c.set_parameters(
                Parameter('threats.x', ARR, list(world.threats_x)),
                Parameter('threats.y', ARR, list(world.threats_y)),
                Parameter('threats.radius', ARR, list(world.threats_radius)),
                atomic=True,
            )
            assert result.successful, result.reason
            ended = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] != 'planning', since, 120.0
            )
            assert ended is not None, c.statuses_since(since)
            # It ran to its end (not pre-empted), and was judged in the new world.
            assert ended['state'] == 'failed' and ended['code'] == 'WORLD_CHANGED', ended
            assert ended['iteration'] >= LONG and 're-planning' in ended['reason']
            replanned = c.wait_status(
                lambda s: s['source'] == 'replan' and s['state'] in ('succeeded', 'failed'),
                since,
                120.0,
            )
            assert replanned is not None and replanned['state'] == 'succeeded', c.statuses_since(
                since
            )
            for _, msg in c.paths_since(since):
                if msg.poses:
                    assert check_path(world, msg_to_path(msg)).feasible
        finally:
            c.close()


def test_a_world_change_during_a_goals_checks_is_not_lost(ros_domain, monkeypatch):
    """
    A goal carries the settings and the world number of one moment.

    The change is made to land between the goal's read of the settings and its request
    (inside ``check_distinct``, the goal's last check), as it may on any busy node: the
    parameter service runs on another thread. The request must then be of the old world,
    so that its plan is judged again in the new one when it ends; with the settings of the
    old world and the number of the new, its path would be published unchecked.
    """
    from grkoa_planner.ros import plans as plans_module, requests as requests_module

    submitted = []
    real_submit, real_distinct = plans_module.Plans.submit, requests_module.check_distinct
    monkeypatch.setattr(
        plans_module.Plans, 'submit', lambda self, r: (submitted.append(r), real_submit(self, r))
    )
    overrides = [Parameter('planner.seed', value=SEED)]  # the pipeline: it finds a way
    # A wide threat across the middle of the forest: the old world's path crosses it.
    wall = (
        [*map(float, FOREST.threats_x), 50.0],
        [*map(float, FOREST.threats_y), 50.0],
        [*map(float, FOREST.threats_radius), 25.0],
    )
    with node_in_process(ros_domain, 'mid_check', overrides) as node:
        client = PlannerClient(ros_domain, namespace='mid_check')
        try:
            assert client.wait_for_planner()
            before, changed = node.world, []

            def distinct_then_change(name, start, goal):
                real_distinct(name, start, goal)
                if name == 'goal_pose' and not changed:
                    result = node.set_parameters_atomically(
                        [Parameter(n, ARR, v) for n, v in zip(THREAT_NAMES, wall)]
                    )
                    changed.append(result.successful)

            monkeypatch.setattr(requests_module, 'check_distinct', distinct_then_change)
            since = client.mark()
            client.publish_goal(GOAL)
            assert wait_until(lambda: changed, 30.0) and changed == [True]
            (goal,) = [r for r in submitted if r.source == 'goal_pose']
            assert goal.world == before and node.world == before + 1
            np.testing.assert_array_equal(goal.settings.scenario.threats_x, FOREST.threats_x)
            done = client.wait_status(
                lambda s: (
                    s['source'] in ('goal_pose', 'replan')
                    and s['state'] in ('succeeded', 'failed')
                ),
                since,
                60.0,
            )
            assert done is not None, client.statuses_since(since)

            # Every request (the goal, and its re-plan if there is one) has ended. A goal
            # that failed in the new world says it is re-planned, and the re-plan is
            # submitted just after that status: wait for the re-plan too.
            def ended():
                statuses = client.statuses_since(since)
                states = {s['request_id']: s['state'] for s in statuses}
                announced = sum(
                    s['state'] in TERMINAL_STATES
                    and 're-planning from the current world' in s.get('reason', '')
                    for s in statuses
                )
                replans = sum(r.source == 'replan' for r in submitted)
                return replans >= announced and all(
                    states.get(r.number) in TERMINAL_STATES for r in submitted
                )

            assert wait_until(ended, 60.0), client.statuses_since(since)
            now = node.settings.scenario
            paths = [msg_to_path(m) for _, m in client.paths_since(since) if m.poses]
            assert paths, client.statuses_since(since)  # not vacuous: a path came
            for path in paths:
                assert check_path(now, path).feasible
        finally:
            client.close()


THREAT_NAMES = ('threats.x', 'threats.y', 'threats.radius')
