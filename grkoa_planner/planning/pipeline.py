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
The planning pipeline: informed start, the chosen optimiser as global search, refinement.

1. Seeding (``seeding='corridors'``): the waypoints of a few topologically distinct
   free-space corridors (corridors.py: the lattice's first CORRIDORS, and up to
   EXTRA_CORRIDORS of the next ones whose start costs less by the objective than the
   dearest of those; of each corridor's two fits, evenly by arc length and at its bends,
   the cheaper), each with jittered copies, replace part of the optimiser's uniform
   initial population; the rest stays uniform. When the lattice search finds no
   corridor (start or goal boxed in), the population is all uniform and the result says
   so.
2. Global search: the optimiser, unchanged, on the planner's objective. An archive kept
   on the side records the best few *distinct* candidates it evaluated (waypoints farther
   apart than a separation), so that the refinement does not see one corridor only. With
   the refinement on, it ends at its stall (``stall_iterations`` iterations in a row
   without progress; ``planner.stall_iterations``, default 5): seeded by the corridors its
   best rarely moves, and the refinement does the rest (docs/RESULTS.md, "Speed, sixth
   pass").
3. Refinement (``refine=True``): L-BFGS-B with analytic gradients (refine.py) from each
   archived candidate and from each corridor (both its fits): a few iterations from every
   start, then to convergence from the most promising ones that are apart (one full
   refinement per route). A refined path replaces the best one only if it costs less,
   the objective finds no violation and ``check_path`` accepts it;
   a refined path that either rejects is refined again with the objective's full terrain
   margin, then with a stiffer penalty, and dropped if it still fails. The best refined
   path is polished once more with the threat band's corner rounded over a much shorter
   distance (``POLISH_EPS``): the smooth objective's minimum sits a little inside a band's
   edge, the exact cost's at it (up to 1.5 % on the threat fields); the polished path
   replaces it only if it passes the same checks and costs less. So the pipeline
   never returns a path worse than the optimiser's, and never trades a feasible path for
   an infeasible one.
"""

from dataclasses import dataclass, replace
import math
from typing import Callable, List, Optional, Union

import numpy as np

from .corridors import corridor_waypoints, find_corridors
from .refine import refine
from ..path.cost import check_path, PathCost

# Share of the population seeded from corridors, and copies per corridor (first exact).
SEED_SHARE = 1.0 / 3.0
COPIES = 3
# Jitter of the copies, as a fraction of the box's extent per axis.
JITTER = 0.03
# Candidates refined, and their minimum separation (fraction of the start-goal distance).
REFINE_CANDIDATES = 3
SEPARATION = 0.1
# L-BFGS-B iterations of the brief refinement of every start; starts refined in full.
SCREEN_ITERATIONS = 8
FINALISTS = 3
# A later finalist is refined only if its screened objective is this close to the first's
# (the brief screening misranks corridors: threat_field-00, 7 % apart after it, 3 % after
# the full refinement, the other way round).
FINALIST_BAND = 0.15
# The finalists are distinct: a screened start this close (times the starts' separation,
# SEPARATION; the largest distance of their waypoints) to a cheaper finalist is skipped,
# so that a full refinement is not spent twice on one route (threat_field-08: of four
# screened starts, the 2nd and 3rd 0.9 apart, both refined +5.1 %; the 4th +0.7 %).
FINALIST_SEPARATION = 1.0
FINAL_ITERATIONS = 40
# The screening looks at a coarser curve (40 samples, one check point inside a segment).
SCREEN_OPTIONS = {'samples': 40, 'dense': 2}
# The lattice of the corridor search (corridors.find_corridors): its layers heights above
# the ground (docs/RESULTS.md, "Topologically distinct corridors": better than absolute
# layers on average and in the tail over 218 generated worlds).
CORRIDOR_OPTIONS = {'cells': 28, 'layers': 14, 'follow_terrain': True}
# Corridors kept as seeds and refinement starts: the lattice's first CORRIDORS (its
# order: length times one plus the threat band, on a coarse grid), and of the next ones
# up to CORRIDOR_POOL, at most EXTRA_CORRIDORS whose start (the fit of _seed_waypoints)
# costs less by the objective than the dearest start of the first CORRIDORS. A dense
# threat field has many classes of about the same length, and the lattice's band (cells as
# wide as the band) misranks them: threat_field-00's best route, as long as the others
# with a third of their exposure, was the lattice's fifth. Ranking by the starts' objective
# alone drops good corridors (a start's cost says little of its refined cost; threat_field-02,
# -20.6 -> +1.4 %), so the lattice's first are kept.
CORRIDORS = 4
CORRIDOR_POOL = 8
EXTRA_CORRIDORS = 2
# The other fit of a corridor (of the even one and the one at its bends, the dearer by the
# objective) is a refinement start too, for the first ALTERNATE_STARTS corridors: the
# cheaper fit is not always in the basin of the better route (threat_field-08: the fit at
# the bends 214.0, refined +5.0 %; the even fit 235.6, refined +0.7 %). The screening
# (SCREEN_ITERATIONS) then ranks them by the objective.
ALTERNATE_STARTS = 8
# Corridor waypoints (corridors.corridor_waypoints): True, the cheaper of the even fit and
# the fit at the corridor's bends; False, the even fit; 'only', the fit at the bends.
BENDS: Union[bool, str] = True
# The penalty of the refinement's objective (refine.SmoothObjective).
PENALTY = {'mu': 10.0, 'power': 2}
# The polish of an accepted refined path: L-BFGS-B again from it with the band's corner
# rounded over POLISH_EPS instead of refine.SmoothObjective's default, so that its minimum
# is the exact PathCost's where the path sits at a threat band's edge; None: no polish.
POLISH_EPS: Optional[float] = 0.02
POLISH_ITERATIONS = 40
# The global search's stall (run's ``stall_iterations``): an iteration improves on the
# best when it lowers it by more than this fraction of it.
STALL_TOLERANCE = 1e-4


@dataclass
class PipelineOutcome:
    """What the pipeline adds to a plan: the final point and how it was found."""

    x: np.ndarray
    fun: float
    seeding_used: str
    corridors: int
    refined: bool
    refine_evaluations: int
    refine_stopped: bool
    notes: str
    cost: Optional[PathCost] = None  # the PathCost of x (more waypoints: not the plan's)


class Archive:
    """Wraps the objective; keeps the best ``size`` mutually distinct points evaluated."""

    def __init__(self, objective: Callable, size: int, separation: float):
        self.objective = objective
        self.size = int(size)
        self.sep2 = float(separation) ** 2
        self.X: List[np.ndarray] = []
        self.f: List[float] = []

    def __call__(self, X):
        fx = self.objective(X)
        worst = self.f[-1] if len(self.f) >= self.size else math.inf
        cand = np.flatnonzero(fx < worst)
        # Cheapest first: once the archive is full, a point no cheaper than its worst entry
        # can neither enter it nor replace an entry of its own corridor, nor can any dearer.
        for i in cand[np.argsort(fx[cand], kind='stable')]:
            f = float(fx[i])
            if len(self.f) >= self.size and f >= self.f[-1]:
                break
            self._offer(X[i], f)
        return fx

    def _offer(self, x, f):
        for j, y in enumerate(self.X):
            if _spread2(x, y) <= self.sep2:  # same corridor as y
                if f < self.f[j]:
                    del self.X[j], self.f[j]
                    break
                return
        k = int(np.searchsorted(self.f, f, side='right'))
        self.X.insert(k, np.array(x, dtype=float))
        self.f.insert(k, f)
        size = self.size
        del self.X[size:], self.f[size:]


class Stall:
    """
    The optimiser's callback that also ends the run after ``iterations`` without progress.

    Wraps ``callback`` (k, best) -> stop?; a stop that it asks for comes first. ``ended``:
    the run was ended by the stall.
    """

    def __init__(self, iterations: int, callback: Optional[Callable[[int, float], bool]]):
        self.iterations = int(iterations)
        self.callback = callback
        self.ended = False
        self._best = math.inf
        self._since = 0

    def __call__(self, k: int, best: float) -> bool:
        if self.callback is not None and self.callback(k, best):
            return True
        if best < self._best - STALL_TOLERANCE * abs(self._best) or not math.isfinite(self._best):
            self._best, self._since = best, 0
            return False
        self._since += 1
        self.ended = self._since >= self.iterations
        return self.ended


def corridor_seeds(cost: PathCost, population: int, seed: int):
    """
    Return initial points from corridors, (k, D) or None, the number of corridors, more starts.

    The first rows are the corridors' starts (one per corridor); the more starts (a list)
    are the other fits of the corridors (ALTERNATE_STARTS), for the refinement only.
    """
    corridors = find_corridors(cost, **{'count': CORRIDOR_POOL, **CORRIDOR_OPTIONS})
    if not corridors:
        return None, 0, []
    base, f, other, _ = _seed_waypoints(cost, corridors)
    k = min(CORRIDORS, len(base))
    extra = [i for i in np.argsort(f, kind='stable') if i >= k and f[i] < f[:k].max()]
    keep = list(range(k)) + extra[:EXTRA_CORRIDORS]
    base = [base[i] for i in keep]
    more = [] if other is None else [other[i] for i in keep[:ALTERNATE_STARTS]]
    rng = np.random.default_rng([int(seed), 0x5EED])  # its own stream: the optimiser's
    span = cost.ub - cost.lb  # draws stay those of the seed
    n_seed = max(1, int(population * SEED_SHARE))
    rows = []
    for copy in range(COPIES):
        for w in base:
            rows.append(w if copy == 0 else w + rng.normal(0.0, JITTER, w.size) * span)
    return np.clip(np.array(rows[:n_seed]), cost.lb, cost.ub), len(base), more


def _seed_waypoints(cost: PathCost, corridors):
    """
    Return each corridor's waypoints (of its two fits, even and at its bends, the cheaper).

    And their objective values (k,), the other fits (a list) and theirs (k,), both None
    with one fit per corridor: the fits of all the corridors are costed in one call.
    """
    if BENDS == 'only':
        fits = [corridor_waypoints(cost, c, bends=True) for c in corridors]
        return fits, cost(np.stack(fits)), None, None
    even = [corridor_waypoints(cost, c, bends=False) for c in corridors]
    if not BENDS:
        return even, cost(np.stack(even)), None, None
    bend = [corridor_waypoints(cost, c, bends=True) for c in corridors]
    f = cost(np.stack(even + bend))
    k = len(corridors)
    pick = f[k:] < f[:k]
    return (
        [b if p else e for p, e, b in zip(pick, even, bend)],
        np.where(pick, f[k:], f[:k]),
        [e if p else b for p, e, b in zip(pick, even, bend)],
        np.where(pick, f[:k], f[k:]),
    )


def verdict(cost: PathCost, x):
    """Return (cost, feasible) of x: the objective and check_path must both find it clear."""
    t = cost.terms(np.asarray(x)[None])
    ok = (
        bool(t.violations[0] == 0)
        and check_path(cost.scenario, cost.path(x), report=False).feasible
    )
    return float(t.cost[0]), ok


def run(
    cost: PathCost,
    optimizer,
    population: int,
    iterations: int,
    seed: int,
    callback,
    refine_paths: bool,
    seeding: str,
    should_stop: Optional[Callable[[], bool]] = None,
    more_waypoints: int = 0,
    cost_factory: Optional[Callable[[int], PathCost]] = None,
    objective: Optional[Callable[[np.ndarray], np.ndarray]] = None,
    stall_iterations: int = 0,
):
    """
    Run the pipeline; return (the optimiser's OptimizeResult, PipelineOutcome).

    With ``stall_iterations`` s > 0 and refinement on, the global search ends once s
    iterations in a row have not improved on its best (by more than STALL_TOLERANCE of
    it): the refinement takes over from there. Its OptimizeResult then has fewer
    iterations and is not ``stopped``.

    With ``more_waypoints`` m > n and refinement on, the refined path is then fitted with
    m waypoints (least squares on the samples) and refined again on ``cost_factory(m)``;
    it is kept if that costs less and passes ``verdict``. ``PipelineOutcome.cost`` is
    the PathCost of the waypoints returned. ``objective`` (default: ``cost``) is what the
    optimiser evaluates: a wrapper of ``cost`` that counts or can be stopped.
    """
    init, n_corr, notes, bases = None, 0, '', []
    seeding_used = 'random'
    if seeding == 'corridors':
        init, n_corr, more = corridor_seeds(cost, population, seed)
        bases = [] if init is None else list(init[:n_corr]) + more
        if init is None:
            notes = (
                'no free corridor found from start to goal (start or goal boxed in): '
                'random seeding'
            )
        else:
            seeding_used = 'corridors'
    sep = SEPARATION * float(np.linalg.norm(cost.goal - cost.start))
    archive = Archive(cost if objective is None else objective, REFINE_CANDIDATES, sep)
    stall = Stall(int(stall_iterations), callback) if refine_paths and stall_iterations else None
    res = optimizer.minimize(
        archive,
        cost.lb,
        cost.ub,
        population,
        iterations,
        np.random.default_rng(seed),
        callback=callback if stall is None else stall,
        init=init,
        should_stop=should_stop,
    )
    if stall is not None and stall.ended:  # the search's own end, not a stop
        res = replace(res, stopped=False)
    best_x, best_f = res.x.copy(), float(res.fun)
    refined, n_eval, stopped = False, 0, False
    if refine_paths and not res.stopped:
        starts = Archive(lambda X: X, REFINE_CANDIDATES + len(bases), sep)
        for x0 in archive.X + bases:
            starts._offer(x0, 0.0)
        best_x, best_f, refined, n_eval, stopped = refine_candidates(
            cost, best_x, starts.X, should_stop
        )
    used = cost
    if (
        refine_paths
        and not res.stopped
        and not stopped
        and cost_factory is not None
        and more_waypoints > cost.trajectory.n
    ):
        fine = cost_factory(int(more_waypoints))
        x1, f1, n1, stopped, _ = _refine_one(
            fine, fit_waypoints(fine, cost.path(best_x)), should_stop
        )
        n_eval += n1
        if x1 is not None and f1 < best_f:  # x1 passed verdict
            best_x, best_f, used, refined = x1, f1, fine, True
    return res, PipelineOutcome(
        x=best_x,
        fun=best_f,
        seeding_used=seeding_used,
        corridors=n_corr,
        refined=refined,
        refine_evaluations=n_eval,
        refine_stopped=stopped,
        notes=notes,
        cost=used,
    )


def fit_waypoints(cost: PathCost, path: np.ndarray) -> np.ndarray:
    """Return the waypoints (3n,) of ``cost`` whose samples are closest to ``path`` (M, 3)."""
    traj = cost.trajectory
    W, *_ = np.linalg.lstsq(traj.inner_basis, np.asarray(path) - traj.offset, rcond=None)
    return np.minimum(np.maximum(W.ravel(), cost.lb), cost.ub)


def refine_candidates(cost: PathCost, best_x, starts, should_stop=None):
    """
    Refine from every start briefly, then the most promising ones fully.

    Returns (x, cost, improved, evaluations, stopped): x is ``best_x`` unless a refined
    point costs less and passes ``verdict``; the best refined point is then polished.
    """
    best_f, best_ok = verdict(cost, best_x)
    improved, n_eval = False, 0
    sep = SEPARATION * float(np.linalg.norm(cost.goal - cost.start))
    screened = []
    for x0 in starts:
        x, f, _, stopped, n = refine(
            cost,
            x0,
            max_iter=SCREEN_ITERATIONS,
            should_stop=should_stop,
            **PENALTY,
            **SCREEN_OPTIONS,
        )
        n_eval += n
        if stopped:
            return best_x, best_f, improved, n_eval, True
        screened.append((f, len(screened), x))
    screened.sort(key=lambda t: t[:2])
    lead = screened[0][0] if screened else 0.0
    finalists = []
    for t in screened:  # the cheapest, each FINALIST_SEPARATION from those before it
        if len(finalists) >= FINALISTS or t[0] > lead + FINALIST_BAND * abs(lead):
            break
        if all(math.sqrt(_spread2(t[2], u[2])) > FINALIST_SEPARATION * sep for u in finalists):
            finalists.append(t)
    best_options = None
    for _, _, x0 in finalists:
        x, f, n, stopped, options = _refine_one(cost, x0, should_stop, polish=False)
        n_eval += n
        if stopped:
            return best_x, best_f, improved, n_eval, True
        if x is not None:  # x passed verdict
            if not best_ok or f < best_f:
                best_x, best_f, best_ok, improved = x, f, True, True
                best_options = options
    if best_options is not None:  # the winner alone is polished
        x, f, n, stopped = _polish(cost, best_x, best_f, best_options, should_stop)
        n_eval += n
        if stopped:
            return best_x, best_f, improved, n_eval, True
        best_x, best_f = x, f
    return best_x, best_f, improved, n_eval, False


def _spread2(x, y) -> float:
    """Return the largest squared distance between the waypoints of x and y (3n,)."""
    d = np.reshape(x, (-1, 3)) - np.reshape(y, (-1, 3))
    return float((d * d).sum(axis=1).max())


def _refine_one(cost, x0, should_stop, polish=True):
    """
    Refine x0 until ``verdict`` accepts: (x or None, its cost, evaluations, stopped, options).

    First with the small terrain margin (the terrain's bend between check points); if the
    objective's own terrain check or check_path rejects the result, again from there with
    the objective's full margin, then once more with a stiffer penalty. ``options``: those
    of the run that ``verdict`` accepted. With ``polish``, the accepted point is polished
    (``_polish``).
    """
    n = 0
    x = x0
    for options in ({}, {'strict': True}, {'strict': True, 'mu': 1e3, 'threat_margin': 0.5}):
        x, _, _, stopped, k = refine(
            cost, x, max_iter=FINAL_ITERATIONS, should_stop=should_stop, **{**PENALTY, **options}
        )
        n += k
        if stopped:
            return None, math.inf, n, True, options
        f, ok = verdict(cost, x)
        if ok:
            if polish:
                # A stop during the polish keeps the accepted point (_polish returns it).
                x, f, k, stopped = _polish(cost, x, f, options, should_stop)
                n += k
                return x, f, n, stopped, options
            return x, f, n, False, options
    return None, math.inf, n, False, {}


def _polish(cost, x, f, options, should_stop):
    """
    Polish an accepted x (cost f) with the band rounded over POLISH_EPS: (x, f, evals, stopped).

    The same options as the run that ``verdict`` accepted, the band's corner excepted; the
    polished point is kept only if ``verdict`` accepts it and it costs less than f.
    """
    if POLISH_EPS is None:
        return x, f, 0, False
    x1, _, _, stopped, n = refine(
        cost,
        x,
        max_iter=POLISH_ITERATIONS,
        should_stop=should_stop,
        **{**PENALTY, **options, 'band_eps': POLISH_EPS},
    )
    if stopped:
        return x, f, n, True
    f1, ok = verdict(cost, x1)
    if ok and f1 < f:
        return x1, f1, n, False
    return x, f, n, False
