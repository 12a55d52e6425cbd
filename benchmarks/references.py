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
References that share nothing with the planner's search: scipy's DE and OMPL.

    bash run.sh python -m benchmarks.references --named [--jobs 1]
    bash run.sh python -m benchmarks.references --population [--budget 100] [--jobs 2]

For every world (benchmarks/worlds.py), in the planner's parametrisation (5 waypoints,
100 samples of the clamped cubic B-spline through start, waypoints and goal), the lowest
value of the planner's objective ``PathCost`` (length + threat band + penalties) found by:

- ``de``: ``scipy.optimize.differential_evolution`` over the box, Sobol initial population,
  ``best1bin``, dithered mutation (0.5, 1), crossover 0.9, L-BFGS-B polish (scipy's), with
  restarts (a new seed) whenever a run converges before the task's budget is spent;
  ``--de-seeds`` independent tasks per world share the budget.
- ``ompl``: OMPL Informed RRT* on the same objective (a MultiOptimizationObjective of path
  length and the threat band, benchmarks/ompl_world.py) at a long time limit; its path is
  fitted into the spline by least squares (arc-length resampling, the spline's basis from
  scipy), then optimised by the same DE with its initial population around the fit.

Nothing of the planner's search is used: no corridor, no pipeline, no project optimiser,
no refinement. ``PathCost`` is the objective whose value is compared with the plans', so the
references are measured on the very same function. Each candidate is confirmed three ways:
the objective finds no violation, ``check_path`` accepts the path, and the stress suite's
independent checker (stress/feasibility.py, no shared code) accepts it; its value is also
recomputed by this module's own evaluation (own spline, own length, the band integrated by
the trapezoid rule), and the difference is recorded, not hidden.

Budgets are in evaluations of the objective, as multiples of the paper's 30 x 51 = 1530
(``--budget``, shared by the DE tasks of a world); the OMPL task adds its own (the DE
around the fit) on top. Each file records the command, the budget actually used and every
run, so the spread between seeds is visible. Tasks are plain dicts in, plain dicts out
(``de_task``, ``ompl_task``), mapped by ``run_tasks`` on the project's batch runner
(``grkoa_planner.apps.experiment.batch``: here, a local process pool, or a Dask cluster).
"""

import argparse
import json
import math
import os
import platform
import sys
import time
from typing import Callable, Dict, List

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from benchmarks import worlds  # noqa: E402
from grkoa_planner.path.cost import check_path, PathCost  # noqa: E402
import numpy as np  # noqa: E402
from scipy.interpolate import BSpline  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402
from stress.feasibility import World  # noqa: E402

WAYPOINTS, SAMPLES = 5, 100
PAPER_BUDGET = 30 * 51
HERE = os.path.join(worlds.ROOT, 'benchmarks', 'forests')
NAMED_FILE = os.path.join(HERE, 'references.json')
POPULATION_FILE = os.path.join(HERE, 'population_references.json')
DE_OPTIONS = {
    'strategy': 'best1bin',
    'mutation': (0.5, 1.0),
    'recombination': 0.9,
    'init': 'sobol',
    'popsize': 17,
    'tol': 1e-3,
    'polish': True,
}


# ---- the objective and its independent evaluation -----------------------------------------
def make_cost(spec: dict):
    """Return the world's Scenario and its PathCost at the planner's parametrisation."""
    sc = worlds.scenario(spec)
    return sc, PathCost(
        sc,
        sc.start,
        sc.goal,
        WAYPOINTS,
        SAMPLES,
        threat_weight=float(sc.extra.get('cost.threat_weight', 1.0)),
    )


def spline_path(start, goal, x, samples: int = SAMPLES) -> np.ndarray:
    """Sample the clamped cubic B-spline through start, waypoints x (3n,), goal: (M, 3)."""
    ctrl = np.vstack([start, np.reshape(x, (-1, 3)), goal])
    k = min(3, len(ctrl) - 1)
    inner = np.linspace(0.0, 1.0, len(ctrl) - k + 1)[1:-1]
    knots = np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])
    P = BSpline(knots, ctrl, k)(np.linspace(0.0, 1.0, samples))
    P[-1] = goal  # the closed right end, exact
    return P


def independent(spec: dict, x) -> dict:
    """
    Judge waypoints x without the planner's code: own spline, own objective, own checker.

    The objective here integrates the band by the trapezoid rule (pieces of 0.05 units);
    PathCost weights each segment's length by the band at its nearest point, an upper
    bound of the integral, so this value is at most PathCost's (equal without threats).
    """
    params = worlds.parameters(spec)
    start, goal = np.array(params['start'], float), np.array(params['goal'], float)
    P = spline_path(start, goal, x)
    length = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    T = np.array(
        [
            params.get('threats.x', ()),
            params.get('threats.y', ()),
            params.get('threats.radius', ()),
        ],
        dtype=float,
    )
    band = 0.0
    if T.size:
        D, S = float(params['uav.diameter']), float(params['uav.safety_margin'])
        for a, b in zip(P[:-1], P[1:]):
            n = max(1, math.ceil(np.linalg.norm(b - a) / 0.05))
            Q = a[:2] + np.linspace(0.0, 1.0, n + 1)[:, None] * (b[:2] - a[:2])
            d = np.hypot(Q[:, None, 0] - T[0], Q[:, None, 1] - T[1])
            r = np.clip(T[2] + D + S - d, 0.0, S).sum(axis=1)
            band += float(np.linalg.norm(b - a) * (r[0] / 2 + r[1:-1].sum() + r[-1] / 2) / n)
    band *= float(params.get('cost.threat_weight', 1.0))
    verdict = World(params).check(P)
    return {
        'cost': length + band,
        'length': length,
        'band': band,
        'feasible': verdict.ok,
        'problems': verdict.problems[:3],
    }


class Counted:
    """PathCost for scipy's vectorised DE: counts rows, keeps the best violation-free point."""

    def __init__(self, cost: PathCost):
        self.cost = cost
        self.rows = 0
        self.best_f, self.best_x = math.inf, None

    def __call__(self, XT: np.ndarray) -> np.ndarray:
        X = np.atleast_2d(np.asarray(XT).T)  # scipy passes (D, S) when vectorised
        t = self.cost.terms(X)
        self.rows += X.shape[0]
        ok = np.flatnonzero(t.violations == 0)
        if ok.size:
            i = ok[np.argmin(t.cost[ok])]
            if t.cost[i] < self.best_f:
                self.best_f, self.best_x = float(t.cost[i]), X[i].copy()
        return t.cost if np.ndim(XT) > 1 else float(t.cost[0])


