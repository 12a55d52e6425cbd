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

"""Trajectory: the clamped cubic B-spline and its basis matrix."""

from grkoa_planner.path.trajectory import basis_matrix, clamped_knots, polyline_length, Trajectory
import numpy as np
import pytest
from scipy.interpolate import BSpline


@pytest.mark.parametrize('n, m', [(1, 10), (2, 50), (5, 100), (8, 37)])
def test_basis_rows_sum_to_one_and_are_non_negative(n, m):
    B = basis_matrix(n, m)
    assert B.shape == (m, n + 2)
    np.testing.assert_allclose(B.sum(axis=1), 1.0, atol=1e-12)
    assert B.min() >= -1e-15


def test_spline_passes_through_start_and_goal_and_stays_in_hull():
    start, goal = np.array([10.0, 10.0, 50.0]), np.array([94.0, 89.0, 150.0])
    tr = Trajectory(start, goal, 5, 100)
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 100, (7, 15))
    P = tr.sample(X)
    assert P.shape == (7, 100, 3)
    np.testing.assert_allclose(P[:, 0], np.broadcast_to(start, (7, 3)), atol=1e-12)
    np.testing.assert_allclose(P[:, -1], np.broadcast_to(goal, (7, 3)), atol=1e-12)
    ctrl = tr.control_points(X)
    assert np.all(P >= ctrl.min(axis=1, keepdims=True) - 1e-9)
    assert np.all(P <= ctrl.max(axis=1, keepdims=True) + 1e-9)
    # The coordinate-first layout holds the same numbers.
    np.testing.assert_allclose(tr.sample_xyz(X), P.transpose(2, 0, 1), atol=1e-12)


def test_matrix_product_equals_scipy_spline_per_candidate():
    start, goal = np.zeros(3), np.array([1.0, 2.0, 3.0])
    tr = Trajectory(start, goal, 4, 25)
    X = np.random.default_rng(3).normal(size=(3, 12))
    ctrl = tr.control_points(X)
    t = clamped_knots(6, 3)
    u = np.linspace(0, 1, 25)
    for i in range(3):
        ref = BSpline(t, ctrl[i], 3)(u)
        np.testing.assert_allclose(tr.sample(X)[i], ref, atol=1e-12)


def test_straight_control_polygon_gives_straight_path_of_that_length():
    start, goal = np.array([0.0, 0.0, 0.0]), np.array([3.0, 4.0, 12.0])
    tr = Trajectory(start, goal, 3, 50)
    X = np.linspace(start, goal, 5)[1:-1].reshape(1, -1)
    assert polyline_length(tr.sample(X))[0] == pytest.approx(13.0)


@pytest.mark.parametrize(
    'n, m, field',
    [(0, 10, 'planner.waypoints'), (2.5, 10, 'planner.waypoints'), (3, 1, 'planner.samples')],
)
def test_bad_sizes_raise_naming_the_parameter(n, m, field):
    with pytest.raises(ValueError, match=field):
        basis_matrix(n, m)


def test_basis_is_built_once_per_size_and_read_only():
    from grkoa_planner.path.trajectory import basis_matrix

    a = basis_matrix(7, 123)
    assert basis_matrix(7, 123) is a  # kept, not built again
    assert not a.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 2.0
    b = basis_matrix(8, 123)
    assert b.shape == (123, 10) and b is not a
