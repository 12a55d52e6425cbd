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
One call that ties scenario, settings, trajectory, cost and optimiser together.

``plan()`` is two steps, public for callers that need the seam (benchmarks that count or
time the objective): ``build_problem`` checks the inputs and builds the cost, ``solve``
runs the optimiser on it and checks the path.
"""

from dataclasses import dataclass
import time
from typing import Any, Callable, Mapping, Optional

import numpy as np

from . import kernels, pipeline
from .optimizers import make_optimizer
from .stoppable import chunk_rows, StoppableObjective, Stopped, stopped_result
from ..errors import GOAL_EQUALS_START, PlanInputError
from ..path.cost import check_path, PathCheck, PathCost
from ..settings import (
    check_integer,
    check_resources,
    CostSettings,
    hyper_for,
    PlannerSettings,
    row_check_points,
)
from ..world.scenario import Scenario

PAPER_WAYPOINTS = 5  # the paper's n: planner.waypoints 0 keeps it in the paper's mode


@dataclass(frozen=True, eq=False)
class PlanResult:
    """The outcome of one plan; see the README for the contract of each field."""

    path: np.ndarray  # (M, 3) smoothed trajectory, start to goal
    waypoints: np.ndarray  # (n, 3) optimised intermediate waypoints
    length: float  # polyline length of path
    cost: float  # objective value of the best solution
    feasible: bool  # no violation anywhere along the path, segments included
    history: np.ndarray  # (iterations done + 1,) best cost after init and each sweep
    evaluations: int  # objective evaluations used by the optimiser
    seconds: float  # wall time of the optimisation
    algorithm: str = 'grkoa'
    seed: int = 0  # the seed actually used (a fresh one when asked for -1)
    stopped: bool = False  # should_stop ended the run early
    check: Optional[PathCheck] = None  # where the path fails, if it does
    # The pipeline (pipeline.py); the paper's GRKOA is refine=False, seeding='random'.
    seeding: str = 'random'  # the seeding actually used: 'corridors' or 'random'
    corridors: int = 0  # corridors found by the lattice search (seeding='corridors')
    refined: bool = False  # the refinement shortened the optimiser's best path
    refine_evaluations: int = 0  # the refinement's, of its objective and gradient
    notes: str = ''  # e.g. why corridor seeding fell back to random seeding

    @property
    def reason(self) -> str:
        """Explain in one line why the path is infeasible (``PathCheck.describe``; '' if not)."""
        if self.feasible or self.check is None:
            return ''
        return self.check.describe()


class _Unset:
    """The default of a ``plan()`` argument: take the setting from the file, else default."""

    def __repr__(self):
        return '<from the scenario file, else the default>'


UNSET = _Unset()


@dataclass(frozen=True, eq=False)
class Problem:
    """
    One planning problem, built and not yet solved.

    ``build_problem`` makes it, ``solve`` runs it.

    ``objective`` is what the optimiser minimises: ``cost`` itself, unless a caller (a
    benchmark counting or timing calls) swaps in a wrapper with
    ``dataclasses.replace(problem, objective=wrapper)``.
    """

    scenario: Scenario
    settings: PlannerSettings
    hyper: Any  # the optimiser's hyper-parameter dataclass
    cost: PathCost
    objective: Callable[[np.ndarray], np.ndarray]
    lb: np.ndarray  # (3n,)
    ub: np.ndarray  # (3n,)

    @property
    def algorithm(self) -> str:
        return self.settings.algorithm


def resolve_seed(seed: Optional[int]) -> int:
    """-1 or None -> a fresh seed from OS entropy; otherwise the seed itself (>= 0)."""
    if seed is None or (
        not isinstance(seed, bool) and isinstance(seed, (int, np.integer)) and seed == -1
    ):
        return int(np.random.SeedSequence().generate_state(1, dtype=np.uint32)[0])
    return check_integer('planner.seed', seed, 0)


def resolve_settings(
    scenario: Scenario, settings: Optional[PlannerSettings] = None, **explicit
) -> PlannerSettings:
    """
    Return the settings a plan uses: ``explicit`` (not UNSET) over ``settings``, the file.

    ``settings`` defaults to the scenario file's ``planner.*``/``cost.*`` keys
    (``Scenario.extra``) over the defaults of settings.py. ``explicit`` takes the names of
    ``PlannerSettings`` fields (``algorithm``, ``population``, ``seed``, ...); ``seed=None``
    means -1 (a fresh seed); ``cost_options`` may be a ``CostSettings`` or a mapping of
    its fields.
    """
    if settings is None:
        settings = PlannerSettings.from_parameters(scenario.extra)
    elif not isinstance(settings, PlannerSettings):
        raise PlanInputError(f'settings={settings!r} must be a PlannerSettings', 'settings')
    changes = {k: v for k, v in explicit.items() if v is not UNSET}
    if 'seed' in changes and changes['seed'] is None:
        changes['seed'] = -1
    cost_options = changes.pop('cost_options', None)
    if cost_options is not None:
        changes['cost'] = (
            cost_options
            if isinstance(cost_options, CostSettings)
            else settings.cost.replace(**dict(cost_options))
        )
    return settings.replace(**changes) if changes else settings


def _route_waypoints(scenario, start, goal, s: PlannerSettings) -> int:
    """Waypoints from the route (corridors.route_waypoints) for planner.waypoints 0."""
    from .corridors import route_waypoints

    probe = PathCost(
        scenario, start, goal, n_waypoints=PAPER_WAYPOINTS, samples=s.samples, **s.cost.options()
    )
    return route_waypoints(probe)


def is_paper_mode(settings: PlannerSettings) -> bool:
    """Tell whether settings are the paper's GRKOA: no refinement, random seeding."""
    return not settings.refine and settings.seeding == 'random'


