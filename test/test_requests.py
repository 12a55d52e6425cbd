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


"""The node's pure logic (grkoa_planner.ros.requests): checks and verdicts, no DDS."""

import threading
import time

from grkoa_planner import errors
from grkoa_planner.limits import ECHO_LIMIT
from grkoa_planner.planning.stoppable import StoppableObjective, Stopped
from grkoa_planner.resources import config_path
from grkoa_planner.ros import requests
from grkoa_planner.ros.worker import QueueWorker
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
IDENTITY = (0.0, 0.0, 0.0, 1.0)
NAN, INF = float('nan'), float('inf')


def code(fn, *args, **kwargs):
    with pytest.raises(errors.PlanInputError) as info:
        fn(*args, **kwargs)
    assert 'array(' not in str(info.value)  # no Python reprs in messages
    return info.value.code, info.value.field


@pytest.mark.parametrize(
    'name, frame, xyz, q, expected',
    [
        ('goal_pose', 'odom', (50, 50, 150), IDENTITY, errors.BAD_FRAME),
        ('goal_pose', '', (50, 50, 150), IDENTITY, errors.BAD_FRAME),
        ('goal_pose', 'map', (NAN, 50, 150), IDENTITY, errors.NOT_FINITE),
        ('goal_pose', 'map', (50, 50, INF), IDENTITY, errors.NOT_FINITE),
        ('goal_pose', 'map', (50, 50, 150), (NAN, 0, 0, 1), errors.NOT_FINITE),
        ('goal_pose', 'map', (50, 50, 150), (0, 0, 0, 0), errors.BAD_ORIENTATION),
        ('goal_pose', 'map', (150, 50, 150), IDENTITY, errors.GOAL_OUTSIDE_BOUNDS),
        ('start_pose', 'map', (150, 50, 150), IDENTITY, errors.START_OUTSIDE_BOUNDS),
        ('goal_pose', 'map', (52, 52, 30), IDENTITY, errors.GOAL_BELOW_TERRAIN),
        ('start_pose', 'map', (52, 52, 30), IDENTITY, errors.START_BELOW_TERRAIN),
        ('goal_pose', 'map', (45, 31, 150), IDENTITY, errors.GOAL_IN_THREAT),
        ('get_plan.start', 'map', (45, 31, 150), IDENTITY, errors.START_IN_THREAT),
    ],
)
def test_bad_poses_are_refused_with_their_code(name, frame, xyz, q, expected):
    got, field = code(requests.check_pose, name, frame, xyz, q, FOREST, 10.0, lift=True)
    assert got == expected and field.startswith(name)


def test_a_good_pose_is_accepted_and_read_only():
    checked = requests.check_pose('goal_pose', 'map', (94, 89, 150), IDENTITY, FOREST)
    np.testing.assert_array_equal(checked.point, (94, 89, 150))
    assert checked.note == '' and not checked.point.flags.writeable


@pytest.mark.parametrize('z', [0.0, -5.0])
def test_a_ground_level_goal_is_lifted_with_a_note(z):
    checked = requests.check_pose(
        'goal_pose', 'map', (94, 89, z), IDENTITY, FOREST, 10.0, lift=True
    )
    assert checked.point[2] == pytest.approx(FOREST.terrain_height(94, 89) + 10.0)
    assert checked.note.startswith(f'goal_pose z={z:g} is at or below ground level: lifted')
    # Without lift (a start) the same pose is refused.
    assert code(requests.check_pose, 'start_pose', 'map', (94, 89, z), IDENTITY, FOREST)[0] in (
        errors.START_BELOW_TERRAIN,
        errors.START_OUTSIDE_BOUNDS,
    )


def test_goal_equal_to_start_is_refused():
    assert (
        code(requests.check_distinct, 'goal_pose', FOREST.start, np.array(FOREST.start))[0]
        == errors.GOAL_EQUALS_START
    )


def test_messages_have_no_reprs():
    assert requests.fmt(np.array([10.0, 10.5, 50.0])) == '(10, 10.5, 50)'
    assert requests.fmt([1, 2]) == '(1, 2)'
    assert requests.fmt(0.1 + 0.2) == '0.3'
    assert requests.fmt(np.float64(2.0)) == '2'


# ---- verdicts --------------------------------------------------------------------------
@pytest.mark.parametrize(
    'args, state, code_, publish',
    [
        ((True, False, True, '', None), 'preempted', '', False),
        ((False, True, True, '', None), 'preempted', '', False),
        ((False, False, False, 'x', None), 'failed', errors.NO_FEASIBLE_PATH, False),
        ((False, False, True, '', 'path crosses threat 4'), 'failed', errors.WORLD_CHANGED, False),
        ((False, False, True, '', ''), 'succeeded', '', True),
        ((False, False, True, '', None), 'succeeded', '', True),
    ],
)
def test_classify(args, state, code_, publish):
    v = requests.classify(*args)
    assert (v.state, v.code, v.publish) == (state, code_, publish)


