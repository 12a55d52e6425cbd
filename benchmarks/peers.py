#!/usr/bin/env python3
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
Our planners against what a user would pick instead: mealpy, pyswarms and OMPL.

    .venv/bin/pip install -e '.[bench]'
    .venv/bin/pip install mealpy==3.0.3 --no-deps
    bash run.sh python -m benchmarks.peers [--runs 20] [--ompl-runs 10] [--core 0]
    bash run.sh python -m benchmarks.peers --pipeline [--per-family 2]   # ompl only

mealpy 3.0.3 pins numpy <= 1.26 but runs on numpy 2, hence ``--no-deps``; of its own
requirements only pandas (imported by ``mealpy.tuner`` at package import) is missing from
our install, and the ``bench`` extra brings it, with pyswarms 1.3.0 and ompl 2.0.1.

On both forests, in one run, pinned to one core (``--core``) with BLAS threads set to 1:

1. Metaheuristics on the identical objective, ``PathCost(scenario, start, goal, 5, 100)``,
   and budget, population 30 x 50 iterations = 1530 evaluations: our GRKOA, PSO and WOA,
   mealpy's ``OriginalPSO`` and ``OriginalWOA`` (mode 'single': one vector per call, as its
   ``obj_func`` takes) and pyswarms' ``GlobalBestPSO`` (vectorised, 51 swarm evaluations).
   Every library calls the same ``CountedObjective``, and a run whose count is not 1530
   aborts the benchmark. Wall time of constructing the optimiser and running it, median of
   ``--runs`` seeds run round robin, and the part of it spent inside the objective; best and
   mean length and the feasibility rate by ``check_path``.
2. OMPL's RRT*, BIT* and Informed RRT* in a 3-D ``RealVectorStateSpace`` over the same
   box, minimising our objective (path length + the threat band, benchmarks/ompl_world.py),
   with time limits of GRKOA's median plan time (from 1) and 10 x that; GRKOA with 10 x the
   iterations is the reference at the longer limit. A run succeeds only with an exact
   solution whose interpolated polyline ``check_path`` accepts.
3. One table of ratios, ours / theirs, against the targets in docs/RESULTS.md ("Peers").

