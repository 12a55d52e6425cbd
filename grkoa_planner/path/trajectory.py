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
Clamped cubic B-spline trajectories (docs/ALGORITHMS.md), vectorised over a population.

The control polygon is ``start, P_1 .. P_n, goal``. A clamped knot vector (the end knots
repeated k + 1 times) makes the curve pass through start and goal; the B-spline basis is
non-negative and sums to 1, so the curve stays inside the control points' convex hull.
The basis at the M sample parameters is computed once, by scipy, as an ``(M, n + 2)``
matrix ``B``; a population's paths are then one matrix product ``B @ ctrl``.
"""

import functools
from typing import Optional

import numpy as np
from scipy.interpolate import BSpline

from ..settings import check_integer


def clamped_knots(n_ctrl: int, k: int) -> np.ndarray:
    """Clamped uniform knot vector for n_ctrl control points of degree k: (n_ctrl + k + 1,)."""
    inner = np.linspace(0.0, 1.0, n_ctrl - k + 1)[1:-1]
    return np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])


def basis_matrix(n_waypoints: int, samples: int, degree: int = 3) -> np.ndarray:
    """
    Return B (samples, n_waypoints + 2): row m holds the basis at parameter u_m.

    The degree drops to ``n_ctrl - 1`` when there are too few control points for a cubic.
    Rows sum to 1, the first row is (1, 0, ..., 0) and the last (0, ..., 0, 1). The array
    is read-only and shared: the last few sizes are kept, so that validating a parameter
    change or starting a plan does not build the same basis again.
    """
    check_integer('planner.waypoints', n_waypoints, 1)
    check_integer('planner.samples', samples, 2)
    return _basis(int(n_waypoints), int(samples), int(degree))


@functools.lru_cache(maxsize=4)  # at most 4 x 8 MB at the node's budget (1e6 entries)
def _basis(n_waypoints: int, samples: int, degree: int) -> np.ndarray:
    n_ctrl = int(n_waypoints) + 2
    k = min(int(degree), n_ctrl - 1)
    t = clamped_knots(n_ctrl, k)
    u = np.linspace(0.0, 1.0, int(samples))
    # A spline whose coefficients are the identity evaluates every basis function at once.
    B = BSpline(t, np.eye(n_ctrl), k, extrapolate=False)(u)
    B[-1] = 0.0
    B[-1, -1] = 1.0  # u = 1 is the closed right end; make it exact whatever scipy returns
    B = np.ascontiguousarray(B)
    B.flags.writeable = False
    return B


def path_spline(control_points) -> BSpline:
    """
    Return the clamped B-spline of a control polygon (n_ctrl, 3): u in [0, 1] -> (3,).

    The same curve that ``basis_matrix`` samples (degree 3, lower with fewer than four
    control points); its ``derivative()`` gives the analytic velocity along u.
    """
    ctrl = np.asarray(control_points, dtype=float).reshape(-1, 3)
    if ctrl.shape[0] < 2:
        raise ValueError(f'a path spline needs at least 2 control points, not {ctrl.shape[0]}')
    k = min(3, ctrl.shape[0] - 1)
    return BSpline(clamped_knots(ctrl.shape[0], k), ctrl, k)


class Trajectory:
    """Maps decision vectors (N, 3n) to sampled paths (N, M, 3) for fixed start and goal."""

    def __init__(self, start, goal, n_waypoints: int, samples: int):
        self.start = np.asarray(start, dtype=float).reshape(3)
        self.goal = np.asarray(goal, dtype=float).reshape(3)
        self.n = int(n_waypoints)
        self.B = basis_matrix(n_waypoints, samples)  # (M, n + 2)
        # Start and goal are constants: fold their contribution into one offset.
        self._B_inner = np.ascontiguousarray(self.B[:, 1:-1])  # (M, n)
        self._offset = np.outer(self.B[:, 0], self.start) + np.outer(
            self.B[:, -1], self.goal
        )  # (M, 3)
        self._B_inner_T = np.ascontiguousarray(self._B_inner.T)  # (n, M)
        self._offset_T = np.ascontiguousarray(self._offset.T)[:, None, :]  # (3, 1, M)
        self._B_inner.flags.writeable = False
        self._offset.flags.writeable = False
        self._pinv: Optional[np.ndarray] = None  # inner_pinv's, when first asked for

    @property
    def samples(self) -> int:
        return self.B.shape[0]

    @property
    def inner_basis(self) -> np.ndarray:
        """(M, n): each sample's weights on the waypoints (B without its end columns)."""
        return self._B_inner

    @property
    def offset(self) -> np.ndarray:
        """(M, 3): each sample's part from the fixed start and goal."""
        return self._offset

    @property
    def inner_pinv(self) -> np.ndarray:
        """(n, M): the pseudo-inverse of ``inner_basis`` (least-squares fits), computed once."""
        if self._pinv is None:
            pinv = np.linalg.pinv(self._B_inner)
            pinv.flags.writeable = False
            self._pinv = pinv
        return self._pinv

    def control_points(self, X: np.ndarray) -> np.ndarray:
        """(N, 3n) -> (N, n + 2, 3) control polygons."""
        W = np.asarray(X, dtype=float).reshape(-1, self.n, 3)
        N = W.shape[0]
        return np.concatenate(
            [np.broadcast_to(self.start, (N, 1, 3)), W, np.broadcast_to(self.goal, (N, 1, 3))],
            axis=1,
        )

    def sample(self, X: np.ndarray) -> np.ndarray:
        """(N, 3n) decision vectors -> (N, M, 3) sampled paths, one matrix product."""
        W = np.asarray(X, dtype=float).reshape(-1, self.n, 3)  # (N, n, 3)
        return np.matmul(self._B_inner, W) + self._offset  # (N, M, 3)

    def sample_xyz(self, X: np.ndarray) -> np.ndarray:
        """
        (N, 3n) -> (3, N, M): the same samples, coordinate first and contiguous.

        The cost works on whole x, y and z planes; this layout keeps numpy's inner loops
        on the long sample axis instead of on a trailing axis of length 3.
        """
        W = np.asarray(X, dtype=float).reshape(-1, self.n, 3).transpose(2, 0, 1)  # (3,N,n)
        Q = np.matmul(W, self._B_inner_T)  # (3, N, M)
        Q += self._offset_T
        return Q


def polyline_length(P: np.ndarray) -> np.ndarray:
    """Length of polylines P (..., M, 3) -> (...)."""
    d = np.diff(P, axis=-2)
    return np.sqrt(np.einsum('...i,...i->...', d, d)).sum(axis=-1)