def _straight(a, b, m=200):
    return np.linspace(a, b, m)


def test_recheck_names_the_threat_a_path_crosses():
    path = _straight((10.0, 60.0, 150.0), (90.0, 60.0, 150.0))
    open_sky = FOREST.replace(threats_x=[], threats_y=[], threats_radius=[])
    assert requests.recheck(open_sky, path) == ''
    blocked = FOREST.replace(threats_x=[50.0], threats_y=[60.0], threats_radius=[5.0])
    reason = requests.recheck(blocked, path)
    assert reason.startswith('path crosses threat 0 in ')
    assert requests.recheck(open_sky, path, frame_id='odom').startswith('the planning frame')


def test_recheck_fails_closed_on_a_path_it_cannot_check():
    path = _straight((10.0, 60.0, 150.0), (90.0, 60.0, 150.0))
    path[5, 2] = NAN
    assert requests.recheck(FOREST, path) != ''
    assert requests.recheck(FOREST, np.zeros((1, 3))) != ''  # not a path at all


# ---- resource budget -------------------------------------------------------------------
BASE = FOREST.to_parameters()
BASE.update({'planner.population': 30, 'planner.waypoints': 5, 'planner.samples': 100})


@pytest.mark.parametrize(
    'change, field',
    [
        ({'planner.population': 20000}, 'planner.population'),
        ({'planner.samples': 1_000_000}, 'planner.samples'),
        ({'planner.population': 1000, 'planner.waypoints': 100}, 'planner.population'),
        ({'planner.samples': 10000, 'planner.waypoints': 100}, 'planner.samples'),
        ({'planner.samples': 10000, 'planner.more_waypoints': 100}, 'planner.more_waypoints'),
        ({'terrain.hills.spread_x': [1e-300] * 12}, 'terrain.hills.spread_x'),
        ({'bounds.max': [2e5, 2e5, 250.0]}, 'bounds.max'),
        ({'bounds.max': [1e300, 100.0, 250.0]}, 'bounds.max'),
        ({'terrain.hills.x': [0.0] * 10000}, 'terrain.hills.x'),
        ({'terrain.hills.x': [5e154] * 12}, 'terrain.hills.x'),  # its square overflows
    ],
)
def test_budget_refuses_sizes_naming_the_field_and_limit(change, field):
    values = dict(BASE, **change)
    got, got_field = code(requests.check_budget, values)
    assert got == errors.RESOURCE_LIMIT and got_field.startswith(field)


def test_budget_accepts_the_bundled_forests_and_ignores_garbage():
    requests.check_budget(BASE)
    requests.check_budget(dict(BASE, **{'planner.samples': 9800, 'planner.more_waypoints': 100}))
    requests.check_budget(
        dict(
            BASE,
            **{'planner.samples': 10000, 'planner.more_waypoints': 100, 'planner.refine': False},
        )
    )
    # Kilometre boxes: the curvature bound's lattice comes from the hills' own spreads and
    # is widened to fit its work bound, so the work charged never exceeds the limit.
    three = {
        'terrain.hills.x': [100.0, 250.0, 400.0],
        'terrain.hills.y': [100.0, 300.0, 450.0],
        'terrain.hills.height': [60.0, 80.0, 50.0],
        'terrain.hills.spread_x': [30.0] * 3,
        'terrain.hills.spread_y': [40.0] * 3,
    }
    for box in ([500.0, 500.0, 250.0], [1000.0, 1000.0, 250.0], [1500.0, 1500.0, 250.0]):
        requests.check_budget(dict(BASE, **three, **{'bounds.max': box}))
        requests.check_budget(dict(BASE, **{'bounds.max': box}))
    requests.check_budget({'planner.population': 'many', 'bounds.min': 'x', 'threats.x': 3})


def test_stoppable_objective_is_exact_and_stops_between_chunks():
    def f(X):
        return X.sum(axis=1)

    X = np.arange(40.0).reshape(20, 2)
    np.testing.assert_array_equal(StoppableObjective(f, lambda: False, 3)(X), f(X))
    calls = []

    def stop():
        calls.append(1)
        return len(calls) >= 2

    with pytest.raises(Stopped):
        StoppableObjective(f, stop, 3)(X)
    assert len(calls) == 2


def test_chunks_count_the_check_points_a_row_may_need():
    from grkoa_planner.planning.stoppable import chunk_rows
    from grkoa_planner.settings import PlannerSettings, row_check_points

    s = PlannerSettings()
    # The forests' defaults: the check points change nothing (100 rows of 100 samples).
    assert chunk_rows(100, 12, 4, check_points=row_check_points(s, FOREST)) == 100
    fine = s.replace(cost=s.cost.replace(check_spacing=0.005))
    points = row_check_points(fine, FOREST)  # ~3.4e5: one path a chunk
    assert points > 3e5 and chunk_rows(100, 12, 4, check_points=points) == 1