``--pipeline`` (needs only ompl): the pipeline (``plan()``'s default) beside OMPL's Informed
RRT*, BIT* and AORRTC on the same objective, each given the pipeline's median wall time on
that forest (the whole ``plan()`` call; ``--scale`` multiplies it), over the named forests
and ``--per-family`` generated worlds of each family (15: the whole population of
benchmarks/worlds.py). Every path, the pipeline's 100-sample spline and OMPL's interpolated
polyline alike, is scored by one rule, ``ompl_world.path_objective`` (length + the band's
trapezoid integral), and must pass ``check_path``. Per world and planner: the ratio of the
pipeline's mean objective to the planner's (below 1: the pipeline is cheaper), lengths and
CPU times beside; then per planner the share of worlds where the pipeline is no costlier
(a world where OMPL has no accepted path counts as one, a world where the pipeline has
none as not), the ratio's p5, median, p95 and max, the worst worlds and OMPL's success.

    bash run.sh python -m benchmarks.peers --pipeline --per-family 15 --runs 5 \
        --ompl-runs 5 --core -1 --out rows.jsonl     # resumes from rows.jsonl
    bash run.sh python -m benchmarks.peers --pipeline --rows rows.jsonl   # summary only
"""

import argparse
import dataclasses
from dataclasses import dataclass, field
import json
import math
import os
import platform
import sys
import time
from typing import Callable, List

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from benchmarks import worlds  # noqa: E402
from benchmarks.plan_speed import cpu_model  # noqa: E402 - the machine line, shared
from grkoa_planner import PAPER_MODE, plan, Scenario  # noqa: E402
from grkoa_planner.path.cost import check_path, PathCost  # noqa: E402
from grkoa_planner.path.trajectory import polyline_length  # noqa: E402
from grkoa_planner.planning.planner import (  # noqa: E402
    build_problem,
    Problem as PlanProblem,
    solve,
)
from grkoa_planner.resources import config_path  # noqa: E402
from grkoa_planner.settings import PlannerSettings  # noqa: E402
import numpy as np  # noqa: E402

try:
    from benchmarks.ompl_world import OmplForest, path_objective, PLANNERS, quiet  # noqa: E402
except ImportError as exc:  # pragma: no cover - depends on the bench extra
    sys.exit(f'peers.py needs the bench extra ({exc}); see the install lines at the top')

POPULATION, ITERATIONS = 30, 50
EVALUATIONS = POPULATION * (ITERATIONS + 1)  # N (K + 1), docs/ALGORITHMS.md §0
OMPL_PLANNERS = {k: PLANNERS[k] for k in ('RRT*', 'BIT*', 'Informed RRT*')}
LIKE_FOR_LIKE = [k for k in ('Informed RRT*', 'BIT*', 'AORRTC') if k in PLANNERS]
OMPL_SCALES = (1, 10)  # time limit = scale x GRKOA's median


def _peer_libraries():
    """Import mealpy and pyswarms, needed only for the metaheuristics' table."""
    try:
        from mealpy import FloatVar, Problem, PSO, WOA
        from pyswarms.single.global_best import GlobalBestPSO
    except ImportError as exc:  # pragma: no cover - depends on the bench extra
        sys.exit(f'peers.py needs mealpy and pyswarms ({exc}); see the install lines')
    return FloatVar, Problem, PSO, WOA, GlobalBestPSO


# ---- 1. metaheuristics --------------------------------------------------------------------
class CountedObjective:
    """The one PathCost every library calls, counting the rows and the time spent in it."""

    def __init__(self, cost: PathCost):
        self.cost = cost
        self.reset()

    def reset(self):
        self.rows = 0
        self.seconds = 0.0

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """Vectorised, for our optimisers and pyswarms: (N, D) -> (N,)."""
        t0 = time.perf_counter()
        fx = self.cost(X)
        self.seconds += time.perf_counter() - t0
        self.rows += X.shape[0]
        return fx

    def one(self, x: np.ndarray) -> float:
        """One vector (D,) -> its cost: mealpy's ``obj_func``, the vectorised cost row by row."""
        t0 = time.perf_counter()
        fx = float(self.cost(x[None])[0])
        self.seconds += time.perf_counter() - t0
        self.rows += 1
        return fx


def our_problem(
    scenario: Scenario, algorithm: str = 'grkoa', iterations: int = ITERATIONS
) -> PlanProblem:
    """plan()'s own problem (its first step) on the scenario's start and goal."""
    return build_problem(
        scenario,
        settings=PlannerSettings(
            algorithm=algorithm, population=POPULATION, iterations=iterations, **PAPER_MODE
        ),
    )


def run_ours(
    f: CountedObjective, algorithm: str, seed: int, iterations: int = ITERATIONS
) -> np.ndarray:
    """Run plan()'s second step, ``solve``, with the shared, counted objective swapped in."""
    problem = our_problem(f.cost.scenario, algorithm, iterations)
    problem = dataclasses.replace(
        problem, objective=f, cost=f.cost, settings=problem.settings.replace(seed=seed)
    )
    return solve(problem).waypoints.reshape(-1)


def mealpy_runner(model: type, problem) -> Callable:
    """Build a run of a mealpy optimiser: sequential, one solution per obj_func call."""

    def run(f: CountedObjective, seed: int) -> np.ndarray:
        optimizer = model(epoch=ITERATIONS, pop_size=POPULATION)
        return optimizer.solve(problem, mode='single', seed=seed).solution

    return run


def run_pyswarms(f: CountedObjective, seed: int) -> np.ndarray:
    """Run pyswarms' gbest PSO set up as ours: c1 = c2 = 2, w 0.9 -> 0.4, |V| <= 0.2 range."""
    np.random.seed(seed)  # pyswarms draws from numpy's global generator
    GlobalBestPSO = _peer_libraries()[4]
    vmax = 0.2 * (f.cost.ub - f.cost.lb)
    swarm = GlobalBestPSO(
        POPULATION,
        f.cost.dimension,
        options={'c1': 2.0, 'c2': 2.0, 'w': 0.9},
        bounds=(f.cost.lb, f.cost.ub),
        bh_strategy='nearest',
        velocity_clamp=(-vmax, vmax),
        oh_strategy={'w': 'lin_variation'},
    )
    # It evaluates the swarm at the top of each of its `iters` loops and never evaluates
    # the last move: 51 loops are 1530 evaluations, the others' 30 + 50 x 30.
    _, x = swarm.optimize(f, iters=ITERATIONS + 1, verbose=False)
    return x


@dataclass
class Stats:
    """Runs of one method on one forest."""

    seconds: List[float] = field(default_factory=list)  # wall time per run
    lengths: List[float] = field(default_factory=list)
    feasible: List[bool] = field(default_factory=list)  # check_path's verdict
    objectives: List[float] = field(default_factory=list)  # path_objective of each path
    inside: List[float] = field(default_factory=list)  # of seconds, inside the objective

    @property
    def median_ms(self) -> float:
        return 1e3 * float(np.median(self.seconds))

    @property
    def rate(self) -> float:
        return float(np.mean(self.feasible)) if self.feasible else 0.0

    @property
    def good(self) -> np.ndarray:
        """Lengths of the runs whose path check_path accepts."""
        return np.array([v for v, ok in zip(self.lengths, self.feasible) if ok])

    @property
    def outcomes(self) -> str:
        """Failures split: runs with no exact solution / exact ones check_path rejected."""
        none = int(np.sum(np.isnan(self.lengths)))
        return f'{none} / {len(self.feasible) - none - int(np.sum(self.feasible))}'

    @property
    def good_objectives(self) -> np.ndarray:
        """Objectives (path_objective) of the runs whose path check_path accepts."""
        return np.array([v for v, ok in zip(self.objectives, self.feasible) if ok])

    def length_cell(self) -> str:
        g = self.good
        return f'{g.min():.2f} | {g.mean():.2f}' if g.size else '— | —'

    def objective_cell(self) -> str:
        g = self.good_objectives
        return f'{g.min():.2f} | {g.mean():.2f}' if g.size else '— | —'


def time_methods(
    scenario: Scenario,
    f: CountedObjective,
    methods: dict,
    runs: int,
    evaluations: int = EVALUATIONS,
) -> dict:
    """
    Time each ``run(f, seed)`` of ``methods`` over seeds 0..runs-1; check every path.

    Round robin, seed by seed, after one warm-up each: on a shared machine a burst of
    load then falls on all the methods alike rather than on whichever ran at that moment.
    """
    for run in methods.values():
        run(f, 10_000)
    out = {key: Stats() for key in methods}
    for seed in range(runs):
        for key, run in methods.items():
            f.reset()
            t0 = time.perf_counter()
            x = run(f, seed)
            stats = out[key]
            stats.seconds.append(time.perf_counter() - t0)
            stats.inside.append(f.seconds)
            if f.rows != evaluations:
                raise RuntimeError(f'{" ".join(key)} used {f.rows} evaluations, not {evaluations}')
            path = f.cost.path(x)
            stats.lengths.append(float(polyline_length(path)))
            stats.objectives.append(path_objective(scenario, f.cost.threat_weight, path))
            stats.feasible.append(check_path(scenario, path).feasible)
    return out


def metaheuristics(scenario: Scenario, runs: int) -> dict:
    """Time the six optimisers on one forest; rows keyed (library, algorithm)."""
    FloatVar, Problem, MealpyPSO, MealpyWOA, _ = _peer_libraries()
    f = CountedObjective(our_problem(scenario).cost)
    # One mealpy Problem per forest, as for repeated runs. Its first solve probes obj_func
    # once (Problem.n_objs), inside the untimed warm-up; every timed solve then costs 1530.
    problem = Problem(
        bounds=FloatVar(lb=f.cost.lb, ub=f.cost.ub), minmax='min', obj_func=f.one, log_to=None
    )
    methods = {('ours', a): (lambda f, s, a=a: run_ours(f, a, s)) for a in ('grkoa', 'pso', 'woa')}
    methods[('mealpy', 'OriginalPSO')] = mealpy_runner(MealpyPSO.OriginalPSO, problem)
    methods[('mealpy', 'OriginalWOA')] = mealpy_runner(MealpyWOA.OriginalWOA, problem)
    methods[('pyswarms', 'GlobalBestPSO')] = run_pyswarms
    return time_methods(scenario, f, methods, runs)


def grkoa_scaled(scenario: Scenario, scale: int, runs: int) -> Stats:
    """GRKOA with ``scale`` times the iterations: the reference at OMPL's longer limit."""
    iterations = scale * ITERATIONS
    key = ('ours', f'grkoa x{scale}')
    f = CountedObjective(our_problem(scenario).cost)
    methods = {key: lambda f, s: run_ours(f, 'grkoa', s, iterations)}
    return time_methods(scenario, f, methods, runs, POPULATION * (iterations + 1))[key]


# ---- 2. sampling-based planners (benchmarks/ompl_world.py) ---------------------------------
def sampling_planners(scenario: Scenario, grkoa_seconds: float, runs: int) -> dict:
    """Rows keyed (planner, scale): runs of each OMPL planner at each time limit, round robin."""
    forest = OmplForest(scenario, _threat_weight(scenario))
    out = {(name, scale): Stats() for name in OMPL_PLANNERS for scale in OMPL_SCALES}
    for cls in OMPL_PLANNERS.values():
        forest.solve(cls, 0.01)  # warm-up
    for _ in range(runs):
        for (name, scale), stats in out.items():
            run = forest.solve(OMPL_PLANNERS[name], scale * grkoa_seconds)
            _record(stats, scenario, forest, *run)
    return out


def _threat_weight(scenario: Scenario) -> float:
    return float(scenario.extra.get('cost.threat_weight', 1.0))


def _record(stats: Stats, scenario: Scenario, forest: OmplForest, seconds: float, P):
    """Add one OMPL run: its time, length, objective and check_path's verdict."""
    ok = P is not None and np.allclose(P[[0, -1]], [forest.start_xyz, forest.goal_xyz])
    stats.seconds.append(seconds)
    stats.lengths.append(float(polyline_length(P)) if P is not None else math.nan)
    stats.objectives.append(
        path_objective(scenario, forest.threat_weight, P) if P is not None else math.nan
    )
    stats.feasible.append(bool(ok and check_path(scenario, P).feasible))


# ---- 3. report ----------------------------------------------------------------------------
def ratio_rows(forest: str, meta: dict, grkoa: dict, ompl: dict, limit_ms: float) -> List[str]:
    """
    Rows of the ratio table for one forest: ours / theirs, with the target and verdict.

    ``grkoa`` maps a time scale (1, 10) to GRKOA's runs with that many times the iterations,
    the reference for OMPL at that multiple of GRKOA's median time ``limit_ms``.
    """
    rows = []

    def mean(st: Stats) -> float:
        return float(st.good.mean()) if st.good.size else math.nan

    for ours, theirs, speed in (
        (('ours', 'pso'), ('mealpy', 'OriginalPSO'), 20.0),
        (('ours', 'woa'), ('mealpy', 'OriginalWOA'), 20.0),
        (('ours', 'pso'), ('pyswarms', 'GlobalBestPSO'), 1.0),
    ):
        a, b = meta[ours], meta[theirs]
        up, lr = b.median_ms / a.median_ms, mean(a) / mean(b)
        quality = lr <= 1.0 and a.rate >= b.rate
        target = f'>= {speed:g}x faster' + (', no worse' if speed > 1 else '')
        met = up >= speed and (quality or speed == 1.0)
        rows.append(
            f'| {forest} | our {ours[1].upper()} vs {" ".join(theirs)} | {up:.1f}x | '
            f'{lr:.4f} | {a.rate:.0%} vs {b.rate:.0%} | {target} | '
            f'{"yes" if met else "**no**"} |'
        )
    for (name, scale), st in ompl.items():
        g = grkoa[scale]
        if st.good.size:
            # The same objective (length + band) for both, by one rule (path_objective).
            lr = float(g.good_objectives.mean() / st.good_objectives.mean())
            cell, met = f'{lr:.4f} (objective)', lr <= 1.0 and g.rate >= st.rate
        else:
            cell, met = 'OMPL: no accepted path', g.rate > 0
        rows.append(
            f'| {forest} | GRKOA {scale * ITERATIONS} it. vs OMPL {name} @ {scale} x '
            f'{limit_ms:.1f} ms | {st.median_ms / g.median_ms:.2f}x (time used) | '
            f'{cell} | {g.rate:.0%} vs {st.rate:.0%} | no longer, equal time | '
            f'{"yes" if met else "**no**"} |'
        )
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--runs', type=int, default=20, help='seeds per optimiser (>= 20)')
    ap.add_argument('--ompl-runs', type=int, default=10, help='runs per planner and limit')
    ap.add_argument('--core', type=int, default=0, help='CPU to pin to; -1 to not pin')
    ap.add_argument('--ompl-seed', type=int, default=1, help="OMPL's global RNG seed")
    ap.add_argument(
        '--pipeline',
        action='store_true',
        help="only the planning pipeline (plan()'s default) beside OMPL on the "
        "same objective at the pipeline's median wall time",
    )
    ap.add_argument(
        '--per-family',
        type=int,
        default=2,
        help='--pipeline: generated worlds per family besides the named ones',
    )
    ap.add_argument('--worlds', default='', help='--pipeline: only these (comma-separated)')
    ap.add_argument(
        '--population-seed', type=int, default=0, help="--pipeline: benchmarks.worlds' seed"
    )
    ap.add_argument(
        '--scale',
        type=float,
        default=1.0,
        help="--pipeline: OMPL's limit in multiples of the pipeline's median wall time",
    )
    ap.add_argument('--chunk', default='', help='--pipeline: K/N, every N-th world from the K-th')
    ap.add_argument(
        '--out', default='', help='--pipeline: append one JSON line per world; resume from it'
    )
    ap.add_argument(
        '--rows', default='', help='--pipeline: only summarise these --out files (comma-sep.)'
    )
    ap.add_argument('--no-per-world', action='store_true', help='--pipeline: no per-world table')
    ap.add_argument(
        '--compact',
        action='store_true',
        help='--pipeline: the per-world table with one row per world (ratios, acceptance)',
    )
    args = ap.parse_args(argv)
    if args.runs < 1 or args.ompl_runs < 1:
        ap.error('--runs and --ompl-runs must be >= 1')
    if not args.scale > 0:
        ap.error(f'--scale must be > 0, not {args.scale}')
    if args.chunk:
        k, _, n = args.chunk.partition('/')
        if not (k.isdigit() and n.isdigit() and 1 <= int(k) <= int(n)):
            ap.error(f'--chunk must be K/N with 1 <= K <= N, not {args.chunk!r}')
    if args.pipeline and args.rows:
        return pipeline_main(args)  # a summary of files: no machine line, no pinning
    quiet(args.ompl_seed)  # before any OMPL object draws its own seed
    if args.core >= 0 and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {args.core})
    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores, '
        f'{cpu_model()}; Python {platform.python_version()}, numpy {np.__version__}; '
        f'pinned to core {args.core}; {args.runs} runs per optimiser, {args.ompl_runs} per '
        f'OMPL planner and limit; pop {POPULATION} x {ITERATIONS} iterations '
        f'= {EVALUATIONS} evaluations; load average {os.getloadavg()[0]:.2f} at start'
    )
    if args.pipeline:
        return pipeline_main(args)
    meta_lines, ompl_lines, ratio_lines = [], [], []
    for forest in ('simple_forest', 'complex_forest'):
        scenario = Scenario.from_yaml(config_path(f'{forest}.yaml'))
        short = forest.split('_')[0]
        _check_equivalence(scenario)
        meta = metaheuristics(scenario, args.runs)
        for (lib, algo), st in meta.items():
            obj = 1e3 * float(np.median(st.inside))
            rest = 1e3 * float(np.median(np.subtract(st.seconds, st.inside)))
            meta_lines.append(
                f'| {short} | {lib} | {algo} | {EVALUATIONS} | '
                f'{st.median_ms:.1f} | {obj:.1f} | {rest:.1f} | '
                f'{st.length_cell()} | {st.rate:.0%} |'
            )
        g = meta[('ours', 'grkoa')]
        grkoa = {
            1: g,
            **{k: grkoa_scaled(scenario, k, args.ompl_runs) for k in OMPL_SCALES if k != 1},
        }
        ompl = sampling_planners(scenario, float(np.median(g.seconds)), args.ompl_runs)
        for k, st in grkoa.items():
            ompl_lines.append(
                f'| {short} | GRKOA (ours), {k * ITERATIONS} iterations | — | '
                f'{st.median_ms:.1f} | {st.rate:.0%} | {st.outcomes} | '
                f'{st.objective_cell()} | {st.length_cell()} |'
            )
        for (name, scale), st in ompl.items():
            ompl_lines.append(
                f'| {short} | OMPL {name} | {scale * g.median_ms:.1f} | '
                f'{st.median_ms:.1f} | {st.rate:.0%} | {st.outcomes} | '
                f'{st.objective_cell()} | {st.length_cell()} |'
            )
        ratio_lines += ratio_rows(short, meta, grkoa, ompl, g.median_ms)
        print(f'({short} forest done)', file=sys.stderr, flush=True)
    _table(
        'Metaheuristics: same PathCost, same budget (lengths over feasible runs)',
        '| forest | library | algorithm | evaluations/run | median ms | objective ms | '
        'rest ms | best length | mean length | feasible |',
        meta_lines,
    )
    _table(
        'Sampling-based planners on length + threat band (success = exact solution '
        'accepted by check_path; objective and lengths over successes)',
        '| forest | planner | time limit ms | median wall ms | success | '
        'no path / rejected | best objective | mean objective | best length | '
        'mean length |',
        ompl_lines,
    )
    _table(
        'Ratios, ours / theirs (speed-up = their median time / ours; metaheuristics: '
        'mean length ratio; OMPL: mean objective ratio)',
        '| forest | comparison | speed-up | mean ratio | feasible / success | target | met |',
        ratio_lines,
    )
    print(f'\nload average {os.getloadavg()[0]:.2f} at the end')
    return 0


