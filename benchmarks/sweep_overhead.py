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
Wall time of the paper's experiment on the local process pool and on a Dask LocalCluster.

    bash run.sh python -m benchmarks.sweep_overhead [--trials 100] [--workers 2] [--rounds 2]

Runs the trials of ``grkoa-experiment`` (both forests, the four algorithms, seeds
0..T-1, the paper's budget) through ``experiment.batch`` with ``--jobs W`` and with
``--scheduler local`` (W single-threaded workers), alternating the two ``--rounds`` times
so that a change in the machine's load hits both alike. Prints one line per run, then a
Markdown table with the best run of each way: wall time, the ratio to the pool, the time
to start the LocalCluster (measured on its own), the overhead per task, (Dask - pool) /
tasks, with and without that start-up, and the worker time spent outside the plans per
task, (workers x wall - time inside the plans) / tasks; then the CPU time of all the
processes of each way (this one and its children, reaped), which a busy machine does not
inflate as it does wall times, and its difference per task. It also checks that both ways
gave the same records (all but ``seconds``). A benchmark, not a test: on a shared machine
the figures are noisy.
"""

import argparse
import os
import platform
import resource
import sys
import time

from grkoa_planner.apps.experiment.batch import connect, run_batch
from grkoa_planner.apps.experiment.run import (
    _scenario,
    DEFAULT_ALGORITHMS,
    DEFAULT_CONFIGS,
    run_trial,
    trial_tasks,
)
from grkoa_planner.resources import config_path


def _tasks(trials: int):
    forests = {
        os.path.splitext(name)[0]: _scenario(os.path.abspath(config_path(name)))
        for name in DEFAULT_CONFIGS
    }
    return trial_tasks(forests, DEFAULT_ALGORITHMS, trials, None, None)


def _cpu() -> float:
    """CPU seconds of this process and of its children that have ended (and theirs)."""
    return sum(
        r.ru_utime + r.ru_stime
        for r in (
            resource.getrusage(resource.RUSAGE_SELF),
            resource.getrusage(resource.RUSAGE_CHILDREN),
        )
    )


def _run(tasks, **where):
    t0, c0 = time.perf_counter(), _cpu()
    records = run_batch(run_trial, tasks, **where)
    return time.perf_counter() - t0, _cpu() - c0, records


def _startup(workers: int):
    """Wall seconds to start a LocalCluster of ``workers`` and connect; CPU s, closed too."""
    t0, c0 = time.perf_counter(), _cpu()
    client, cluster = connect('local', workers)
    seconds = time.perf_counter() - t0
    client.close()
    cluster.close()
    return seconds, _cpu() - c0


def _timeless(records):
    return [{k: v for k, v in r.items() if k != 'seconds'} for r in records]


def main(argv=None) -> int:
    """Run the comparison and print it."""
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument('--trials', type=int, default=100, help='seeds per algorithm and forest')
    p.add_argument('--workers', type=int, default=2, help='pool processes and Dask workers')
    p.add_argument('--rounds', type=int, default=2, help='runs of each way, alternated')
    args = p.parse_args(argv)
    tasks = _tasks(args.trials)
    local = f'--scheduler local ({args.workers} workers)'
    ways = {
        f'--jobs {args.workers}': {'jobs': args.workers},
        local: {'scheduler': 'local', 'jobs': args.workers},
    }
    print(
        f'{len(tasks)} trials; {platform.machine()}, {os.cpu_count()} cores, '
        f'load {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}',
        flush=True,
    )
    best, idle, cpus, records = {}, {}, {}, {}
    for rnd in range(args.rounds):
        for name, where in ways.items():
            wall, cpu, got = _run(tasks, **where)
            work = sum(r['seconds'] for r in got)
            # Worker time outside the plans, per task: start-up, hand-over, waiting.
            outside = (args.workers * wall - work) / len(tasks)
            print(
                f'round {rnd + 1}: {name}: {wall:.2f} s wall, {work:.2f} s inside the '
                f'plans, {1e3 * outside:.1f} ms per task outside them, {cpu:.2f} CPU s, '
                f'load {os.getloadavg()[0]:.2f}',
                flush=True,
            )
            if wall < best.get(name, float('inf')):
                best[name], idle[name] = wall, outside
            cpus.setdefault(name, []).append(cpu)
            records[name] = _timeless(got)
    starts = [_startup(args.workers) for _ in range(args.rounds)]
    startup, startup_cpu = min(w for w, _ in starts), min(c for _, c in starts)
    (pool, dask), (pool_idle, dask_idle) = (best[n] for n in ways), (idle[n] for n in ways)
    same = all(r == records[next(iter(ways))] for r in records.values())
    print(f'\nbest of {args.rounds} rounds each:\n')
    print(
        '| way | wall time (s) | ratio to the pool | cluster start (s) | '
        '(Dask - pool) / tasks (ms) | the same less the start (ms) | '
        'worker time outside the plans, per task (ms) |'
    )
    print('|---|---:|---:|---:|---:|---:|---:|')
    print(f'| {next(iter(ways))} | {pool:.2f} | 1.00 | – | – | – | {1e3 * pool_idle:.1f} |')
    print(
        f'| {local} | {dask:.2f} | {dask / pool:.2f} | {startup:.2f} | '
        f'{1e3 * (dask - pool) / len(tasks):.2f} | '
        f'{1e3 * (dask - pool - startup) / len(tasks):.2f} | {1e3 * dask_idle:.1f} |'
    )
    cpu_pool, cpu_dask = (min(cpus[n]) for n in ways)
    print(
        f'\nCPU time (all processes, least of {args.rounds} rounds): {cpu_pool:.2f} s on the '
        f'pool, {cpu_dask:.2f} s on Dask, {1e3 * (cpu_dask - cpu_pool) / len(tasks):.2f} '
        f"ms more per task on Dask; the cluster's start and stop alone take "
        f'{startup_cpu:.2f} CPU s, so '
        f'{1e3 * (cpu_dask - cpu_pool - startup_cpu) / len(tasks):.2f} ms per task without '
        'them'
    )
    print(f'\nsame records both ways (all but seconds): {"yes" if same else "NO"}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