def confirm(spec: dict, sc, cost: PathCost, x) -> dict:
    """Return the three verdicts on x and its values (see the module docstring)."""
    t = cost.terms(np.asarray(x)[None])
    path = cost.path(x)
    ind = independent(spec, x)
    return {
        'cost': float(t.cost[0]),
        'length': float(t.length[0]),
        'threat': float(t.threat[0]),
        'violations': int(t.violations[0]),
        'check_path': bool(check_path(sc, path).feasible),
        'independent_checker': bool(ind['feasible']),
        'independent_cost': ind['cost'],
        'feasible': bool(
            t.violations[0] == 0 and check_path(sc, path).feasible and ind['feasible']
        ),
    }


def _de(counted: Counted, lb, ub, budget: int, seed: int, init=None) -> int:
    """DE runs with restarts until ``budget`` rows are used; returns the runs made."""
    runs, rng = 0, np.random.default_rng(seed)
    S = 1 << math.ceil(math.log2(DE_OPTIONS['popsize'] * lb.size))  # Sobol: a power of 2
    while counted.rows < budget:
        left = budget - counted.rows
        options = dict(DE_OPTIONS)
        if init is not None and runs == 0:
            options['init'] = init
        differential_evolution(
            counted,
            list(zip(lb, ub)),
            maxiter=max(1, -(-left // S) - 1),
            seed=int(rng.integers(2**31)),
            vectorized=True,
            updating='deferred',
            **options,
        )
        runs += 1
    return runs


def de_task(task: dict) -> dict:
    """One DE task: ``{'world': spec, 'seed', 'budget'}`` -> the best feasible point found."""
    spec = task['world']
    sc, cost = make_cost(spec)
    t0 = time.process_time()
    counted = Counted(cost)
    runs = _de(counted, cost.lb, cost.ub, int(task['budget']), int(task['seed']))
    return _result(
        task,
        spec,
        sc,
        cost,
        counted,
        f'scipy DE best1bin popsize {DE_OPTIONS["popsize"]} sobol, seed '
        f'{task["seed"]}, {runs} run(s)',
        t0,
    )


def fit(cost: PathCost, polyline: np.ndarray) -> np.ndarray:
    """Waypoints (3n,) whose spline samples best fit the polyline resampled by arc length."""
    P = np.asarray(polyline, dtype=float)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    u = np.linspace(0.0, s[-1], SAMPLES)
    target = np.stack([np.interp(u, s, P[:, j]) for j in range(3)], axis=1)  # (M, 3)
    n_ctrl = WAYPOINTS + 2
    inner = np.linspace(0.0, 1.0, n_ctrl - 3 + 1)[1:-1]
    knots = np.concatenate([np.zeros(4), inner, np.ones(4)])
    B = BSpline.design_matrix(np.linspace(0.0, 1.0, SAMPLES) * (1 - 1e-12), knots, 3)
    B = B.toarray()
    rhs = target - np.outer(B[:, 0], cost.start) - np.outer(B[:, -1], cost.goal)
    W, *_ = np.linalg.lstsq(B[:, 1:-1], rhs, rcond=None)
    return np.clip(W.ravel(), cost.lb, cost.ub)


def ompl_task(task: dict) -> dict:
    """``{'world', 'seed', 'seconds', 'budget'}``: Informed RRT*, fitted, DE around the fit."""
    from benchmarks import ompl_world

    spec = task['world']
    sc, cost = make_cost(spec)
    ompl_world.quiet(task['seed'])
    t0 = time.process_time()
    forest = ompl_world.OmplForest(sc, cost.threat_weight)
    _, P = forest.solve(ompl_world.PLANNERS['Informed RRT*'], float(task['seconds']))
    counted = Counted(cost)
    if P is None:
        return _result(task, spec, sc, cost, counted, 'OMPL Informed RRT*: no path', t0)
    x0 = fit(cost, P)
    counted(x0[:, None])
    S = 1 << math.ceil(math.log2(DE_OPTIONS['popsize'] * cost.lb.size))
    rng = np.random.default_rng(task['seed'])
    init = x0 + rng.normal(0.0, 0.02, (S, x0.size)) * (cost.ub - cost.lb)
    init[0] = x0
    init = np.clip(init, cost.lb, cost.ub)
    runs = _de(counted, cost.lb, cost.ub, int(task['budget']), int(task['seed']), init=init)
    return _result(
        task,
        spec,
        sc,
        cost,
        counted,
        f'OMPL Informed RRT* {task["seconds"]:g} s (length + band), fitted, then '
        f'scipy DE around the fit, seed {task["seed"]}, {runs} run(s)',
        t0,
    )


def _result(task, spec, sc, cost, counted: Counted, method: str, t0: float) -> dict:
    out = {
        'world': spec['name'],
        'kind': task['kind'],
        'seed': task['seed'],
        'method': method,
        'evaluations': counted.rows,
        'cpu_seconds': round(time.process_time() - t0, 2),
        'cost': None,
    }
    if counted.best_x is not None:
        out.update(confirm(spec, sc, cost, counted.best_x))
        out['waypoints'] = np.round(counted.best_x, 12).tolist()
    return out


TASKS: Dict[str, Callable[[dict], dict]] = {'de': de_task, 'ompl': ompl_task}


def run_task(task: dict) -> dict:
    """Dispatch one task by its ``kind``: the one function a batch runner needs."""
    task = {k: v for k, v in task.items() if k != 'id'}  # the batch runner's label
    return {**TASKS[task['kind']](task), 'task': task}


def _key(task: dict) -> tuple:
    return (task['kind'], task['world']['name'], task['seed'], task['budget'], task.get('seconds'))


def _read_log(path) -> dict:
    """Return the runs already made, task key -> result, from a JSON-lines log."""
    out = {}
    if path and os.path.exists(path):
        with open(path, encoding='utf-8') as fh:
            for line in fh:
                if line.strip():
                    r = json.loads(line)
                    out[tuple(r.pop('key'))] = r
    return out


def run_tasks(tasks: List[dict], jobs: int = 1, log=None, scheduler=None) -> List[dict]:
    """Map run_task over tasks on the project's batch runner (here, a local pool or Dask)."""
    from grkoa_planner.apps.experiment.batch import iter_batch

    ided = [dict(t, id=f'task-{i}') for i, t in enumerate(tasks)]
    out = []
    for _, r in iter_batch(run_task, ided, jobs=jobs, scheduler=scheduler):
        out.append(r)
        if log is not None:
            log(r)
    return out


def _line(r: dict) -> str:
    cost = 'none' if r['cost'] is None else f'{r["cost"]:.3f} feasible {r["feasible"]}'
    return (
        f'  {r["world"]:>16} {r["kind"]:>4} seed {r["seed"]}: {cost}, '
        f'{r["evaluations"]} evaluations, {r["cpu_seconds"]:.0f} s CPU'
    )


def tasks_for(
    specs: List[dict], budget: float, de_seeds: int, ompl_seconds: float, ompl_budget: float
) -> List[dict]:
    """Return the tasks of a set of worlds: ``de_seeds`` DE tasks and one OMPL task each."""
    out = []
    for spec in specs:
        for k in range(de_seeds):
            out.append(
                {
                    'kind': 'de',
                    'world': spec,
                    'seed': k,
                    'budget': int(budget * PAPER_BUDGET / de_seeds),
                }
            )
        if ompl_seconds > 0:
            out.append(
                {
                    'kind': 'ompl',
                    'world': spec,
                    'seed': 100,
                    'seconds': ompl_seconds,
                    'budget': int(ompl_budget * PAPER_BUDGET),
                }
            )
    return out


def merge(specs: List[dict], results: List[dict]) -> Dict[str, dict]:
    """Per world: the best confirmed run, with every run and the DE seeds' spread."""
    out = {}
    for spec in specs:
        runs = sorted(
            (r for r in results if r['world'] == spec['name']),
            key=lambda r: (r['kind'], r['seed']),
        )
        good = [r for r in runs if r['cost'] is not None and r['feasible']]
        entry = {
            'runs': [
                {
                    k: r.get(k)
                    for k in (
                        'kind',
                        'seed',
                        'method',
                        'cost',
                        'feasible',
                        'evaluations',
                        'cpu_seconds',
                    )
                }
                for r in runs
            ],
            'evaluations': int(sum(r['evaluations'] for r in runs)),
        }
        entry['budget_ratio'] = round(entry['evaluations'] / PAPER_BUDGET, 1)
        de = [r['cost'] for r in good if r['kind'] == 'de']
        if de:
            entry['de_spread_percent'] = round(100.0 * (max(de) - min(de)) / min(de), 3)
        if good:
            best = min(good, key=lambda r: r['cost'])
            entry.update(
                {
                    k: best[k]
                    for k in (
                        'cost',
                        'length',
                        'threat',
                        'waypoints',
                        'independent_cost',
                        'check_path',
                        'independent_checker',
                    )
                }
            )
            entry['found_by'] = best['method']
            entry['independent_differs_percent'] = round(
                100.0 * (best['cost'] - best['independent_cost']) / best['cost'], 4
            )
        else:
            entry['cost'] = None
            entry['found_by'] = 'no feasible point found'
        out[spec['name']] = entry
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument('--named', action='store_true', help='the hand-made forests')
    group.add_argument('--population', action='store_true', help='the generated worlds')
    ap.add_argument(
        '--budget',
        type=float,
        default=None,
        help='DE evaluations per world, x 1530 (default: 1000 named, 100 population)',
    )
    ap.add_argument('--de-seeds', type=int, default=None, help='default 4 named, 2 population')
    ap.add_argument(
        '--ompl-seconds',
        type=float,
        default=None,
        help='Informed RRT* time limit (default 10 named, 2 population; 0: none)',
    )
    ap.add_argument(
        '--ompl-budget',
        type=float,
        default=20.0,
        help='DE evaluations around the OMPL fit, x 1530',
    )
    ap.add_argument('--per-family', type=int, default=15)
    ap.add_argument('--worlds', default='', help='comma-separated names (default: all)')
    ap.add_argument('--jobs', type=int, default=1)
    ap.add_argument(
        '--scheduler',
        default=None,
        metavar='ADDRESS|local',
        help='run the tasks on a Dask cluster (local: a LocalCluster of '
        '--jobs workers); default: this machine',
    )
    ap.add_argument('--out', default=None, help='default: benchmarks/forests/...json')
    ap.add_argument(
        '--runs-log',
        default=None,
        help='append each finished run here (JSON lines); runs already in it '
        'are not run again, so an interrupted search resumes',
    )
    ap.add_argument(
        '--merge-only',
        action='store_true',
        help='run nothing: write the file from every run of --runs-log on these '
        'worlds, whatever its budget (each run records its own)',
    )
    args = ap.parse_args(argv)
    named = args.named
    budget = args.budget if args.budget is not None else (1000.0 if named else 100.0)
    de_seeds = args.de_seeds or (4 if named else 2)
    ompl_seconds = args.ompl_seconds if args.ompl_seconds is not None else (10.0 if named else 2.0)
    specs = worlds.named() if named else worlds.population(args.per_family)
    if args.worlds:
        wanted = args.worlds.split(',')
        specs = [s for s in specs if s['name'] in wanted]
    out_file = args.out or (NAMED_FILE if named else POPULATION_FILE)
    tasks = tasks_for(specs, budget, de_seeds, ompl_seconds, args.ompl_budget)
    print(
        f'{len(specs)} worlds, {len(tasks)} tasks; DE {budget:g} x {PAPER_BUDGET} '
        f'evaluations per world over {de_seeds} seeds; OMPL {ompl_seconds:g} s + DE '
        f'{args.ompl_budget:g} x {PAPER_BUDGET}; {args.jobs} job(s)',
        flush=True,
    )
    t0 = time.perf_counter()
    done = _read_log(args.runs_log)
    results = [done[_key(t)] for t in tasks if _key(t) in done]
    todo = [t for t in tasks if _key(t) not in done]
    if args.merge_only:  # every logged run of these worlds, whatever its budget
        names = {s['name'] for s in specs}
        results, todo = [r for r in done.values() if r['world'] in names], []

    def log(r):
        print(_line(r), flush=True)
        if args.runs_log:
            with open(args.runs_log, 'a', encoding='utf-8') as fh:
                fh.write(json.dumps({'key': list(_key(r['task'])), **r}) + '\n')

    results += run_tasks(todo, args.jobs, log=log, scheduler=args.scheduler)
    merged = merge(specs, results)
    previous = {}
    if os.path.exists(out_file) and args.worlds:
        with open(out_file, encoding='utf-8') as fh:
            previous = json.load(fh).get('worlds', {})
    doc = {
        'command': 'bash run.sh python -m benchmarks.references '
        + ' '.join(sys.argv[1:] if argv is None else argv),
        'generated': time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime()),
        'machine': f'{platform.machine()}, {os.cpu_count()} cores, shared',
        'parametrisation': f'{WAYPOINTS} waypoints, {SAMPLES} samples',
        'budget': {
            'de_evaluations_per_world': int(budget * PAPER_BUDGET),
            'de_seeds': de_seeds,
            'paper_budget': PAPER_BUDGET,
            'ompl': f'Informed RRT* {ompl_seconds:g} s, then DE '
            f'{int(args.ompl_budget * PAPER_BUDGET)} evaluations',
        },
        'de_options': dict(DE_OPTIONS),
        'wall_seconds': round(time.perf_counter() - t0, 1),
        'worlds': {**previous, **merged},
    }
    if args.merge_only:  # the runs merged had budgets of their own, not this command's
        ratios = [e['budget_ratio'] for e in doc['worlds'].values() if e.get('budget_ratio')]
        doc['budget'] = {
            'merged': 'every logged run of each world: its runs and budget_ratio say what it had',
            'paper_budget': PAPER_BUDGET,
            'budget_ratio_min': round(min(ratios), 1) if ratios else None,
            'budget_ratio_median': round(float(np.median(ratios)), 1) if ratios else None,
        }
    with open(out_file, 'w', encoding='utf-8') as fh:
        json.dump(doc, fh, indent=1)
    missing = [n for n, e in merged.items() if e['cost'] is None]
    print(
        f'wrote {out_file}; {len(merged) - len(missing)} of {len(merged)} worlds have a '
        f'reference' + (f'; none for {missing}' if missing else '')
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