def pipeline_main(args) -> int:
    """
    Run the pipeline beside OMPL on the same objective at equal wall time (docstring, top).

    Per world: ``--runs`` seeds of ``plan()`` with its defaults (population 30 x 50
    iterations), each timed as the wall time of the whole call; each OMPL planner then gets
    ``--scale`` x the pipeline's median wall time on that world as its limit, ``--ompl-runs``
    runs each, in one child process kept for the whole run (started again after a crash).
    With ``--out``, every world's record is appended to that file as one JSON line as soon
    as it is done, and worlds already in the file are skipped: a run cut short loses
    nothing, and a later one resumes it. ``--rows`` only summarises such files.
    """
    if args.rows:
        records = _read_records(args.rows.split(','))
        return _summary(records, per_world=not args.no_per_world, compact=args.compact)
    specs = worlds.named() + worlds.population(args.per_family, args.population_seed)
    if args.worlds:
        wanted = args.worlds.split(',')
        unknown = sorted(set(wanted) - {s['name'] for s in specs})
        if unknown:
            sys.exit(f'--worlds: no such world(s) {unknown} (see --per-family)')
        specs = [s for s in specs if s['name'] in wanted]
    if args.chunk:
        k, n = (int(v) for v in args.chunk.split('/'))
        first = k - 1
        specs = specs[first::n]
    done = set()
    if args.out and os.path.exists(args.out):
        done = {r['world'] for r in _read_records([args.out])}
    records = []
    worker = _OmplWorker()
    try:
        for spec in specs:
            if spec['name'] in done:
                continue
            record = _pipeline_world(spec, args, worker)
            records.append(record)
            if args.out:
                with open(args.out, 'a', encoding='utf-8') as fh:
                    fh.write(json.dumps(record) + '\n')
            print(_progress(record), file=sys.stderr, flush=True)
    finally:
        worker.close()
    if args.out:
        records = _read_records([args.out])
    return _summary(records, per_world=not args.no_per_world, compact=args.compact)


