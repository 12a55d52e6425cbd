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
Wall time of one plan per algorithm and forest, and the share spent in the objective.

    bash run.sh python benchmarks/plan_speed.py [--runs 50] [--core 0]
    bash run.sh python -m benchmarks.plan_speed --pipeline [--runs 30]

Runs pinned to one core (``--core``, default 0) with BLAS threads set to 1. Prints a
Markdown table: median and p95 of ``PlanResult.seconds`` (the optimisation's wall time) over
``--runs`` seeds, the median time inside the objective and its share, and the optimiser's
own overhead (the rest). A benchmark, not a test: the machine is shared and noisy.

``--pipeline``: ``plan()`` with its default settings instead (corridor seeding, GRKOA, the
refinement), timed in CPU time (``time.process_time``) around the whole call: median and
p95 per forest, and the median CPU time of its parts, the corridor search
(``pipeline.corridor_seeds``), the refinement (``pipeline.refine_candidates``) and the
global search with the rest (the difference), with the refinement's evaluations.
"""

import argparse
import dataclasses
import os
import platform
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from grkoa_planner import PAPER_MODE, Scenario  # noqa: E402
from grkoa_planner.planning.planner import build_problem, resolve_settings, solve  # noqa: E402
from grkoa_planner.resources import config_path  # noqa: E402
import numpy as np  # noqa: E402

# The paper's algorithm alone: no corridor seeding, no refinement (quality.py times those).
PAPER = PAPER_MODE


class ObjectiveTimer:
    """Wraps a problem's objective to add up the time spent inside it."""

    def __init__(self, objective):
        self.seconds = 0.0
        self.objective = objective

    def __call__(self, X):
        t0 = time.perf_counter()
        try:
            return self.objective(X)
        finally:
            self.seconds += time.perf_counter() - t0


def timed_plan(scenario, algorithm: str, seed: int):
    """plan() in its two steps, with the objective timed: (PlanResult, seconds inside it)."""
    problem = build_problem(
        scenario, settings=resolve_settings(scenario, algorithm=algorithm, seed=seed, **PAPER)
    )
    timer = ObjectiveTimer(problem.objective)
    result = solve(dataclasses.replace(problem, objective=timer))
    return result, timer.seconds


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--runs', type=int, default=50)
    ap.add_argument('--core', type=int, default=0, help='CPU to pin to; -1 to not pin')
    ap.add_argument('--algorithms', default='grkoa,koa,pso,woa')
    ap.add_argument(
        '--pipeline',
        action='store_true',
        help="time plan()'s default pipeline in CPU time, with its parts",
    )
    args = ap.parse_args(argv)
    if args.core >= 0 and hasattr(os, 'sched_setaffinity'):
        os.sched_setaffinity(0, {args.core})
    if args.pipeline:
        return pipeline_speed(args)
    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores, '
        f'{cpu_model()}; Python {platform.python_version()}, numpy {np.__version__}; '
        f'pinned to core {args.core}; {args.runs} runs each, pop 30 x 50 iterations'
    )
    print()
    print(
        '| forest | algorithm | median ms | p95 ms | objective ms (median) | objective share '
        '| optimiser overhead ms |'
    )
    print('|---|---|---|---|---|---|---|')
    for forest in ('simple_forest', 'complex_forest'):
        scenario = Scenario.from_yaml(config_path(f'{forest}.yaml'))
        for algo in args.algorithms.split(','):
            timed_plan(scenario, algo, 10_000)  # warm-up
            total, inside = [], []
            for seed in range(args.runs):
                r, seconds = timed_plan(scenario, algo, seed)
                total.append(r.seconds)
                inside.append(seconds)
            total, inside = np.array(total) * 1e3, np.array(inside) * 1e3
            med, p95, obj = np.median(total), np.percentile(total, 95), np.median(inside)
            print(
                f'| {forest.split("_")[0]} | {algo} | {med:.1f} | {p95:.1f} | {obj:.1f} | '
                f'{np.median(inside / total):.0%} | {np.median(total - inside):.1f} |'
            )
            sys.stdout.flush()
    return 0


class PartTimer:
    """Wraps a function of a module to add up its CPU time; restores it on ``close``."""

    def __init__(self, module, name: str):
        self.module, self.name = module, name
        self.function = getattr(module, name)
        self.seconds = 0.0
        setattr(module, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.process_time()
        try:
            return self.function(*args, **kwargs)
        finally:
            self.seconds += time.process_time() - t0

    def close(self):
        setattr(self.module, self.name, self.function)


def pipeline_speed(args) -> int:
    """Print the CPU time of plan()'s default pipeline per forest, and of its parts."""
    from grkoa_planner import plan
    from grkoa_planner.planning import pipeline

    print(
        f'machine: {platform.machine()}, {os.cpu_count()} cores, {cpu_model()}; Python '
        f'{platform.python_version()}, numpy {np.__version__}; pinned to core {args.core}; '
        f'{args.runs} runs each (seeds 0..{args.runs - 1}), plan() defaults (corridors, '
        f'GRKOA 30 x 50, refinement); CPU time; load average {os.getloadavg()[0]:.2f}'
    )
    print()
    print(
        '| forest | median ms | p95 ms | corridor search ms | refinement ms '
        '| global search and rest ms | refinement evaluations |'
    )
    print('|---|---|---|---|---|---|---|')
    for forest in ('simple_forest', 'complex_forest'):
        scenario = Scenario.from_yaml(config_path(f'{forest}.yaml'))
        scenario.curvature_bound  # the world's set-up, not the plan's (as quality.py)
        plan(scenario, seed=10_000)  # warm-up
        rows = []
        for seed in range(args.runs):
            parts = [
                PartTimer(pipeline, 'corridor_seeds'),
                PartTimer(pipeline, 'refine_candidates'),
            ]
            try:
                t0 = time.process_time()
                r = plan(scenario, seed=seed)
                total = time.process_time() - t0
            finally:
                for p in parts:
                    p.close()
            corr, ref = parts[0].seconds, parts[1].seconds
            rows.append((total, corr, ref, total - corr - ref, r.refine_evaluations))
        t = np.array(rows)
        ms = t[:, :4] * 1e3
        print(
            f'| {forest.split("_")[0]} | {np.median(ms[:, 0]):.1f} | '
            f'{np.percentile(ms[:, 0], 95):.1f} | {np.median(ms[:, 1]):.1f} | '
            f'{np.median(ms[:, 2]):.1f} | {np.median(ms[:, 3]):.1f} | {np.median(t[:, 4]):.0f} |'
        )
        sys.stdout.flush()
    print(f'\nload average after: {os.getloadavg()[0]:.2f}')
    return 0


def cpu_model():
    try:
        with open('/proc/cpuinfo') as fh:
            for line in fh:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown CPU'


if __name__ == '__main__':
    sys.exit(main())
