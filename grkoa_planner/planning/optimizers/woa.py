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
WOA, the Whale Optimization Algorithm (Mirjalili & Lewis 2016; docs/ALGORITHMS.md §3).

The reference code's semantics (§3.2): r1, r2, p and l are scalars per whale, the random
whale of the search move is drawn per dimension, and l follows the code's own schedule.
With the equal-budget fix (§0, §3.3) every one of the K update sweeps is followed by an
evaluation, N (K + 1) evaluations in all. Whales always move; the leader X* is the best
point ever evaluated.
"""

import math

import numpy as np

from .base import Optimizer
from ...settings import WOAHyper


class WOA(Optimizer):
    """
    Whale Optimization Algorithm, vectorised over the pod (§3.3).

    ``b``: spiral constant (Eq. 2.5). ``l_mode``: 'reference', l = (a2 - 1) U + 1 with a2
    from -1 to -2, or 'paper', l ~ U(-1, 1). ``per_dim_random``: the reference per-dimension
    random whale (True) or one random whale per row, the paper's vector form (False).
    """

    name = 'woa'

    Hyper = WOAHyper
    # The hyper-parameters (WOAHyper's fields), set by Optimizer.__init__.
    b: float
    l_mode: str
    per_dim_random: bool

    def _initialize(self) -> None:
        """Uniform pod, evaluated; the leader is kept by the base class (best_x)."""
        self.X = self._uniform(self.N)  # (N, D)
        self._evaluate(self.X)
        self._cols = np.arange(self.D)  # (D,)

    def _iterate(self, it: int) -> None:
        """Move every whale (§3.1-3.2), clip to the box, evaluate."""
        X, Xs, N, K, rng = self.X, self.best_x, self.N, self.K, self.rng
        a = 2 - 2 * it / K  # 2 -> 0, never 0
        r1, r2, p, ul = rng.random((4, N))  # (N,) each
        A = (2 * a * r1 - a)[:, None]  # (N, 1) Eq. 2.3
        C = (2 * r2)[:, None]  # (N, 1) Eq. 2.4
        if self.l_mode == 'reference':
            a2 = -1 - it / K  # -1 -> -2 (§3.2)
            l_ = (a2 - 1) * ul + 1  # (N,) in [a2, 1]
        else:
            l_ = 2 * ul - 1  # U(-1, 1), the paper
        if self.per_dim_random:
            Xr = X[rng.integers(N, size=(N, self.D)), self._cols]  # (N, D) may be itself
        else:
            Xr = X[rng.integers(N, size=N)]  # (N, D)
        encircle = Xs - A * np.abs(C * Xs - X)  # Eqs. 2.1-2.2
        search = Xr - A * np.abs(C * Xr - X)  # Eqs. 2.7-2.8
        spiral = (
            np.abs(Xs - X) * (np.exp(self.b * l_) * np.cos(2 * math.pi * l_))[:, None] + Xs
        )  # Eq. 2.5
        X = np.where((p < 0.5)[:, None], np.where(np.abs(A) < 1, encircle, search), spiral)
        self.X = np.minimum(np.maximum(X, self.lb), self.ub)  # clip, as the code
        self._evaluate(self.X)