def build_problem(
    scenario: Scenario,
    start=None,
    goal=None,
    settings: Optional[PlannerSettings] = None,
    hyper=None,
) -> Problem:
    """
    Check the inputs and build the cost of one plan (no optimisation yet).

    ``settings`` defaults to ``resolve_settings(scenario)``; ``hyper`` (a hyper-parameter
    dataclass, or a mapping of overrides) replaces the algorithm's hyper-parameters of
    ``settings``. Raises PlanInputError (``RESOURCE_LIMIT`` for sizes beyond the memory
    budget, ``GOAL_EQUALS_START``, ...).
    """
    if not isinstance(scenario, Scenario):
        raise PlanInputError(f'scenario={scenario!r} must be a Scenario', 'scenario')
    s = resolve_settings(scenario, settings)
    h = s.hyper()
    if hyper is not None:
        h = (
            h.replace(**dict(hyper))
            if isinstance(hyper, Mapping)
            else hyper_for(s.algorithm, hyper)
        )
    check_resources(s, scenario=scenario)
    start = scenario.start if start is None else start
    goal = scenario.goal if goal is None else goal
    if s.waypoints == 0:  # from the route; the paper's n in the paper's mode
        s = s.replace(
            waypoints=PAPER_WAYPOINTS
            if is_paper_mode(s)
            else _route_waypoints(scenario, start, goal, s)
        )
        check_resources(s)
    cost = PathCost(
        scenario,
        start,
        goal,
        n_waypoints=s.waypoints,
        samples=s.samples,
        local_margin=not is_paper_mode(s),
        compiled=None if is_paper_mode(s) else kernels.path_terms,
        **s.cost.options(),
    )
    if np.allclose(cost.start, cost.goal):
        raise PlanInputError(
            f'goal={cost.goal.tolist()} equals start={cost.start.tolist()}',
            'goal',
            GOAL_EQUALS_START,
        )
    return Problem(
        scenario=scenario, settings=s, hyper=h, cost=cost, objective=cost, lb=cost.lb, ub=cost.ub
    )


