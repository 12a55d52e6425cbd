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

"""The world state: what is latched, and what a world change or a plan's end does, no DDS."""

from grkoa_planner.path.cost import check_path
from grkoa_planner.planning.planner import plan
from grkoa_planner.resources import config_path
from grkoa_planner.ros import world_state as ws
from grkoa_planner.world.scenario import Scenario, WORLD_NAMES
import numpy as np
import pytest

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
GOAL = (94.0, 89.0, 150.0)


@pytest.fixture(scope='module')
def path():
    result = plan(FOREST, seed=7)
    assert result.feasible
    return result.path


def with_threat(x, y, r):
    return FOREST.replace(
        threats_x=list(FOREST.threats_x) + [x],
        threats_y=list(FOREST.threats_y) + [y],
        threats_radius=list(FOREST.threats_radius) + [r],
    )


def blocking(path):
    x, y = path[len(path) // 2, :2]
    return with_threat(x, y, 4.0)


FAR = with_threat(5.0, 95.0, 2.0)  # far from every path of the forest


def changed(s, world, mode):
    """Make a world change as the node does: re-check the latched path, then decide."""
    return s.decide(mode, s.recheck(world))


def served(path):
    s = ws.WorldState()
    s.goal_requested(1, GOAL)
    s.path_published(1, path, 'map')
    s.finished(1)
    return s


# ---- states: a table of transitions ---------------------------------------------------------
def test_the_states_follow_the_goal_and_the_world(path):
    s = ws.WorldState()
    assert s.state == ws.READY and s.path is None and s.last_request == 0
    s.goal_requested(1, GOAL)
    assert s.state == ws.PLANNING
    s.finished(1)  # no path found
    assert s.state == ws.READY
    s.goal_requested(2, GOAL)
    s.path_published(2, path, 'map')
    s.finished(2)
    assert s.state == ws.LATCHED and s.path is not None and s.frame == 'map'
    assert not s.path.flags.writeable  # stored once, read-only
    changed(s, blocking(path), ws.NEVER)
    assert s.state == ws.WITHDRAWN and s.path is None
    s.goal_requested(3, GOAL, replan=True)
    assert s.state == ws.REPLANNING and s.last_request == 3
    s.finished(3)  # the re-plan found nothing
    assert s.state == ws.WITHDRAWN
    s.goal_requested(4, GOAL, replan=True)
    s.path_published(4, path, 'map')
    s.finished(4)
    assert s.state == ws.LATCHED


@pytest.mark.parametrize(
    'mode, world, withdraw, replan',
    [
        (ws.IF_BLOCKED, 'blocking', True, True),
        (ws.ALWAYS, 'blocking', True, True),
        (ws.NEVER, 'blocking', True, False),
        (ws.IF_BLOCKED, 'far', False, False),
        (ws.ALWAYS, 'far', False, True),
        (ws.NEVER, 'far', False, False),
    ],
)
def test_a_world_change_with_no_plan_running(path, mode, world, withdraw, replan):
    s = served(path)
    d = changed(s, blocking(path) if world == 'blocking' else FAR, mode)
    assert (d.withdraw, d.replan) == (withdraw, replan)
    assert (s.path is None) is withdraw
    if withdraw:
        assert d.reason.startswith('path crosses threat 4')
    if replan:
        np.testing.assert_array_equal(d.goal, GOAL)


@pytest.mark.parametrize('mode', (ws.IF_BLOCKED, ws.ALWAYS, ws.NEVER))
def test_a_running_plan_is_never_restarted_by_a_world_change(path, mode):
    s = served(path)
    s.goal_requested(2, GOAL)  # a new plan runs
    for world in (FAR, blocking(path), FOREST):
        d = changed(s, world, mode)
        assert not d.replan, (mode, world)


@pytest.mark.parametrize(
    'mode, published, world_reason, replan',
    [
        (ws.IF_BLOCKED, True, '', False),  # still feasible: published, done
        (ws.ALWAYS, True, '', True),  # always: once more, in the new world
        (ws.NEVER, True, '', False),
        (ws.IF_BLOCKED, False, 'path crosses threat 4', True),  # blocked: re-planned
        (ws.ALWAYS, False, 'path crosses threat 4', True),
        (ws.NEVER, False, 'path crosses threat 4', False),
        (ws.IF_BLOCKED, False, '', True),  # failed in its own world: the new may do
    ],
)
def test_a_plan_that_ends_in_a_changed_world(mode, published, world_reason, replan):
    s = ws.WorldState()
    s.goal_requested(1, GOAL)
    d = s.plan_ended(1, published, world_reason, mode)
    assert d.replan is replan and not d.withdraw
    if replan:
        np.testing.assert_array_equal(d.goal, GOAL)
        assert d.reason == (world_reason or d.reason) and d.reason


def test_a_plan_superseded_by_a_newer_goal_decides_nothing():
    s = ws.WorldState()
    s.goal_requested(1, GOAL)
    s.goal_requested(2, (90.0, 80.0, 150.0))
    assert not s.plan_ended(1, False, 'path crosses threat 4', ws.ALWAYS).replan


def test_no_goal_no_replan(path):
    s = ws.WorldState()
    s.path_published(1, path, 'map')
    d = changed(s, blocking(path), ws.ALWAYS)
    assert d.withdraw and not d.replan


def test_a_goal_without_a_path_is_planned_again_after_a_change():
    s = ws.WorldState()
    s.goal_requested(1, GOAL)
    s.finished(1)
    d = changed(s, FOREST, ws.IF_BLOCKED)
    assert d.replan and not d.withdraw and d.reason == 'the last goal had no feasible path'


def test_a_new_frame_withdraws_the_path(path):
    d = changed(served(path), FOREST.replace(frame_id='odom'), ws.IF_BLOCKED)
    assert d.withdraw and "frame is now 'odom'" in d.reason


def test_the_reason_names_the_threat_crossed(path):
    check = check_path(blocking(path), path)
    assert check.describe().startswith('path crosses threat 4 in ')


def test_the_world_is_every_scenario_parameter_but_start_and_goal():
    import dataclasses

    from grkoa_planner.world import scenario

    fields = {f.name for f in dataclasses.fields(Scenario)} - {'extra'}
    assert {p.field for p in scenario.PARAMETERS} == fields  # nothing left undeclared
    assert WORLD_NAMES == {p.name for p in scenario.PARAMETERS if p.world}
    assert not WORLD_NAMES & {'start', 'goal', 'uav.max_speed', 'uav.max_acceleration'}
    assert {'threats.from_hills', 'threats.hill_radius_scale', 'frame_id'} <= WORLD_NAMES


def test_a_canceled_last_goal_is_not_replanned_but_the_latched_path_still_checked(path):
    unserved = ws.WorldState()
    unserved.goal_requested(1, GOAL)
    unserved.finished(1)
    assert changed(unserved, FAR, ws.IF_BLOCKED).replan  # a goal with no path: re-planned
    s = served(path)  # an earlier goal's path is latched
    s.goal_requested(2, GOAL)
    s.canceled(2)
    s.finished(2)
    for mode in (ws.IF_BLOCKED, ws.ALWAYS):
        assert not changed(s, FAR, mode).replan
    decision = changed(s, blocking(path), ws.IF_BLOCKED)
    assert decision.withdraw and not decision.replan
    s.canceled(1)  # an older request: not the last goal, no effect
    s.goal_requested(3, GOAL)
    s.canceled(2)
    s.finished(3)
    assert changed(s, FAR, ws.IF_BLOCKED).replan
