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
A fast subset of the stress suite (stress/ at the repository root) in the test run.

The scenarios are the very functions the stress scripts run, with small counts: a short
flood, a few soak pairs, a handful of bad inputs, one client killed mid-plan and one
SIGTERM mid-plan; each starts a real node process in a namespace of its own and fails on
any FAIL criterion of its report. The independent feasibility checker gets tests of its
own first, so that a checker that passes everything cannot hide behind green scenarios.
"""

import signal

from conftest import budget
from grkoa_planner import plan, Scenario
from grkoa_planner.path.trajectory import polyline_length
import numpy as np
import pytest
from stress import bad_input, client_faults, goal_flood, random_soak, signals, world_changes
from stress.common import CONFIG, proc_status
from stress.feasibility import World
from stress.figures import normalise_reason, tally

WORLD = World.from_file(CONFIG)
START, GOAL = (10.0, 10.0, 50.0), (94.0, 89.0, 150.0)


def _passes(report):
    text = report.text()
    print(text)
    assert report.ok, text


# ---- the independent checker ----------------------------------------------------------------
def test_checker_terrain_matches_the_gaussian_hills_formula():
    x0, y0, h, sx, sy = WORLD.hills[3]
    assert WORLD.terrain(x0, y0) == pytest.approx(
        h
        + sum(
            hh * np.exp(-(((x0 - a) / b) ** 2) - ((y0 - c) / d) ** 2)
            for i, (a, c, hh, b, d) in enumerate(WORLD.hills)
            if i != 3
        )
    )
    assert WORLD.terrain(-1e4, -1e4) == 0.0


def test_checker_refuses_a_straight_line_through_the_hills():
    verdict = WORLD.check(np.linspace(START, GOAL, 100))
    assert not verdict.ok
    assert any('above the terrain' in p for p in verdict.problems), verdict.problems


def test_checker_refuses_a_segment_that_dips_between_its_end_points():
    # Both end points clear hill 3 at (52, 52), but the segment between them cuts it.
    x0, y0, h = WORLD.hills[3][:3]
    a = (x0 - 40.0, y0, WORLD.terrain(x0 - 40.0, y0) + 10.0)
    b = (x0 + 40.0, y0, WORLD.terrain(x0 + 40.0, y0) + 10.0)
    assert h > max(a[2], b[2])
    assert not WORLD.check(np.array([a, b])).ok


def test_checker_refuses_a_segment_through_a_threat_and_outside_the_bounds():
    tx, ty, r = WORLD.threats[0]
    through = np.array([[tx - 3 * r, ty, 240.0], [tx + 3 * r, ty, 240.0]])  # above hills
    verdict = WORLD.check(through)
    assert not verdict.ok and any('threat 0' in p for p in verdict.problems)
    # Just outside the reach R + D: flyable.
    gap = r + WORLD.diameter + 0.01
    beside = through + np.array([0.0, gap, 0.0])
    assert WORLD.check(beside).ok and WORLD.check(beside).min_threat_gap == pytest.approx(0.01)
    high = np.array([[50.0, 50.0, 240.0], [50.0, 60.0, 251.0]])
    assert any('outside the bounds' in p for p in WORLD.check(high).problems)
    assert not WORLD.check(np.array([[50.0, 50.0, np.nan], [50.0, 60.0, 200.0]])).ok


@pytest.mark.slow
def test_checker_agrees_with_the_planner_on_its_paths():
    scenario = Scenario.from_yaml(CONFIG)
    rng = np.random.default_rng(3)
    for seed in range(6):
        start, goal = WORLD.random_pair(rng)
        result = plan(scenario, start=start, goal=goal, seed=seed)
        assert WORLD.check(result.path).ok == result.feasible


def test_random_points_are_valid_starts_and_goals():
    scenario = Scenario.from_yaml(CONFIG)
    rng = np.random.default_rng(5)
    for _ in range(50):
        scenario.check_point('goal', WORLD.random_point(rng))  # raises when invalid


# ---- the common helpers ---------------------------------------------------------------------
def test_tally_counts_requests_refusals_and_preemptions():
    statuses = [
        {'state': 'planning', 'source': 'goal_pose', 'request_id': 1},
        {'state': 'preempted', 'source': 'goal_pose', 'request_id': 1, 'reason': 'x'},
        {
            'state': 'preempted',
            'source': 'goal_pose',
            'request_id': 2,
            'reason': 'superseded by request 3 before it started',
        },
        {'state': 'succeeded', 'source': 'goal_pose', 'request_id': 3, 'reason': ''},
        {
            'state': 'rejected',
            'source': 'goal_pose',
            'request_id': -1,
            'reason': 'goal_pose x=150 is outside the bounds [0, 100]',
        },
        {
            'state': 'rejected',
            'source': 'goal_pose',
            'request_id': -1,
            'reason': 'goal_pose x=-3.5 is outside the bounds [0, 100]',
        },
        {'state': 'planning', 'source': 'get_plan', 'request_id': 4},
    ]
    t = tally(statuses, source='goal_pose')
    assert t['received'] == 5 and t['requests'] == 3
    assert t['refusals'] == {'goal_pose x=# is outside the bounds [#]': 2}
    assert t['preempted'] == {'while planning': 1, 'before it started': 1}
    assert t['without_terminal'] == [] and t['multiple_terminal'] == []
    assert tally(statuses)['without_terminal'] == [4]
    assert normalise_reason('a=1.5e-3, b=[1, 2]') == 'a=#, b=[#]'


def test_proc_status_reads_rss_and_threads():
    import os

    s = proc_status(os.getpid())
    assert s['threads'] >= 1 and 1.0 < s['rss_mb'] < 1e5
    assert proc_status(2**22 + 12345) is None


# ---- the scenarios, small -------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.timeout(90)
def test_short_goal_flood(ros_domain):
    # 3 s between bursts: a plan (the pipeline, plan()'s default) takes a few tenths of a
    # second, up to 2 s on a loaded machine, and the burst's last one must end before the next.
    _passes(
        goal_flood.run(
            goals=100,
            rate=200.0,
            bursts=2,
            pause=budget(3.0),
            domain=ros_domain,
            namespace='stress_flood',
        )
    )


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_short_random_soak(ros_domain):
    _passes(random_soak.run(pairs=10, seed=1, domain=ros_domain, namespace='stress_soak'))


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_a_handful_of_bad_inputs(ros_domain):
    only = [
        'goal x = NaN',
        'goal in a wrong frame',
        'goal inside a threat',
        'goal equal to the start',
        'get_plan goal outside the bounds',
        'hill arrays of unequal length',
        'zero hill spread',
        'bounds in the wrong order',
        'unknown algorithm',
        'population 1 (< 2)',
        'wrong type: string for a double',
    ]
    report = bad_input.run(rounds=1, domain=ros_domain, namespace='stress_bad', only=only)
    _passes(report)


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_a_client_killed_while_waiting_for_get_plan(ros_domain):
    _passes(
        client_faults.run(
            rounds=1, domain=ros_domain, namespace='stress_faults', kinds=('get_plan caller',)
        )
    )


@pytest.mark.ros
@pytest.mark.timeout(90)
def test_sigterm_in_the_middle_of_a_plan(ros_domain):
    _passes(
        signals.run(
            runs=1,
            bound=budget(2.0),
            domain=ros_domain,
            namespace='stress_signals',
            signals=(signal.SIGTERM,),
            modes=('endless plan',),
        )
    )


@pytest.mark.ros
@pytest.mark.timeout(120)
def test_short_world_changes(ros_domain):
    # Goals at 10 Hz: a plan (30-60 ms here) finishes before the next, so paths get judged.
    # A busy machine plans fewer of them in the same time: it runs longer for as many.
    _passes(
        world_changes.run(
            seconds=budget(6.0),
            goal_rate=10.0,
            domain=ros_domain,
            namespace='stress_world',
            # The larger of the bound at the start and at the end: the load average lags
            # the load (once, beside two busy loops and the suite: 3.49 s against the
            # start's 2.89 s).
            latency_bound=lambda start=budget(1.0): max(start, budget(1.0)),
        )
    )


def test_world_changes_judge_flags_a_path_infeasible_in_its_world():
    # The judge must be able to fail: a path through a threat of world 1 is flagged.
    class Fake:
        def __init__(self, paths, statuses):
            self._paths, self._statuses = paths, statuses

        def paths_since(self, since):
            return self._paths

        def statuses_since(self, since):
            return self._statuses

    from builtin_interfaces.msg import Time
    from grkoa_msgs_py.convert import path_to_msg

    P = np.linspace((10.0, 60.0, 150.0), (90.0, 60.0, 150.0), 50)
    open_sky = world_changes._world_with(WORLD, [])
    blocked = world_changes._world_with(WORLD, [(50.0, 60.0, 5.0)])
    changer = world_changes.Changer(None, open_sky, 1.0, 0)
    changer.worlds, changer.times = [open_sky, blocked], [0.0, 1.0]
    msg = path_to_msg(P, 'map', Time(sec=1), times=0.5 * np.arange(len(P)))
    for world, expected in ((0, 0), (1, 1)):
        status = {'state': 'succeeded', 'source': 'goal_pose', 'goal': P[-1], 'world': world}
        bad, *_ = world_changes._judge(changer, Fake([(2.0, msg)], [status]), None, open_sky)
        assert len(bad) == expected
    # A goal's path lost under load (/planned_path keeps one message), then the re-plan's
    # path for the same goal: that path is the re-plan's, judged in the re-plan's world,
    # not in the goal's (seen once in a busy run: a false 'infeasible in its world').
    around = np.array([(10.0, 60.0, 150.0), (50.0, 70.0, 150.0), (90.0, 60.0, 150.0)])
    Q = np.vstack([np.linspace(around[0], around[1], 25), np.linspace(around[1], around[2], 25)])
    replanned = path_to_msg(Q, 'map', Time(sec=2), times=0.5 * np.arange(len(Q)))
    goal_status = {'state': 'succeeded', 'source': 'goal_pose', 'goal': P[-1], 'world': 0}
    replan_status = {'state': 'succeeded', 'source': 'replan', 'goal': Q[-1], 'world': 1}
    changer.worlds = [
        world_changes._world_with(WORLD, [(50.0, 70.0, 5.0)]),  # Q crosses this one
        blocked,
    ]
    received = [dict(goal_status, received=1.0), dict(replan_status, received=3.01)]
    bad, *_ = world_changes._judge(changer, Fake([(3.0, replanned)], received), None, open_sky)
    assert bad == []
    received[1]['world'] = 0  # and the judge still fails a path infeasible in its world
    bad, *_ = world_changes._judge(changer, Fake([(3.0, replanned)], received), None, open_sky)
    assert len(bad) == 1
    # A goal's path delivered late, nearer to the next plan's status (the re-plan of the
    # same goal, in a world where the goal's path is blocked): matched by its length to
    # its own status, it is judged in its own world, where it is clear.
    straight = float(polyline_length(P))
    goal_status = dict(goal_status, received=1.0, length=straight)
    replan_status = dict(replan_status, received=3.01, world=1, length=straight + 3.0)
    changer.worlds = [open_sky, blocked]
    late = [(3.0, msg)]
    bad, *_ = world_changes._judge(
        changer, Fake(late, [goal_status, replan_status]), None, open_sky
    )
    assert bad == []
    del goal_status['length'], replan_status['length']  # without lengths: the nearest
    bad, *_ = world_changes._judge(
        changer, Fake(late, [goal_status, replan_status]), None, open_sky
    )
    assert len(bad) == 1