def solve(
    problem: Problem,
    on_iteration: Optional[Callable[[int, float], None]] = None,
    should_stop: Optional[Callable[[], bool]] = None,
) -> PlanResult:
    """Run the optimiser on a built problem and check the resulting path."""
    s = problem.settings
    optimizer = make_optimizer(s.algorithm, problem.hyper)
    used_seed = resolve_seed(s.seed)

    def callback(k: int, best: float) -> bool:
        if on_iteration is not None:
            on_iteration(k, best)
        return bool(should_stop is not None and should_stop())

    # With should_stop, the population is evaluated in chunks with a stop check between
    # them, so a stop takes effect within one chunk even for a large population.
    sc = problem.scenario
    objective = (
        problem.objective
        if should_stop is None
        else StoppableObjective(
            problem.objective,
            should_stop,
            chunk_rows(
                s.samples, sc.n_hills, sc.n_effective_threats, check_points=row_check_points(s, sc)
            ),
        )
    )
    t0 = time.perf_counter()
    cost, extra_fields = problem.cost, {}
    try:
        if s.refine or s.seeding != 'random':
            res, out = pipeline.run(
                cost,
                optimizer,
                s.population,
                s.iterations,
                used_seed,
                callback,
                s.refine,
                s.seeding,
                should_stop=should_stop,
                more_waypoints=s.more_waypoints,
                stall_iterations=s.stall_iterations,
                cost_factory=lambda k: PathCost(
                    sc,
                    cost.start,
                    cost.goal,
                    n_waypoints=k,
                    samples=s.samples,
                    local_margin=True,
                    compiled=kernels.path_terms,
                    **s.cost.options(),
                ),
                objective=objective,
            )
            x, fun, stopped = out.x, out.fun, res.stopped or out.refine_stopped
            cost = out.cost
            extra_fields = {
                'seeding': out.seeding_used,
                'corridors': out.corridors,
                'refined': out.refined,
                'refine_evaluations': out.refine_evaluations,
                'notes': out.notes,
            }
            if s.refine and not stopped and on_iteration is not None:
                on_iteration(res.iterations + 1, fun)  # one more report: after refinement
        else:
            res = optimizer.minimize(
                objective,
                problem.lb,
                problem.ub,
                s.population,
                s.iterations,
                np.random.default_rng(used_seed),
                callback=callback,
                should_stop=should_stop,
            )
            x, fun, stopped = res.x, res.fun, res.stopped
    except Stopped:
        res = stopped_result(optimizer, problem.lb, problem.ub)
        x, fun, stopped = res.x, res.fun, True
    seconds = time.perf_counter() - t0
    path = cost.path(x)
    check = check_path(problem.scenario, path)
    return PlanResult(
        path=path,
        waypoints=x.reshape(-1, 3).copy(),
        length=float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
        cost=float(fun),
        feasible=check.feasible,
        history=res.history,
        evaluations=res.evaluations,
        seconds=seconds,
        algorithm=s.algorithm,
        seed=used_seed,
        stopped=stopped,
        check=check,
        **extra_fields,
    )


def plan(
    scenario: Scenario,
    start=None,
    goal=None,
    algorithm: str = UNSET,
    population: int = UNSET,
    iterations: int = UNSET,
    seed: Optional[int] = UNSET,
    on_iteration: Optional[Callable[[int, float], None]] = None,
    should_stop: Optional[Callable[[], bool]] = None,
    waypoints: Optional[int] = UNSET,
    samples: Optional[int] = UNSET,
    hyper: Optional[Mapping[str, Any]] = None,
    cost_options: Optional[Mapping[str, Any]] = None,
    refine: bool = UNSET,
    seeding: str = UNSET,
    settings: Optional[PlannerSettings] = None,
    more_waypoints: int = UNSET,
    stall_iterations: int = UNSET,
) -> PlanResult:
    """
    Plan a smoothed path from start to goal.

    ``start``/``goal`` default to the scenario's. Every other setting comes, in this order,
    from the explicit argument, else from ``settings`` (a ``PlannerSettings``) if given,
    else from the scenario file's ``planner.*``/``cost.*`` keys, else from the defaults of
    settings.py (grkoa, population 30, 50 iterations, seed 0, 5 waypoints, 100 samples).
    ``seed=None`` or -1 draws a fresh seed. ``hyper`` holds the algorithm's
    hyper-parameters (a dataclass of settings.py, or a mapping of overrides);
    ``cost_options`` the cost options (a ``CostSettings`` or a mapping:
    ``check_spacing``, ``threat_weight``, ``penalty``). Invalid input raises
    ``PlanInputError`` (a ValueError) naming the field and value, with a code.
    ``plan()`` is ``solve(build_problem(...))``.
    """
    if not isinstance(scenario, Scenario):
        raise PlanInputError(f'scenario={scenario!r} must be a Scenario', 'scenario')
    # None meant "the file's, else the default" for these two before settings existed.
    waypoints = UNSET if waypoints is None else waypoints
    samples = UNSET if samples is None else samples
    s = resolve_settings(
        scenario,
        settings,
        algorithm=algorithm,
        population=population,
        iterations=iterations,
        seed=seed,
        waypoints=waypoints,
        samples=samples,
        refine=refine,
        seeding=seeding,
        more_waypoints=more_waypoints,
        stall_iterations=stall_iterations,
        cost_options=UNSET if cost_options is None else cost_options,
    )
    return solve(build_problem(scenario, start, goal, s, hyper=hyper), on_iteration, should_stop)
