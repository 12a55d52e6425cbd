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
Path quality: the gap of each plan to an independent reference, over many worlds.

    bash run.sh python -m benchmarks.quality [--seeds 3] [--population] [--jobs 2]
    bash run.sh python -m benchmarks.quality --make-references     # = references --named

Worlds: the named forests (config/simple_forest.yaml, config/complex_forest.yaml,
benchmarks/forests/*.yaml) and, with ``--population``, the generated ones of
benchmarks/worlds.py. Planners, at the paper's budget (population 30 x 50 iterations,
5 waypoints, 100 samples): the pipeline (``plan()``'s default, around GRKOA) and the
paper's GRKOA (``refine=False, seeding='random'``); ``--planners`` adds the pipeline
around PSO.

References: benchmarks/references.py (scipy's differential evolution and OMPL Informed
RRT*, nothing of the planner's search), in benchmarks/forests/references.json and
population_references.json; each file says its budget and its command.

Per plan: the objective (PathCost: length + threat band + penalties), feasibility by
``check_path`` and by the stress suite's independent checker (stress/feasibility.py), the
CPU time of the whole ``plan()`` call. Per world: the mean gap over the seeds' feasible
plans, 100 (cost - reference) / reference. Over the worlds: the mean, p95 and max of the
per-world gaps, the worst five named, the run-level p95 and max, feasibility rates, and
the CPU time's median and p95. A plan may beat its reference: the gap is then negative.
BLAS threads are set to 1; a benchmark, not a test: the machine is shared, times noisy.
"""

import argparse
import json
import os
import platform
import sys
import time
from typing import Dict, List

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from benchmarks import references, worlds  # noqa: E402
from grkoa_planner import PAPER_MODE, plan  # noqa: E402
from grkoa_planner.path.cost import check_path  # noqa: E402
from grkoa_planner.planning import pipeline  # noqa: E402
import numpy as np  # noqa: E402
from stress.feasibility import World  # noqa: E402

PAPER = PAPER_MODE
PLANNERS = {
    'pipeline': {'algorithm': 'grkoa'},
    'paper GRKOA': {'algorithm': 'grkoa', **PAPER},
    'pipeline PSO': {'algorithm': 'pso'},
    # The pipeline with absolute lattice layers (corridors.find_corridors(follow_terrain=
    # False)); plan()'s default has layers above the ground (pipeline.CORRIDOR_OPTIONS).
    'pipeline (absolute layers)': {'algorithm': 'grkoa', 'follow_terrain': False},
    # The pipeline with a fifth of the global search (30 x 10): what the refinement and the
    # corridors find without most of it (docs/RESULTS.md, "Speed, second pass").
    'pipeline (10 iterations)': {'algorithm': 'grkoa', 'iterations': 10},
    # The pipeline whose global search runs all its iterations, as before the stall end
    # (planner.stall_iterations 0; docs/RESULTS.md, "Speed, sixth pass").
    'pipeline (no stall)': {'algorithm': 'grkoa', 'stall_iterations': 0},
}
DEFAULT_PLANNERS = ('pipeline', 'paper GRKOA')
WAYPOINTS, SAMPLES = references.WAYPOINTS, references.SAMPLES


_SCENARIOS: Dict[str, object] = {}


def _scenario(spec: dict):
    """
    Return the world's Scenario, built once per process, its curvature bound computed.

    The bound is the world's set-up (the node computes it when the terrain changes, not
    per plan), so it is kept out of the plans' CPU time.
    """
    if spec['name'] not in _SCENARIOS:
        sc = worlds.scenario(spec)
        sc.curvature_bound
        _SCENARIOS[spec['name']] = sc
    return _SCENARIOS[spec['name']]


def quality_task(task: dict) -> dict:
    """One plan: ``{'world': spec, 'planner': label, 'seed'}`` -> its figures (a dict)."""
    spec = task['world']
    sc = _scenario(spec)
    kwargs = dict(task.get('kwargs') or PLANNERS[task['planner']])
    saved = dict(pipeline.CORRIDOR_OPTIONS)
    if 'follow_terrain' in kwargs:
        pipeline.CORRIDOR_OPTIONS['follow_terrain'] = kwargs.pop('follow_terrain')
    try:
        t0 = time.process_time()
        r = plan(sc, seed=int(task['seed']), waypoints=WAYPOINTS, samples=SAMPLES, **kwargs)
        cpu = time.process_time() - t0
    finally:
        pipeline.CORRIDOR_OPTIONS.clear()
        pipeline.CORRIDOR_OPTIONS.update(saved)
    return {
        'world': spec['name'],
        'family': spec.get('family', 'named'),
        'planner': task['planner'],
        'seed': int(task['seed']),
        'cost': float(r.cost),
        'length': float(r.length),
        'feasible': bool(r.feasible),
        'check_path': bool(check_path(sc, r.path).feasible),
        'independent_checker': bool(World(worlds.parameters(spec)).check(r.path).ok),
        'seconds': float(r.seconds),
        'cpu_ms': 1e3 * cpu,
        'evaluations': int(r.evaluations + r.refine_evaluations),
    }


def load_references() -> Dict[str, dict]:
    """World name -> reference entry, from both files (those that exist)."""
    out = {}
    for path in (references.NAMED_FILE, references.POPULATION_FILE):
        if os.path.exists(path):
            with open(path, encoding='utf-8') as fh:
                out.update(json.load(fh).get('worlds', {}))
    return out


def summarise(rows: List[dict], refs: Dict[str, dict], label: str) -> List[str]:
    """Markdown lines: the distribution of one planner's gaps over the worlds."""
    mine = [r for r in rows if r['planner'] == label]
    by_world: Dict[str, list] = {}
    for r in mine:
        by_world.setdefault(r['world'], []).append(r)
    gaps, run_gaps, no_ref, family = {}, [], [], {}
    for name, rs in by_world.items():
        ref = refs.get(name, {}).get('cost')
        if ref is None:
            no_ref.append(name)
            continue
        g = [
            100.0 * (r['cost'] - ref) / ref
            for r in rs
            if r['check_path'] and r['independent_checker']
        ]
        run_gaps += g
        if g:
            gaps[name] = float(np.mean(g))
            family.setdefault(rs[0]['family'], []).append(gaps[name])
    n = len(mine)
    ok_cp = sum(r['check_path'] for r in mine)
    ok_ind = sum(r['independent_checker'] for r in mine)
    cpu = np.array([r['cpu_ms'] for r in mine]) if mine else np.array([np.nan])
    v = np.array(list(gaps.values())) if gaps else np.array([np.nan])
    rg = np.array(run_gaps) if run_gaps else np.array([np.nan])
    worst = sorted(gaps.items(), key=lambda t: -t[1])[:5]
    lines = [
        f'**{label}**: {len(by_world)} worlds, {n} plans',
        f'- feasible: {ok_cp}/{n} by check_path, {ok_ind}/{n} by the independent checker',
        f'- per-world mean gap over {len(gaps)} worlds with a reference: mean '
        f'{np.mean(v):+.2f} %, median {np.median(v):+.2f} %, p95 '
        f'{np.percentile(v, 95):+.2f} %, max {np.max(v):+.2f} %; below the reference '
        f'(negative) in {int(np.sum(v < -0.01))} worlds',
        f'- per plan: p95 {np.percentile(rg, 95):+.2f} %, max {np.max(rg):+.2f} %',
        '- worst five worlds: ' + ', '.join(f'{w} {g:+.2f} %' for w, g in worst),
        f'- CPU time of plan(): median {np.median(cpu):.0f} ms, p95 '
        f'{np.percentile(cpu, 95):.0f} ms, max {np.max(cpu):.0f} ms',
        '- by family (mean of per-world gaps): '
        + ', '.join(f'{f} {np.mean(g):+.2f} % ({len(g)})' for f, g in sorted(family.items())),
    ]
    if no_ref:
        lines.append(f'- no independent reference (not counted): {", ".join(no_ref)}')
    return lines


def named_table(rows: List[dict], refs: Dict[str, dict], labels) -> List[str]:
    """Markdown table of the named forests: one row per forest and planner."""
    out = [
        '| forest | reference | found by | planner | feasible (check_path / independent) '
        '| mean gap % | max gap % | median CPU ms |',
        '|---|---|---|---|---|---|---|---|',
    ]
    for spec in worlds.named():
        ref = refs.get(spec['name'], {})
        for label in labels:
            rs = [r for r in rows if r['planner'] == label and r['world'] == spec['name']]
            if not rs:
                continue
            g = [
                100.0 * (r['cost'] - ref['cost']) / ref['cost']
                for r in rs
                if ref.get('cost') and r['check_path'] and r['independent_checker']
            ]
            gap = f'{np.mean(g):+.2f} | {np.max(g):+.2f}' if g else '— | —'
            by = ref.get('found_by', '—').split(',')[0]
            out.append(
                f'| {spec["name"]} | {ref.get("cost") or float("nan"):.3f} | {by} | '
                f'{label} | {sum(r["check_path"] for r in rs)}/{len(rs)} / '
                f'{sum(r["independent_checker"] for r in rs)}/{len(rs)} | {gap} | '
                f'{np.median([r["cpu_ms"] for r in rs]):.0f} |'
            )
    return out


def run_tasks(tasks: List[dict], jobs: int, log=None, scheduler=None) -> List[dict]:
    """Run quality_task over the tasks on the project's batch runner (local pool or Dask)."""
    from grkoa_planner.apps.experiment.batch import iter_batch

    out = []
    for _, r in iter_batch(quality_task, with_ids(tasks), jobs=jobs, scheduler=scheduler):
        out.append(r)
        if log is not None:
            log(r)
    return out


def with_ids(tasks: List[dict]) -> List[dict]:
    """Give every task the unique 'id' the batch runner wants (its place in the list)."""
    return [t if 'id' in t else dict(t, id=f'task-{i}') for i, t in enumerate(tasks)]


def _key(task: dict) -> tuple:
    return (task['world']['name'], task['planner'], int(task['seed']))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--seeds', type=int, default=3)
    ap.add_argument(
        '--population-seeds',
        type=int,
        default=None,
        help='seeds on the generated worlds (default: --seeds)',
    )
    ap.add_argument('--population', action='store_true', help='the generated worlds too')
    ap.add_argument('--per-family', type=int, default=15)
    ap.add_argument('--worlds', default='', help='comma-separated names (default: all)')
    ap.add_argument('--families', default='', help='generated worlds of these families only')
    ap.add_argument(
        '--planners',
        default=','.join(DEFAULT_PLANNERS),
        help=f'comma-separated, of {list(PLANNERS)}',
    )
    ap.add_argument('--jobs', type=int, default=1)
    ap.add_argument(
        '--scheduler',
        default=None,
        metavar='ADDRESS|local',
        help='run the tasks on a Dask cluster (local: a LocalCluster of '
        '--jobs workers); default: this machine',
    )
    ap.add_argument('--core', type=int, default=-1, help='CPU to pin to (default: none)')
    ap.add_argument(
        '--make-references',
        action='store_true',
        help="make the named forests' references (benchmarks.references --named)",
    )
    ap.add_argument(
        '--more-waypoints',
        type=int,
        default=0,
        metavar='M',
        help='add a planner: the pipeline, then M waypoints '
        '(plan(more_waypoints=M)); its gap is to the 5-waypoint reference',
    )
    ap.add_argument('--out', help="also write every plan's figures as JSON here")
    ap.add_argument(
        '--runs-log',
        help='append each plan here (JSON lines); plans already in it are not made again',
    )
    ap.add_argument(
        '--rows',
        help='plan nothing: summarise the plans of an --out file against the current references',
    )
    args = ap.parse_args(argv)
    if args.make_references:
        return references.main(
            ['--named', '--jobs', str(args.jobs)]
            + (['--scheduler', args.scheduler] if args.scheduler else [])
        )
    if args.core >= 0 and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {args.core})
    labels = [p for p in args.planners.split(',') if p]
    unknown = [p for p in labels if p not in PLANNERS]
    if unknown:
        ap.error(f'unknown planner(s) {unknown}; known: {list(PLANNERS)}')
    specs = worlds.named() + (worlds.population(args.per_family) if args.population else [])
    if args.worlds:
        specs = [s for s in specs if s['name'] in args.worlds.split(',')]
    if args.families:
        specs = [
            s for s in specs if s.get('family', 'named') in args.families.split(',') + ['named']
        ]
    refs = load_references()
    kwargs = {p: PLANNERS[p] for p in labels}
    if args.more_waypoints:
        label = f'pipeline, then {args.more_waypoints} waypoints'
        kwargs[label] = {**PLANNERS['pipeline'], 'more_waypoints': args.more_waypoints}
        labels.append(label)

    def seeds(spec):
        n = (
            args.seeds
            if 'file' in spec or args.population_seeds is None
            else args.population_seeds
        )
        return range(n)

    tasks = [
        {'world': s, 'planner': p, 'kwargs': kwargs[p], 'seed': k}
        for s in specs
        for p in labels
        for k in seeds(s)
    ]
    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores (shared); Python '
        f'{platform.python_version()}, numpy {np.__version__}; {len(specs)} worlds x '
        f'{args.seeds} seeds (generated worlds: {args.population_seeds or args.seeds}) x '
        f'{len(labels)} planners, population 30 x 50 iterations, '
        f'{WAYPOINTS} waypoints, {SAMPLES} samples; {args.jobs} job(s); load average '
        f'{os.getloadavg()[0]:.2f}',
        flush=True,
    )
    t0 = time.perf_counter()
    if args.rows:
        with open(args.rows, encoding='utf-8') as fh:
            names = {s['name'] for s in specs}
            rows = [r for r in json.load(fh) if r['world'] in names and r['planner'] in labels]
        print(f'({len(rows)} plans read from {args.rows})\n')
    else:
        done = {}
        if args.runs_log and os.path.exists(args.runs_log):
            with open(args.runs_log, encoding='utf-8') as fh:
                for line in fh:
                    r = json.loads(line)
                    done[(r['world'], r['planner'], r['seed'])] = r

        def log(r):
            if args.runs_log:
                with open(args.runs_log, 'a', encoding='utf-8') as fh:
                    fh.write(json.dumps(r) + '\n')

        rows = [done[_key(t)] for t in tasks if _key(t) in done]
        rows += run_tasks(
            [t for t in tasks if _key(t) not in done], args.jobs, log, scheduler=args.scheduler
        )
        print(
            f'({len(rows)} plans, {len(done)} of them from --runs-log, in '
            f'{time.perf_counter() - t0:.0f} s wall)\n'
        )
    print(
        'gap: 100 (objective - reference) / reference, objective = PathCost (length + '
        'threat band + penalties), over plans feasible by both checkers\n'
    )
    for label in labels:
        print('\n'.join(summarise(rows, refs, label)) + '\n')
    print('\n'.join(named_table(rows, refs, labels)))
    if args.out:
        with open(args.out, 'w', encoding='utf-8') as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