def _pipeline_world(spec: dict, args, worker: '_OmplWorker') -> dict:
    """One world: the pipeline's runs, then each OMPL planner's at its median wall time."""
    scenario = worlds.scenario(spec)
    scenario.curvature_bound  # the world's set-up, untimed (OMPL's checker uses it too)
    w = _threat_weight(scenario)
    load = os.getloadavg()[0]
    plan(scenario, seed=10_000)  # warm-up
    mine = []
    for seed in range(args.runs):
        c0, t0 = time.process_time(), time.perf_counter()
        r = plan(scenario, seed=seed)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        ok = bool(r.feasible and check_path(scenario, r.path).feasible)
        mine.append(
            {
                'wall': wall,
                'cpu': cpu,
                'objective': path_objective(scenario, w, r.path),
                'length': float(r.length),
                'feasible': ok,
                'outcome': 'ok' if ok else 'rejected',
            }
        )
    limit = args.scale * float(np.median([m['wall'] for m in mine]))
    record = {
        'world': spec['name'],
        'family': spec.get('family', 'named'),
        'limit': limit,
        'scale': args.scale,
        'load': load,
        'pipeline': mine,
    }
    forest = OmplForest(scenario, w)
    for name in LIKE_FOR_LIKE:
        task = {
            'world': spec,
            'planner': name,
            'limit': limit,
            'runs': args.ompl_runs,
            'seed': args.ompl_seed,
        }
        runs = []
        results, crashed = worker.run(task)
        for wall, cpu, P in results:
            if P is None:
                outcome = 'crash' if crashed else 'none'
                runs.append({'wall': wall, 'cpu': cpu, 'feasible': False, 'outcome': outcome})
                continue
            # The wheel's AORRTC, when the straight line is free, returns a zero-length path
            # at the goal ('Zero-length path found'): an exact solution with the wrong ends.
            ends = np.allclose(P[[0, -1]], [forest.start_xyz, forest.goal_xyz])
            ok = bool(ends and check_path(scenario, P).feasible)
            runs.append(
                {
                    'wall': wall,
                    'cpu': cpu,
                    'objective': path_objective(scenario, w, P),
                    'length': float(polyline_length(P)),
                    'feasible': ok,
                    'outcome': 'ok' if ok else ('rejected' if ends else 'wrong ends'),
                }
            )
        record[name] = runs
    return record


