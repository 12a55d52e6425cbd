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
Timing: the time parametrisation of the B-spline path under speed and acceleration limits.

The limits are checked at every sample with a relative tolerance of 1e-9 (rounding only:
the method keeps them exactly on its grid, whose points the samples are).
"""

import math

from grkoa_planner import PAPER_MODE, plan, Scenario
from grkoa_planner.errors import PlanInputError
from grkoa_planner.path.timing import time_spline, time_waypoints
from grkoa_planner.path.trajectory import basis_matrix
from grkoa_planner.resources import config_path
import numpy as np
import pytest

TOL = 1e-9


def _check_limits(tp, V, A):
    assert np.all(tp.speed <= V * (1 + TOL)), tp.speed.max()
    acc = np.linalg.norm(tp.acceleration, axis=1)
    assert np.all(acc <= A * (1 + TOL)), acc.max()


@pytest.fixture(scope='module')
def forest_plan():
    scenario = Scenario.from_yaml(config_path('complex_forest.yaml'))
    result = plan(
        scenario, start=scenario.start, goal=scenario.goal, seed=1, population=20, iterations=20
    )
    assert result.feasible
    return scenario, result


def test_limits_hold_at_every_sample_and_it_ends_at_the_goal_at_rest(forest_plan):
    scenario, result = forest_plan
    V, A = scenario.max_speed, scenario.max_acceleration
    tp = time_waypoints(
        scenario.start, result.waypoints, scenario.goal, V, A, samples=len(result.path)
    )
    _check_limits(tp, V, A)
    np.testing.assert_allclose(tp.position, result.path, atol=1e-9)  # the path's points
    assert np.array_equal(tp.position[-1], scenario.goal)
    assert np.array_equal(tp.velocity[0], np.zeros(3))
    assert np.array_equal(tp.velocity[-1], np.zeros(3))
    assert tp.t[0] == 0.0 and np.all(np.diff(tp.t) > 0)
    # The limits are used, not merely respected: cruise at the speed limit.
    assert tp.speed.max() > 0.99 * V
    # No faster than the length allows, and not far off the trapezoid's time either.
    assert tp.duration >= result.length / V
    assert tp.duration < 1.3 * (result.length / V + V / A)


def test_velocity_and_acceleration_are_the_derivatives_of_the_samples(forest_plan):
    scenario, result = forest_plan
    tp = time_waypoints(scenario.start, result.waypoints, scenario.goal, 5.0, 2.0, samples=400)
    dt = tp.t[2:] - tp.t[:-2]
    fd_v = (tp.position[2:] - tp.position[:-2]) / dt[:, None]
    # Away from the ends (where the samples' time steps are most uneven): within 1 %.
    np.testing.assert_allclose(fd_v[5:-5], tp.velocity[6:-6], atol=0.01 * 5.0)
    fd_a = (tp.velocity[2:] - tp.velocity[:-2]) / dt[:, None]
    # Central differences of a piecewise-smooth profile: the bulk agrees closely.
    err = np.linalg.norm(fd_a - tp.acceleration[1:-1], axis=1)
    assert np.median(err) < 1e-3 * 2.0 and np.percentile(err, 90) < 1e-2 * 2.0


def test_it_retimes_when_the_limits_change(forest_plan):
    scenario, result = forest_plan
    args = (scenario.start, result.waypoints, scenario.goal)
    slow = time_waypoints(*args, 5.0, 2.0, samples=len(result.path))
    fast = time_waypoints(*args, 10.0, 8.0, samples=len(result.path))
    _check_limits(fast, 10.0, 8.0)
    # Speeds x c and accelerations x c^2 scale every time by 1 / c, exactly.
    np.testing.assert_allclose(fast.t, slow.t / 2.0, rtol=1e-6)
    np.testing.assert_array_equal(fast.position, slow.position)
    # A lower acceleration limit alone makes it slower, and holds.
    gentle = time_waypoints(*args, 5.0, 0.5, samples=len(result.path))
    _check_limits(gentle, 5.0, 0.5)
    assert gentle.duration > slow.duration + 1.0


def test_a_straight_line_takes_the_trapezoid_time():
    # Collinear control points: a straight spline of length 100; T = L / V + V / A.
    ctrl = np.array([[0.0, 0, 0], [10, 0, 0], [40, 0, 0], [70, 0, 0], [100, 0, 0]])
    tp = time_spline(ctrl, 5.0, 2.0, samples=200)
    _check_limits(tp, 5.0, 2.0)
    assert tp.duration == pytest.approx(100 / 5 + 5 / 2, rel=0.01)
    np.testing.assert_allclose(tp.yaw, 0.0, atol=1e-12)


def test_the_curvature_limits_the_speed_in_a_tight_turn():
    # A hairpin: the lateral acceleration v^2 kappa alone would exceed A at full speed.
    ctrl = np.array([[0.0, 0, 10], [30, 0, 10], [35, 5, 10], [30, 10, 10], [0, 10, 10]])
    V, A = 10.0, 1.0
    tp = time_spline(ctrl, V, A, samples=300)
    _check_limits(tp, V, A)
    middle = tp.speed[140:160]
    assert middle.max() < 0.8 * V


def test_heading_follows_the_travel_and_ends_at_the_goal_yaw():
    ctrl = np.array([[0.0, 0, 10], [20, 0, 10], [20, 20, 30], [40, 20, 30]])
    tp = time_spline(ctrl, 3.0, 1.0, samples=100)
    v = tp.velocity[1:-1]
    np.testing.assert_allclose(tp.yaw[1:-1], np.arctan2(v[:, 1], v[:, 0]), atol=1e-9)
    # The yaw rate is the time derivative of the yaw (central differences, unwrapped).
    yaw = np.unwrap(tp.yaw)
    fd = (yaw[2:] - yaw[:-2]) / (tp.t[2:] - tp.t[:-2])
    np.testing.assert_allclose(fd, tp.yaw_rate[1:-1], atol=0.02)
    assert tp.yaw_rate[0] == 0.0 and tp.yaw_rate[-1] == 0.0  # at rest
    turned = time_spline(ctrl, 3.0, 1.0, samples=100, goal_yaw=3 * math.pi / 2)
    assert turned.yaw[-1] == pytest.approx(-math.pi / 2)
    np.testing.assert_array_equal(turned.yaw[:-1], tp.yaw[:-1])


def test_a_vertical_climb_holds_the_yaw():
    ctrl = np.array([[0.0, 0, 0], [0, 0, 10], [0, 0, 20], [0, 0, 30]])
    tp = time_spline(ctrl, 2.0, 1.0, samples=50)
    _check_limits(tp, 2.0, 1.0)
    assert np.all(tp.yaw == tp.yaw[0]) and np.all(tp.yaw_rate == 0.0)


def test_the_samples_are_the_trajectory_module_samples():
    start, goal = np.array([1.0, 2, 3]), np.array([50.0, 60, 70])
    waypoints = np.array([[10.0, 30, 10], [40, 10, 50]])
    tp = time_waypoints(start, waypoints, goal, 4.0, 1.5, samples=37)
    B = basis_matrix(2, 37)
    np.testing.assert_allclose(tp.position, B @ np.vstack([start, waypoints, goal]), atol=1e-9)


@pytest.mark.parametrize(
    'speed, acc, field',
    [
        (0.0, 1.0, 'uav.max_speed'),
        (-1.0, 1.0, 'uav.max_speed'),
        (1.0, float('nan'), 'uav.max_acceleration'),
        (1.0, 0.0, 'uav.max_acceleration'),
    ],
)
def test_bad_limits_are_refused_naming_the_parameter(speed, acc, field):
    ctrl = np.array([[0.0, 0, 0], [1, 0, 0]])
    with pytest.raises(PlanInputError) as err:
        time_spline(ctrl, speed, acc)
    assert err.value.field == field


def test_a_path_of_zero_length_is_refused():
    with pytest.raises(PlanInputError, match='zero length'):
        time_spline(np.ones((4, 3)), 1.0, 1.0)


def test_the_scenario_carries_the_limits_with_their_ranges():
    scenario = Scenario.from_yaml(config_path('complex_forest.yaml'))
    params = scenario.to_parameters()
    assert params['uav.max_speed'] == 5.0 and params['uav.max_acceleration'] == 2.0
    again = Scenario.from_dict({**params, 'uav.max_speed': 7.5})
    assert again.max_speed == 7.5
    with pytest.raises(PlanInputError) as err:
        Scenario.from_dict({**params, 'uav.max_acceleration': 2000.0})
    assert err.value.field == 'uav.max_acceleration'


@pytest.mark.parametrize('options', [PAPER_MODE, {'more_waypoints': 8}])
def test_the_waypoints_of_every_mode_time_the_published_path(options):
    # The paper's mode and the pipeline with more waypoints: result.waypoints are the
    # control points of result.path, so the timed samples are the path's points.
    from grkoa_planner.settings import PlannerSettings

    scenario = Scenario.from_yaml(config_path('complex_forest.yaml'))
    kwargs = dict(options)
    if 'more_waypoints' in kwargs:
        kwargs = {'settings': PlannerSettings(more_waypoints=kwargs['more_waypoints'])}
    result = plan(
        scenario,
        start=scenario.start,
        goal=scenario.goal,
        seed=2,
        population=20,
        iterations=10,
        **kwargs,
    )
    tp = time_waypoints(
        scenario.start, result.waypoints, scenario.goal, 5.0, 2.0, samples=len(result.path)
    )
    np.testing.assert_allclose(tp.position, result.path, atol=1e-9)
