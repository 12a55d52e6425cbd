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
An objective that can be interrupted between chunks of a population's evaluation.

``plan(should_stop=...)`` polls ``should_stop`` once per iteration; with a large population
one iteration's evaluation can take seconds. ``StoppableObjective`` evaluates a batch in
chunks of rows, polls ``should_stop`` between chunks, and raises ``Stopped`` when asked:
a stop then takes effect within one chunk. The objective is row-wise (each row's cost
depends on that row only), so chunking does not change the values.
"""

from typing import Callable

import numpy as np

from .optimizers.base import OptimizeResult
from ..limits import CHECK_WORK
from ..settings import CHECK_POINT_OVERHEAD

# Terrain and threat terms per chunk: a few milliseconds of numpy work.
CHUNK_WORK = 200_000


class Stopped(Exception):
    """Raised inside an evaluation (an optimiser's or the refinement's) to stop it."""


def chunk_rows(
    samples: int, hills: int, threats: int, work: int = CHUNK_WORK, check_points: int = 0
) -> int:
    """
    Rows per chunk so that one chunk computes about ``work`` terrain/threat terms.

    ``check_points``: the most terrain check points one row can need inside its segments
    (``settings.row_check_points``); a chunk's check points, which only a path that cuts
    the terrain needs, keep within the per-row limit ``limits.CHECK_WORK`` of them.
    """
    per_row = max(1, int(samples)) * (int(hills) + int(threats) + 4)
    rows = max(1, int(work // per_row))
    if check_points:
        check = float(check_points) * (int(hills) + CHECK_POINT_OVERHEAD)
        rows = min(rows, max(1, int(CHECK_WORK // check)))
    return rows


class StoppableObjective:
    """Wrap ``objective`` (N, D) -> (N,): evaluate in chunks, stop between them."""

    def __init__(
        self,
        objective: Callable[[np.ndarray], np.ndarray],
        should_stop: Callable[[], bool],
        rows: int,
    ):
        self.objective = objective
        self.should_stop = should_stop
        self.rows = max(1, int(rows))

    def __call__(self, X: np.ndarray) -> np.ndarray:
        # No poll before the first chunk: a batch of one chunk polls nothing more than the
        # optimiser's per-iteration callback does.
        n = X.shape[0]
        if n <= self.rows:
            return self.objective(X)
        out = np.empty(n)
        for i in range(0, n, self.rows):
            if i and self.should_stop():
                raise Stopped()
            rows = slice(i, i + self.rows)
            out[rows] = self.objective(X[rows])
        return out


def stopped_result(optimizer, lb: np.ndarray, ub: np.ndarray) -> OptimizeResult:
    """Return the result of an optimiser interrupted by ``Stopped``: its best so far."""
    best = getattr(optimizer, 'best_x', None)
    x = best.copy() if best is not None else (np.asarray(lb) + np.asarray(ub)) / 2.0
    best_f = float(getattr(optimizer, 'best_f', np.inf))
    return OptimizeResult(
        x=x,
        fun=best_f,
        history=np.array([best_f]),
        evaluations=int(getattr(optimizer, 'evaluations', 0)),
        iterations=0,
        stopped=True,
    )