def ompl_runs(task: dict) -> list:
    """
    Run one OMPL planner ``runs`` times on a world: [(wall s, CPU s, polyline or None)].

    The polyline is None when the run found no exact solution. OMPL's global generator is
    seeded once per process (before its first draw; OMPL refuses a later seed), so the first
    task of a child is seeded and the next ones go on from where it left off.
    """
    global _SEEDED
    quiet(None if _SEEDED else task['seed'])
    _SEEDED = True
    scenario = worlds.scenario(task['world'])
    forest = OmplForest(scenario, _threat_weight(scenario))
    cls = PLANNERS[task['planner']]
    forest.solve(cls, 0.01)  # warm-up
    out = []
    for _ in range(task['runs']):
        c0 = time.process_time()
        wall, P = forest.solve(cls, task['limit'])
        cpu = time.process_time() - c0
        out.append((wall, cpu, P))
    return out


_SEEDED = False  # ompl_runs: has this process seeded OMPL's generator?


class _OmplWorker:
    """
    Run ompl_runs in one child process, kept across worlds.

    A planner that crashes the child counts as runs without a path, and the next task starts
    a new child.

    The 2.0.1 wheel's AORRTC ends the process with a segmentation fault on some forests
    (big_box, after 'Failed to find any neighbours for a state'); the child keeps the
    benchmark alive and the crash is reported.
    """

    def __init__(self):
        self._pool = None

    def run(self, task: dict):
        """Return ompl_runs(task) and whether the child crashed (then: no paths)."""
        from concurrent.futures import ProcessPoolExecutor
        from concurrent.futures.process import BrokenProcessPool
        import multiprocessing

        if self._pool is None:
            ctx = multiprocessing.get_context('spawn')
            self._pool = ProcessPoolExecutor(1, mp_context=ctx)
        try:
            return self._pool.submit(ompl_runs, task).result(), False
        except BrokenProcessPool:
            self.close()
            print(
                f'OMPL {task["planner"]} crashed on {task["world"]["name"]}: counted as '
                f'{task["runs"]} runs without a path',
                file=sys.stderr,
                flush=True,
            )
            return [(task['limit'], None, None)] * task['runs'], True

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


