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
Global-best PSO with linearly decreasing inertia (docs/ALGORITHMS.md §4).

Fully connected topology: every particle sees the swarm's best ever (synchronous gbest,
updated after the whole swarm). Particles always move: no greedy selection of X.
Kennedy & Eberhart (1995), with the inertia weight of Shi & Eberhart (1998).
"""

import numpy as np

from .base import inertia, Optimizer, pso_velocity
from ...settings import PSOHyper


class PSO(Optimizer):
    """
    gbest PSO: inertia w_max -> w_min over the iterations, clamp, clip + reflect.

    ``w_max``, ``w_min``: inertia schedule; ``c1``, ``c2``: cognitive and social
    coefficients; ``vmax_frac``: |V| <= vmax_frac * (ub - lb).
    """

    name = 'pso'

    Hyper = PSOHyper
    # The hyper-parameters (PSOHyper's fields), set by Optimizer.__init__.
    w_max: float
    w_min: float
    c1: float
    c2: float
    vmax_frac: float

    def _initialize(self) -> None:
        """X uniform, V = 0 (as SPSO/Yarpiz), personal bests = the first positions."""
        self.X = self._uniform(self.N)  # (N, D)
        self.V = np.zeros_like(self.X)  # (N, D)
        self.fP = np.array(self._evaluate(self.X), dtype=float)  # (N,) own copy
        self.P = self.X.copy()  # (N, D) personal bests
        self._vmax = self.vmax_frac * (self.ub - self.lb)  # (D,)

    def _iterate(self, k: int) -> None:
        """One sweep, steps 1-6 of §4."""
        X, lb, ub, vmax = self.X, self.lb, self.ub, self._vmax
        w = inertia(self.w_max, self.w_min, k, self.K)  # 1. ends at w_min
        r1, r2 = self.rng.random((2, self.N, self.D))  # (N, D) each
        V = pso_velocity(
            self.V, X, self.P, self.best_x - X, r1, r2, w, self.c1, self.c2, vmax
        )  # 2. and 3. clamp
        X = X + V  # 4. move
        hit = (X < lb) | (X > ub)  # (N, D)
        self.X = np.minimum(np.maximum(X, lb), ub)  # 5. clip ...
        self.V = np.where(hit, -V, V)  # ... and mirror V
        f = self._evaluate(self.X)  # 6.
        better = f < self.fP  # (N,)
        self.P[better] = self.X[better]
        self.fP[better] = f[better]