def test_queue_worker_runs_in_turn_refuses_when_full_and_returns_unfinished():
    gate = threading.Event()
    done = []

    def run(job):
        gate.wait(5.0)
        done.append(job)

    w = QueueWorker(run, depth=2)
    try:
        assert w.submit(1)
        assert wait(lambda: w.waiting() == 0)  # 1 is running
        assert w.submit(2) and w.submit(3)
        assert not w.submit(4)  # full: the caller answers BUSY
        gate.set()
        assert wait(lambda: done == [1, 2, 3])
        gate.clear()
        assert w.submit(5)
        assert wait(lambda: w.waiting() == 0)
    finally:
        unfinished = w.stop(2.0)
        gate.set()
    assert unfinished == [5] and not w.submit(6)


def wait(predicate, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def test_queue_worker_stops_a_long_job_only_when_another_waits():
    stopped = []

    def run(job):
        while not w.should_stop():
            time.sleep(0.01)
        stopped.append((job, time.monotonic()))

    w = QueueWorker(run, depth=4, patience=0.3)
    try:
        t0 = time.monotonic()
        assert w.submit('long')
        time.sleep(0.6)
        assert not stopped  # nobody waits: it may run on
        assert w.submit('next')
        assert wait(lambda: stopped)
        assert stopped[0][0] == 'long' and stopped[0][1] - t0 >= 0.6
    finally:
        w.stop(2.0)


def test_a_pose_inside_a_hill_threat_is_refused():
    """With threats.from_hills a goal on a hill's footprint is refused, naming the hill."""
    hills = Scenario.from_yaml(config_path('complex_forest_paper_threats.yaml'))
    x, y = float(hills.hills_x[0]), float(hills.hills_y[0])
    z = float(hills.terrain_height(x, y)) + 20.0
    with pytest.raises(errors.PlanInputError) as err:
        requests.check_pose(
            'goal_pose',
            hills.frame_id,
            np.array([x, y, z]),
            (0.0, 0.0, 0.0, 1.0),
            hills,
            10.0,
            lift=False,
        )
    assert err.value.code == errors.GOAL_IN_THREAT and 'hill 0' in str(err.value)


# ---- echoed text is cut ---------------------------------------------------------------------
def test_clip_cuts_a_string_and_says_how_long_it_was():
    assert requests.clip('map') == 'map'
    cut = requests.clip('x' * 10**6)
    assert cut == 'x' * ECHO_LIMIT + '... (1000000 characters)'
    assert requests.clip('abcdef', 3) == 'abc... (6 characters)'
    assert requests.fmt('y' * 500) == requests.clip('y' * 500)


def test_a_huge_frame_id_is_echoed_cut_in_the_refusal():
    with pytest.raises(errors.PlanInputError) as err:
        requests.check_pose(
            'goal_pose',
            'f' * 10**6,
            np.array([94.0, 89.0, 150.0]),
            (0.0, 0.0, 0.0, 1.0),
            FOREST,
            10.0,
            lift=False,
        )
    text = str(err.value)
    assert err.value.code == errors.BAD_FRAME and len(text) < 300
    assert '(1000000 characters)' in text and "not the planning frame 'map'" in text


def test_a_recheck_names_the_ceiling_and_hill_threats():
    # One description of a failed check (PathCheck.describe) for plan() and the node.
    from grkoa_planner.path.cost import check_path
    from grkoa_planner.planning.planner import PlanResult

    sc = Scenario(
        hills_x=[30.0, 70.0],
        hills_y=[50.0, 50.0],
        hills_height=[80.0, 80.0],
        hills_spread_x=[8.0, 8.0],
        hills_spread_y=[30.0, 30.0],
        max_height_agl=60.0,
        start=(30.0, 50.0, 130.0),
        goal=(70.0, 50.0, 130.0),
    )
    path = np.array([sc.start, sc.goal])
    reason = requests.recheck(sc, path)
    assert 'above the ceiling' in reason, reason
    check = check_path(sc, path)
    result = PlanResult(
        path=path,
        waypoints=np.zeros((1, 3)),
        length=0.0,
        cost=0.0,
        feasible=False,
        history=np.zeros(1),
        evaluations=0,
        seconds=0.0,
        check=check,
    )
    assert result.reason == reason == check.describe()
    hills = sc.replace(threats_from_hills=True)
    low = np.array(
        [(30.0, 10.0, 60.0), (30.0, 90.0, 60.0), (70.0, 90.0, 60.0), (70.0, 10.0, 60.0)]
    )
    text = requests.recheck(hills, low)
    assert text.startswith('path crosses hill threat 0 in '), text
    assert '(and hill threat 1)' in text, text