def _read_records(paths: List[str]) -> List[dict]:
    """Read the records of ``--out`` files, the last one of a world winning."""
    out = {}
    for path in paths:
        with open(path, encoding='utf-8') as fh:
            for line in fh:
                if line.strip():
                    r = json.loads(line)
                    out[r['world']] = r
    return list(out.values())


def _mean_objective(runs: List[dict]) -> float:
    """Mean objective over the runs check_path accepts; nan if none."""
    good = [r['objective'] for r in runs if r['feasible']]
    return float(np.mean(good)) if good else math.nan


def world_ratio(record: dict, name: str):
    """
    Divide the pipeline's mean objective by OMPL planner ``name``'s, on one world's record.

    Returns (ratio, no costlier): ratio nan when either side has no accepted path; a world
    where OMPL has none and the pipeline has one counts as no costlier, one where the
    pipeline has none as costlier.
    """
    mine, theirs = _mean_objective(record['pipeline']), _mean_objective(record[name])
    if math.isnan(mine):
        return math.nan, False
    if math.isnan(theirs):
        return math.nan, True
    ratio = mine / theirs
    return ratio, ratio <= 1.0


def _cell(runs: List[dict], key: str) -> str:
    good = [r[key] for r in runs if r['feasible']]
    return f'{min(good):.2f} | {np.mean(good):.2f}' if good else '— | —'


