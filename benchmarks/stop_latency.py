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
How fast a stop takes effect at the largest sizes the node accepts (its resource budget).

    bash run.sh python -m benchmarks.stop_latency [--runs 5] [--no-ros] [--only idle ...]

In-process, the optimisers (``optimiser``): ``plan(should_stop=...)`` with the stop set
``--delay`` s after the first progress report of an endless plan (so that it lands in a
sweep), per algorithm, update order and size; prints the time
from the stop to ``plan`` returning (median and max over ``--runs``). The pipeline
(``pipeline``): a plan with the refinement at the largest sizes (``planner.more_waypoints``
included), run once to the end (its wall time, and the peak of memory its arrays took,
as tracemalloc sees numpy's allocations), then stopped at
``--fractions`` of that time, which lands in every stage: the optimiser, the
refinement, the more-waypoints step. Over DDS (``ros``, unless ``--no-ros``): a node at
the slowest iteration (GRKOA's mean partner force; snapshot and sequential order) pre-empted
by a second goal (time from publishing it to the first plan's ``preempted`` status) and
stopped by SIGINT mid-plan (time to the plan stopping, and to exit); then the executor
during a world's costly set-up: a change to the largest terrain set-up the budget allows
(a 499 x 499 box, 0.5-unit lattice, 2 hills: 2e6 cell-hill pairs for the curvature bound)
while ``~/get_parameters`` is called again and again; it prints when the change was
answered and how long each query waited meanwhile. An idle node (``idle``, over DDS too):
its share of a core over ``--idle-seconds`` at its defaults, and its exit after SIGINT.

The sizes are the corners of the budget, found by asking the node's own checks
(``requests.check_budget``, then the settings' validation): the largest number of samples
(or population) that is accepted with the other sizes fixed. BLAS runs on one thread, as
the budget assumes one core. A benchmark, not a test: the machine is shared.
"""

import argparse
from dataclasses import dataclass, replace
import os
import re
import signal
import sys
import threading
import time
import tracemalloc
from typing import Optional

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from grkoa_planner import plan, Scenario  # noqa: E402
from grkoa_planner.errors import PlanInputError  # noqa: E402
from grkoa_planner.resources import config_path  # noqa: E402
import numpy as np  # noqa: E402

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
MAX_SAMPLES = 10000


@dataclass(frozen=True)
class Size:
    """One corner: a size left None is the largest the budget accepts with the others."""

    algorithm: str
    mode: str = ''  # GRKOA's partner mode
    order: str = 'snapshot'  # KOA/GRKOA's update order
    population: Optional[int] = 1000
    waypoints: int = 33
    samples: Optional[int] = None
    more_waypoints: int = 0

    def values(self):
        """Return the node parameters of this size."""
        values = {
            'planner.algorithm': self.algorithm,
            'planner.population': self.population,
            'planner.waypoints': self.waypoints,
            'planner.samples': self.samples,
            'planner.more_waypoints': self.more_waypoints,
        }
        base = self.algorithm if self.algorithm in ('grkoa', 'koa') else None
        if self.mode:
            values['planner.grkoa.partner_mode'] = self.mode
        if base:
            values[f'planner.{base}.update_order'] = self.order
        return values

    def hyper(self):
        """Return the hyper-parameter overrides of plan()."""
        h = {'partner_mode': self.mode} if self.mode else {}
        if self.algorithm in ('grkoa', 'koa'):
            h['update_order'] = self.order
        return h or None

    def label(self):
        return (
            f'{self.algorithm} | {self.mode or "-"} | {self.order if self.hyper() else "-"}'
            f' | {self.population} | {self.waypoints} | {self.samples}'
            f' | {self.more_waypoints}'
        )


# N <= 1000 and N^2 x 3n <= 1e8 give n <= 33 at N = 1000; the memory budget then bounds the
# samples. samples x (n + 2) <= 1e6 gives n <= 96 at 10,000 samples; the memory budget
# then bounds the population.
OPTIMISER_SIZES = [
    Size('grkoa', 'single'),
    Size('grkoa', 'mean'),
    Size('koa'),
    Size('pso'),
    Size('woa'),
    Size('grkoa', 'single', population=None, waypoints=96, samples=MAX_SAMPLES),
    Size('grkoa', 'single', 'sequential'),
    Size('grkoa', 'mean', 'sequential'),
    Size('koa', '', 'sequential'),
]
# The refinement at its largest: the largest population mix, the most waypoints, and the
# most refined waypoints (planner.more_waypoints) on the most samples.
PIPELINE_SIZES = [
    Size('grkoa', 'single'),
    Size('grkoa', 'single', population=None, waypoints=96, samples=MAX_SAMPLES),
    Size('grkoa', 'single', population=30, waypoints=5, samples=None, more_waypoints=100),
]
NODE_SIZES = [Size('grkoa', 'mean'), Size('grkoa', 'mean', 'sequential')]


def accepted(size: Size) -> bool:
    """Whether the node accepts this size (its budget, then the planner's own checks)."""
    from grkoa_planner.ros import requests
    from grkoa_planner.ros.parameters import default_values, settings_from_parameters

    values = dict(default_values())
    values.update(size.values())
    try:
        requests.check_budget(values)
        settings_from_parameters(values)
    except PlanInputError:
        return False
    return True


def corner(size: Size) -> Size:
    """Fill the size left None with the largest accepted value (bisection)."""
    name = 'samples' if size.samples is None else 'population'
    if getattr(size, name) is not None:
        if not accepted(size):
            raise SystemExit(f'not accepted by the budget: {size}')
        return size
    lo, hi = 2, MAX_SAMPLES if name == 'samples' else 1000
    if not accepted(replace(size, **{name: lo})):
        raise SystemExit(f'not accepted by the budget at {name}={lo}: {size}')
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if accepted(replace(size, **{name: mid})):
            lo = mid
        else:
            hi = mid - 1
    return replace(size, **{name: lo})


def stopped_after(
    size: Size, delay: float, iterations: int = 10**7, from_first_sweep: bool = True
):
    """
    Run a plan and set its stop ``delay`` s in; return (stop -> return in s, or None).

    ``from_first_sweep``: count the delay from the first progress report (the initial
    population evaluated), so that the stop lands in a sweep however long the set-up took;
    else from the start of the plan.
    """
    stop, begin = threading.Event(), threading.Event()
    stamp = []

    def later():
        if from_first_sweep:
            begin.wait()
        if not stop.wait(delay):
            stamp.append(time.perf_counter())
            stop.set()

    t = threading.Thread(target=later)
    t.start()
    try:
        plan(
            FOREST,
            algorithm=size.algorithm,
            population=size.population,
            iterations=iterations,
            waypoints=size.waypoints,
            samples=size.samples,
            more_waypoints=size.more_waypoints,
            should_stop=stop.is_set,
            on_iteration=lambda k, best: begin.set(),
            hyper=size.hyper(),
            seed=0,
            stall_iterations=0,  # every iteration: a long plan, not one ended at its stall
        )
    finally:
        done = time.perf_counter()
        begin.set()
        stop.set()
        t.join()
    return done - stamp[0] if stamp else None


def pipeline_run(size: Size, fractions, iterations: int):
    """Return the plan's wall time unstopped, its peak of arrays (MB), the stop latencies."""
    tracemalloc.start()  # numpy reports its arrays to tracemalloc
    try:
        t0 = time.perf_counter()
        plan(
            FOREST,
            algorithm=size.algorithm,
            population=size.population,
            iterations=iterations,
            waypoints=size.waypoints,
            samples=size.samples,
            more_waypoints=size.more_waypoints,
            hyper=size.hyper(),
            seed=0,
            stall_iterations=0,  # every iteration: a long plan, not one ended at its stall
        )
        total = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()
    latencies = []
    for f in fractions:
        lat = stopped_after(size, f * total, iterations=iterations, from_first_sweep=False)
        if lat is not None:
            latencies.append(lat)
    return total, peak, latencies


def over_dds(runs, size):
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import NodeProcess

    pre, sig, stopped = [], [], []
    args = [a for k, v in size.values().items() for a in ('-p', f'{k}:={v}')]
    # All of the iterations: the global search's stall end off (planner.stall_iterations).
    args += ['-p', 'planner.iterations:=10000000', '-p', 'planner.stall_iterations:=0']
    for _ in range(runs):
        with NodeProcess(args) as proc:
            c = PlannerClient(int(os.environ['ROS_DOMAIN_ID']))
            try:
                assert c.wait_for_planner(), proc.log()
                since = c.mark()
                c.publish_goal((94.0, 89.0, 150.0))
                assert c.wait_status(lambda s: s['state'] == 'planning', since, 30.0)
                time.sleep(1.0)
                t0 = time.time()
                c.publish_goal((92.0, 88.0, 150.0))
                s = c.wait_status(lambda s: s['state'] == 'preempted', since, 60.0)
                pre.append(s['received'] - t0)
                time.sleep(1.0)
                t0, wall = time.monotonic(), time.time()
                proc.signal(signal.SIGINT)
                proc.wait(60.0)
                sig.append(time.monotonic() - t0)
                # The worker's last line, 'request N abandoned', carries its ROS time stamp.
                stamps = re.findall(r'\[(\d+\.\d+)\] \[[^]]*\]: request \d+ abandoned', proc.log())
                if stamps:
                    stopped.append(float(stamps[-1]) - wall)
            finally:
                c.close()
    return pre, sig, stopped


def _cpu_seconds(pid: int) -> float:
    """Return the user + system CPU time of process ``pid`` so far (Linux /proc)."""
    with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
        fields = fh.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def idle(runs, seconds):
    """
    Per run: (CPU share of an idle node over ``seconds``, SIGINT -> exit in s).

    The node at its defaults, ready and without goals: its executor waits, and only the
    periodic repeats (/diagnostics) and DDS's own traffic wake it.
    """
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import NodeProcess

    shares, exits = [], []
    for _ in range(runs):
        with NodeProcess([]) as proc:
            c = PlannerClient(int(os.environ['ROS_DOMAIN_ID']))
            try:
                assert c.wait_for_planner(), proc.log()
            finally:
                c.close()
            time.sleep(1.0)  # the start-up's last work done
            cpu, t = _cpu_seconds(proc.pid), time.monotonic()
            time.sleep(seconds)
            shares.append((_cpu_seconds(proc.pid) - cpu) / (time.monotonic() - t))
            t0 = time.monotonic()
            proc.signal(signal.SIGINT)
            proc.wait(60.0)
            exits.append(time.monotonic() - t0)
    return shares, exits


def forest_world():
    """Parameters that put the complex forest back (a small set-up): all its arrays."""
    from rclpy.parameter import Parameter

    return [
        Parameter(name, Parameter.Type.DOUBLE_ARRAY, value)
        for name, value in FOREST.to_parameters().items()
        if isinstance(value, list)
    ]


def big_world(height):
    """Parameters of a terrain at the set-up budget's corner (curvature work 2e6)."""
    from rclpy.parameter import Parameter

    arr = Parameter.Type.DOUBLE_ARRAY
    return [
        Parameter('bounds.min', arr, [0.0, 0.0, 0.0]),
        Parameter('bounds.max', arr, [499.0, 499.0, 250.0]),
        Parameter('terrain.hills.x', arr, [100.0, 400.0]),
        Parameter('terrain.hills.y', arr, [400.0, 100.0]),
        Parameter('terrain.hills.height', arr, [float(height), 40.0]),
        Parameter('terrain.hills.spread_x', arr, [30.0, 30.0]),
        Parameter('terrain.hills.spread_y', arr, [30.0, 30.0]),
        Parameter('threats.x', arr, []),
        Parameter('threats.y', arr, []),
        Parameter('threats.radius', arr, []),
        Parameter('start', arr, [250.0, 20.0, 150.0]),
        Parameter('goal', arr, [250.0, 479.0, 150.0]),
    ]


def set_up_while_serving(runs):
    """
    Per run: (change answered after s, [waits in s of the queries sent before that]).

    Each run plans a goal in the complex forest (so that a latched path must be re-checked
    in the new world), then changes to a new terrain at the set-up budget and calls
    ``~/get_parameters`` until the change is answered.
    """
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import NodeProcess
    from rcl_interfaces.srv import SetParametersAtomically

    out = []
    with NodeProcess([]) as proc:
        c = PlannerClient(int(os.environ['ROS_DOMAIN_ID']))
        try:
            assert c.wait_for_planner(), proc.log()
            for k in range(runs):
                # A latched path first, in the forest: the change must re-check it.
                assert c.set_parameters(*forest_world(), atomic=True).successful
                since = c.mark()
                c.publish_goal((94.0, 89.0, 150.0))
                assert c.wait_status(lambda s: s['state'] == 'succeeded', since, 60.0)
                request = SetParametersAtomically.Request(
                    parameters=[p.to_parameter_msg() for p in big_world(50.0 + k)]
                )
                t0 = time.perf_counter()
                future = c.set_atomic_client.call_async(request)
                waits = []
                while not future.done():  # every query sent before the answer came
                    t = time.perf_counter()
                    c.get_parameters('planner.seed')
                    waits.append(time.perf_counter() - t)
                answered = time.perf_counter() - t0
                assert future.result().result.successful, future.result().result.reason
                out.append((answered, waits))
        finally:
            c.close()
    return out


def _fmt(values):
    v = np.asarray(values) * 1e3
    if not v.size:
        return 'no stop landed (n=0)'
    return f'median {np.median(v):.0f} ms, max {v.max():.0f} ms (n={v.size})'


HEADER = (
    '| algorithm | partner mode | update order | population | waypoints | samples '
    '| more waypoints |'
)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--delay', type=float, default=1.0)
    parser.add_argument(
        '--fractions',
        type=float,
        nargs='+',
        default=[0.1, 0.3, 0.5, 0.7, 0.9],
        help='pipeline: stop at these fractions of the unstopped plan time',
    )
    parser.add_argument(
        '--iterations',
        type=int,
        default=2,
        help='pipeline: optimiser iterations before the refinement',
    )
    parser.add_argument(
        '--only',
        nargs='+',
        choices=('optimiser', 'pipeline', 'ros', 'idle'),
        default=('optimiser', 'pipeline', 'ros', 'idle'),
    )
    parser.add_argument('--no-ros', action='store_true')
    parser.add_argument(
        '--idle-seconds', type=float, default=10.0, help='idle: how long an idle node is watched'
    )
    args = parser.parse_args(argv)
    parts = set(args.only) - ({'ros', 'idle'} if args.no_ros else set())
    print(
        f'machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start; '
        f'OPENBLAS_NUM_THREADS={os.environ["OPENBLAS_NUM_THREADS"]}',
        flush=True,
    )
    if 'optimiser' in parts:
        print(f'\n{HEADER} stop -> plan() returns |')
        print('|' + ' --- |' * 8)
        for size in map(corner, OPTIMISER_SIZES):
            values = [stopped_after(size, args.delay) for _ in range(args.runs)]
            print(f'| {size.label()} | {_fmt(values)} |', flush=True)
    if 'pipeline' in parts:
        print(
            f'\npipeline (refine, corridor seeding), {args.iterations} iterations, stopped '
            f'at {", ".join(f"{f:g}" for f in args.fractions)} of its time:\n'
        )
        print(f'{HEADER} plan unstopped | peak of arrays | stop -> plan() returns |')
        print('|' + ' --- |' * 10)
        for size in map(corner, PIPELINE_SIZES):
            total, peak, lat = pipeline_run(size, args.fractions, args.iterations)
            print(f'| {size.label()} | {total:.1f} s | {peak:.0f} MB | {_fmt(lat)} |', flush=True)
    if parts & {'ros', 'idle'}:
        from grkoa_planner.ros.launching import pick_domain_id

        os.environ.setdefault('ROS_DOMAIN_ID', str(pick_domain_id([])))
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if 'idle' in parts:
        shares, exits = idle(args.runs, args.idle_seconds)
        print(
            f'\nnode idle at its defaults: CPU {100 * np.median(shares):.1f} % of a core '
            f'(median over {len(shares)} runs of {args.idle_seconds:g} s, max '
            f'{100 * max(shares):.1f} %); SIGINT -> process exit: {_fmt(exits)}',
            flush=True,
        )
    if 'ros' in parts:
        for size in map(corner, NODE_SIZES):
            pre, sig, stopped = over_dds(args.runs, size)
            at = (
                f'{size.algorithm} ({size.mode}, {size.order}) N={size.population} '
                f'n={size.waypoints} M={size.samples}'
            )
            print(f'\nnode at {at}: new goal -> preempted status: {_fmt(pre)}')
            print(f'node at {at}: SIGINT mid-plan -> plan stopped: {_fmt(stopped)}')
            print(f'node at {at}: SIGINT mid-plan -> process exit: {_fmt(sig)}', flush=True)
        runs = set_up_while_serving(args.runs)
        waits = [w for _, w in runs for w in w]
        print(
            f'node: a new terrain at the set-up budget -> change answered: '
            f'{_fmt([a for a, _ in runs])}'
        )
        print(f'node: ~/get_parameters sent during that set-up, answered after: {_fmt(waits)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
