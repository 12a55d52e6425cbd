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
The small interface every optimiser shares.

An optimiser minimises a vectorised objective ``f(X: (N, D)) -> (N,)`` over a box
``[lb, ub]``. It knows nothing of paths or of ROS. The driving loop lives here, once:
a subclass implements only two hooks, ``_initialize`` (build and evaluate the first
population) and ``_iterate(k)`` (one sweep: propose, evaluate, select), and calls
``self._evaluate`` for every batch so that the evaluation count and the best-so-far are
kept in one place.

Stopping: ``callback`` is called after every sweep and may stop the run there. A sweep
that is long in itself (KOA's sequential order moves one planet at a time) also calls
``self._poll()`` between its steps; it ends the run at once when ``should_stop`` turns
true, keeping the best point evaluated so far. A poll reads the flag only: a run that is
not stopped is the same, bit for bit, with or without ``should_stop``.

Budget: every algorithm evaluates ``N`` points at initialisation and ``N`` per iteration,
``N * (K + 1)`` in all (docs/ALGORITHMS.md §0).
"""

from dataclasses import dataclass, fields
from typing import Any, Callable, cast, Optional

import numpy as np

from ...errors import PlanInputError, UNKNOWN_PARAMETER
from ...settings import check_integer

Objective = Callable[[np.ndarray], np.ndarray]
# callback(iteration, best_cost) -> truthy to stop. iteration 0 is the initial population.
Callback = Callable[[int, float], Optional[bool]]


class _Interrupted(Exception):
    """Raised by ``Optimizer._poll`` inside a sweep; caught by ``minimize``."""


@dataclass(frozen=True)
class OptimizeResult:
    """What a run returns, whatever the algorithm."""

    x: np.ndarray  # (D,) best point found
    fun: float  # objective at x
    history: np.ndarray  # (iterations_done + 1,) best cost after init and each sweep
    evaluations: int  # objective evaluations used (rows evaluated)
    iterations: int  # sweeps completed
    stopped: bool  # True if the callback or should_stop ended the run early


class Optimizer:
    """
    Base class: owns the loop, the budget, the best-so-far and the callback.

    Subclasses set ``name`` and ``Hyper`` (their settings dataclass) and implement
    ``_initialize`` and ``_iterate``. The constructor takes a ``Hyper`` instance and/or
    keyword overrides of its fields, validated by the dataclass (naming the field and the
    value on error); each field is also an attribute of the optimiser.
    """

    name = 'base'
    Hyper: Any = None  # the settings dataclass of the hyper-parameters (settings.py)

    def __init__(self, hyper=None, **overrides):
        if self.Hyper is None:
            if hyper is not None or overrides:
                raise PlanInputError(
                    f'{self.name}: unknown hyper-parameter(s) {sorted(overrides)}',
                    code=UNKNOWN_PARAMETER,
                )
            return
        h = self.Hyper() if hyper is None else hyper
        if type(h) is not self.Hyper:
            raise PlanInputError(
                f'{self.name}: hyper={h!r} must be a {self.Hyper.__name__}',
                self.Hyper.PREFIX.rstrip('.'),
            )
        self.hyper = h.replace(**overrides) if overrides else h
        for f in fields(self.hyper):
            setattr(self, f.name, getattr(self.hyper, f.name))

    # ---- the public entry point -------------------------------------------------------
    def minimize(
        self,
        objective: Objective,
        lb,
        ub,
        population: int,
        iterations: int,
        rng: np.random.Generator,
        callback: Optional[Callback] = None,
        init: Optional[np.ndarray] = None,
        should_stop: Optional[Callable[[], bool]] = None,
    ) -> OptimizeResult:
        """
        Minimise ``objective`` over the box; see the module docstring for the budget.

        ``init`` (k, D), k <= population, optional: points that replace the first k rows of
        the uniform initial population (clipped to the box). The uniform draw is made in
        full all the same, so the random stream, and every later step, is that of a run
        without ``init`` apart from those rows.

        ``should_stop`` (optional, ``() -> bool``) is polled inside a sweep by the
        optimisers whose sweep is a long loop (see the module text). A run stopped inside a
        sweep returns the best point evaluated so far; its ``history`` and ``iterations``
        count the completed sweeps only.
        """
        lb = np.asarray(lb, dtype=float)
        ub = np.asarray(ub, dtype=float)
        _check_problem(lb, ub, population, iterations, rng)
        self._init = _check_init(init, lb, ub, population)
        self.f = objective
        self.lb, self.ub = lb, ub  # (D,)
        self.N, self.D, self.K = int(population), lb.size, int(iterations)
        self.rng = rng
        self.evaluations = 0
        self.best_x = None
        self.best_f = np.inf
        self._should_stop = should_stop
        self._initialize()
        history = [self.best_f]
        stopped = bool(callback and callback(0, self.best_f))
        k = 0
        try:
            while not stopped and k < self.K:
                self._iterate(k)
                k += 1
                history.append(self.best_f)
                stopped = bool(callback and callback(k, self.best_f)) and k < self.K
        except _Interrupted:
            stopped = True
        finally:
            self._should_stop = None
        # best_x is set by the first _evaluate (of the initial population).
        return OptimizeResult(
            x=cast(np.ndarray, self.best_x).copy(),
            fun=float(self.best_f),
            history=np.asarray(history, dtype=float),
            evaluations=self.evaluations,
            iterations=k,
            stopped=stopped,
        )

    # ---- helpers for subclasses -------------------------------------------------------
    def _evaluate(self, X: np.ndarray) -> np.ndarray:
        """Evaluate a batch X (n, D) -> (n,), count it and update the best-so-far."""
        fx = np.asarray(self.f(X), dtype=float)
        if fx.shape != (X.shape[0],):
            raise ValueError(f'objective returned shape {fx.shape}, expected ({X.shape[0]},)')
        self.evaluations += X.shape[0]
        i = int(np.argmin(fx))
        if fx[i] < self.best_f:
            self.best_f = float(fx[i])
            self.best_x = X[i].copy()
        return fx

    def _poll(self) -> None:
        """End the run here if ``should_stop`` says so (between the steps of a long sweep)."""
        should_stop = getattr(self, '_should_stop', None)
        if should_stop is not None and should_stop():
            raise _Interrupted()

    def _uniform(self, n: int) -> np.ndarray:
        """Draw n points uniformly in the box: (n, D); the first draw takes ``init``."""
        X = self.lb + self.rng.random((n, self.D)) * (self.ub - self.lb)
        init, self._init = getattr(self, '_init', None), None
        if init is not None:
            k = min(len(init), n)
            X[:k] = init[:k]
        return X

    # ---- hooks --------------------------------------------------------------------------
    def _initialize(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _iterate(self, k: int) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


def _check_problem(lb, ub, population, iterations, rng):
    if lb.ndim != 1 or lb.shape != ub.shape or lb.size == 0:
        raise ValueError(
            f'bounds: lb shape {lb.shape} and ub shape {ub.shape} must be equal, non-empty vectors'
        )
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        raise ValueError('bounds: lb and ub must be finite')
    if np.any(ub <= lb):
        j = int(np.argmax(ub <= lb))
        raise ValueError(f'bounds: ub[{j}]={ub[j]} must exceed lb[{j}]={lb[j]}')
    check_integer('population', population, 2)
    check_integer('iterations', iterations, 0)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng={rng!r} must be a numpy.random.Generator')


def inertia(w_max: float, w_min: float, k: int, K: int) -> float:
    """PSO inertia of sweep k of K, linear from w_max down to w_min at the last sweep."""
    return w_max - (k + 1) * (w_max - w_min) / K


def _check_init(init, lb, ub, population):
    """Validate an initial population ``init`` (k, D): None or a clipped float copy."""
    if init is None:
        return None
    X = np.array(init, dtype=float, ndmin=2)
    if X.ndim != 2 or X.shape[1] != lb.size or X.shape[0] > population:
        raise ValueError(f'init shape {X.shape} must be (k <= {population}, {lb.size})')
    if not np.all(np.isfinite(X)):
        raise ValueError('init holds a non-finite number')
    return np.minimum(np.maximum(X, lb), ub)


def pso_velocity(V, X, P, to_best, r1, r2, w, c1, c2, vmax) -> np.ndarray:
    """
    Return the clamped PSO velocity update (N, D); shared by PSO and GRKOA's G3 term.

    ``V`` the previous velocity, ``X`` the positions, ``P`` the personal bests,
    ``to_best`` the global best minus X, ``r1``/``r2`` uniform draws, all (N, D);
    ``vmax`` (D,) the clamp: V = clip(w V + c1 r1 (P - X) + c2 r2 to_best, -vmax, vmax).
    """
    V = w * V + c1 * r1 * (P - X) + c2 * r2 * to_best
    return np.minimum(np.maximum(V, -vmax), vmax)