def _progress(record: dict) -> str:
    """One line per world while the run goes: its limit and the ratio per planner."""
    parts = []
    for name in LIKE_FOR_LIKE:
        ratio, ok = world_ratio(record, name)
        rate = np.mean([r['feasible'] for r in record[name]])
        parts.append(f'{name} {ratio:.4f} ({rate:.0%})')
    return (
        f'{record["world"]}: limit {1e3 * record["limit"]:.0f} ms, load {record["load"]:.1f}; '
        + ', '.join(parts)
    )


OUTCOMES = ('none', 'wrong ends', 'rejected', 'crash')  # an OMPL run not accepted: why


def _summary(records: List[dict], per_world: bool = True, compact: bool = False) -> int:
    """Print the per-world table, then per planner the share no costlier and the ratios."""
    if not records:
        print('no worlds')
        return 1
    if per_world and compact:
        lines = []
        for rec in records:
            p = rec['pipeline']
            cells = []
            for name in LIKE_FOR_LIKE:
                ratio, _ = world_ratio(rec, name)
                runs = rec[name]
                crashed = any(r['outcome'] == 'crash' for r in runs)
                accepted = f'{sum(r["feasible"] for r in runs)}/{len(runs)}'
                shown = 'crash' if crashed else accepted
                cells.append(f'{"—" if math.isnan(ratio) else f"{ratio:.4f}"} ({shown})')
            lines.append(
                f'| {rec["world"]} | {1e3 * rec["limit"]:.0f} | {_ms(p, "cpu", "")} | '
                f'{sum(r["feasible"] for r in p)}/{len(p)} | {_cell(p, "objective")} | '
                + ' | '.join(cells)
                + ' |'
            )
        _table(
            "One row per world: OMPL's limit (ms), the pipeline's median CPU ms, plans "
            'accepted, best and mean objective, then per planner the ratio of means '
            '(runs accepted, or crash)',
            '| world | limit ms | pipeline CPU ms | accepted | best objective | mean objective | '
            + ' | '.join(f'{name} ratio' for name in LIKE_FOR_LIKE)
            + ' |',
            lines,
        )
    elif per_world:
        lines = []
        for rec in records:
            p = rec['pipeline']
            lines.append(
                f'| {rec["world"]} | pipeline (ours) | — | '
                f'{_ms(p, "wall", "")} | {_ms(p, "cpu", "")} | '
                f'{np.mean([r["feasible"] for r in p]):.0%} | {_cell(p, "objective")} | '
                f'{_cell(p, "length")} | — |'
            )
            for name in LIKE_FOR_LIKE:
                o = rec[name]
                ratio, _ = world_ratio(rec, name)
                lines.append(
                    f'| {rec["world"]} | OMPL {name} | {1e3 * rec["limit"]:.1f} | '
                    f'{_ms(o, "wall", "")} | {_ms(o, "cpu", "")} | '
                    f'{np.mean([r["feasible"] for r in o]):.0%} | '
                    f'{_cell(o, "objective")} | {_cell(o, "length")} | '
                    f'{"—" if math.isnan(ratio) else f"{ratio:.4f}"} |'
                )
        _table(
            "The pipeline beside OMPL on length + threat band, OMPL's limit = "
            f"{records[0]['scale']:g} x the pipeline's median wall time (objective and "
            'lengths over runs accepted by check_path; ratio = the pipeline mean objective / '
            'theirs)',
            '| world | planner | time limit ms | median wall ms | median CPU ms | accepted | '
            'best objective | mean objective | best length | mean length | objective ratio |',
            lines,
        )
    pipe = [r for rec in records for r in rec['pipeline']]
    print(
        f'\n{len(records)} worlds; the pipeline: {sum(r["feasible"] for r in pipe)}/'
        f'{len(pipe)} plans accepted by check_path; median wall {_ms(pipe, "wall")}, '
        f'CPU {_ms(pipe, "cpu")} per plan; load average at the start of a world: median '
        f'{np.median([r["load"] for r in records]):.1f}, max '
        f'{max(r["load"] for r in records):.1f}'
    )
    print('\nPer planner, over the worlds (ratio = pipeline / OMPL; <= 1: no costlier):\n')
    print(
        '| planner | worlds | pipeline no costlier | OMPL: no accepted path | '
        'no costlier where both have one | ratio p5 | '
        'median | p95 | max | OMPL runs accepted | ' + ' / '.join(OUTCOMES) + ' | '
        'median CPU ms |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    worst = {}
    for name in LIKE_FOR_LIKE:
        pairs = [(world_ratio(rec, name), rec['world']) for rec in records]
        ok = sum(1 for (_, good), _ in pairs if good)
        a = np.array([ratio for (ratio, _), _ in pairs if not math.isnan(ratio)])
        missing = sum(1 for rec in records if math.isnan(_mean_objective(rec[name])))
        runs = [r for rec in records for r in rec[name]]
        counts = [sum(1 for r in runs if r['outcome'] == k) for k in OUTCOMES]
        q = np.percentile(a, [5, 50, 95]) if a.size else [math.nan] * 3
        print(
            f'| OMPL {name} | {len(records)} | {ok} ({ok / len(records):.1%}) | {missing} | '
            f'{int(np.sum(a <= 1.0))}/{a.size} | '
            f'{q[0]:.4f} | {q[1]:.4f} | {q[2]:.4f} | {a.max() if a.size else math.nan:.4f} | '
            f'{sum(r["feasible"] for r in runs)}/{len(runs)} '
            f'({np.mean([r["feasible"] for r in runs]):.0%}) | '
            f'{" / ".join(map(str, counts))} | {_ms(runs, "cpu")} |'
        )
        ranked = sorted(((ratio, w) for (ratio, _), w in pairs if not math.isnan(ratio)))
        worst[name] = ranked[::-1][:5]
    print('\nWorst worlds (highest ratio) per planner:')
    for name, rows in worst.items():
        print(f'- OMPL {name}: ' + ', '.join(f'{w} {ratio:.4f}' for ratio, w in rows))
    print('\nBy family (worlds where the pipeline is no costlier / worlds; median ratio):')
    families = sorted({rec['family'] for rec in records})
    for name in LIKE_FOR_LIKE:
        cells = []
        for fam in families:
            rs = [world_ratio(rec, name) for rec in records if rec['family'] == fam]
            finite = [r for r, _ in rs if not math.isnan(r)]
            med = float(np.median(finite)) if finite else math.nan
            cells.append(f'{fam} {sum(g for _, g in rs)}/{len(rs)} ({med:.4f})')
        print(f'- OMPL {name}: ' + ', '.join(cells))
    print(f'\nload average {os.getloadavg()[0]:.2f} at the end')
    return 0


def _ms(runs: List[dict], key: str, unit: str = ' ms') -> str:
    """Median of a time field in ms, over the runs where it is known."""
    v = [r[key] for r in runs if r[key] is not None]
    return f'{1e3 * np.median(v):.1f}{unit}' if v else '—'


def _check_equivalence(scenario: Scenario):
    """Our rows call the optimiser as plan() does: the same seed must give the same path."""
    f = CountedObjective(our_problem(scenario).cost)
    x = run_ours(f, 'grkoa', 7)
    ref = plan(
        scenario,
        settings=PlannerSettings(
            population=POPULATION, iterations=ITERATIONS, seed=7, **PAPER_MODE
        ),
    )
    if not np.array_equal(f.cost.path(x), ref.path) or f.rows != ref.evaluations:
        raise RuntimeError('the benchmark does not reproduce plan(): fix it before timing')


def _table(title: str, header: str, lines: List[str]):
    print()
    print(f'{title}:')
    print()
    print(header)
    print('|' + '---|' * (header.count('|') - 1))
    for line in lines:
        print(line)
    sys.stdout.flush()


if __name__ == '__main__':
    sys.exit(main())
