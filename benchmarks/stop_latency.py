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

    bash run.sh python benchmarks/stop_latency.py [--runs 5] [--no-ros]

In-process: ``plan(should_stop=...)`` with the stop set after ``--delay`` s, per algorithm
and size; prints the time from the stop to ``plan`` returning (median and max over
``--runs``). Over DDS (unless ``--no-ros``): a node at the largest budget pre-empted by a
second goal (time from publishing it to the first plan's ``preempted`` status) and stopped
by SIGINT mid-plan (time to the plan stopping, and to exit). Then the executor during a
world's costly set-up: a change to the largest terrain set-up the budget allows (a
499 x 499 box, 0.5-unit lattice, 2 hills: 2e6 cell-hill pairs for the curvature bound)
while ``~/get_parameters`` is called again and again; it prints when the change was
answered and how long each query waited meanwhile. A benchmark, not a test: the machine
is shared.
"""

import argparse
import os
import re
import signal
import sys
import threading
import time

_root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[0:0] = [_root, os.path.join(_root, 'test')]

from grkoa_planner import plan, Scenario  # noqa: E402
from grkoa_planner.resources import config_path  # noqa: E402
import numpy as np  # noqa: E402

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))
# (algorithm, GRKOA partner mode, population, waypoints, samples): the corners of what the
# node accepts. N <= 1000 and N^2 x 3n <= 1e8 give n <= 33 at N = 1000; the 1 GiB memory
# budget (1000 paths of M samples) gives M <= 3000 there; samples x (n + 2) <= 1e6 gives
# n <= 96 at M = 10000. check_sizes() refuses to run if one of them is not accepted.
SIZES = [('grkoa', 'single', 1000, 33, 3000), ('grkoa', 'mean', 1000, 33, 3000),
         ('koa', '', 1000, 33, 3000), ('pso', '', 1000, 33, 3000),
         ('woa', '', 1000, 33, 3000), ('grkoa', 'single', 300, 96, 10000)]
NODE_SIZE = SIZES[1]       # the slowest iteration: a node at it is signalled over DDS


def _values(algo, mode, population, waypoints, samples):
    values = {'planner.algorithm': algo, 'planner.population': population,
              'planner.waypoints': waypoints, 'planner.samples': samples}
    if mode:
        values['planner.grkoa.partner_mode'] = mode
    return values


def check_sizes():
    """Validate every size as the node does (its budget, then the planner's own checks)."""
    from grkoa_planner.ros import requests
    from grkoa_planner.ros.parameters import default_values, settings_from_parameters
    for size in SIZES:
        values = dict(default_values())
        values.update(_values(*size))
        requests.check_budget(values)            # raises PlanInputError when refused
        settings_from_parameters(values)


def in_process(algo, mode, population, waypoints, samples, delay):
    stop = threading.Event()
    stamp = []

    def later():
        time.sleep(delay)
        stamp.append(time.perf_counter())
        stop.set()
    t = threading.Thread(target=later)
    t.start()
    plan(FOREST, algorithm=algo, population=population, iterations=10 ** 7,
         waypoints=waypoints, samples=samples, should_stop=stop.is_set,
         hyper={'partner_mode': mode} if mode else None)
    done = time.perf_counter()
    t.join()
    return done - stamp[0]


def over_dds(runs):
    from grkoa_planner.ros.launching import pick_domain_id
    os.environ['ROS_DOMAIN_ID'] = str(pick_domain_id([]))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import NodeProcess
    pre, sig, stopped = [], [], []
    args = [a for k, v in _values(*NODE_SIZE).items() for a in ('-p', f'{k}:={v}')]
    args += ['-p', 'planner.iterations:=10000000']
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
                s = c.wait_status(lambda s: s['state'] == 'preempted', since, 30.0)
                pre.append(s['received'] - t0)
                time.sleep(1.0)
                t0, wall = time.monotonic(), time.time()
                proc.signal(signal.SIGINT)
                proc.wait(30.0)
                sig.append(time.monotonic() - t0)
                # The worker's last line, 'request N abandoned', carries its ROS time stamp.
                stamps = re.findall(r'\[(\d+\.\d+)\] \[[^]]*\]: request \d+ abandoned',
                                    proc.log())
                if stamps:
                    stopped.append(float(stamps[-1]) - wall)
            finally:
                c.close()
    return pre, sig, stopped


def forest_world():
    """Parameters that put the complex forest back (a small set-up): all its arrays."""
    from rclpy.parameter import Parameter
    return [Parameter(name, Parameter.Type.DOUBLE_ARRAY, value)
            for name, value in FOREST.to_parameters().items() if isinstance(value, list)]


def big_world(height):
    """Parameters of a terrain at the set-up budget's corner (curvature work 2e6)."""
    from rclpy.parameter import Parameter
    arr = Parameter.Type.DOUBLE_ARRAY
    return [Parameter('bounds.min', arr, [0.0, 0.0, 0.0]),
            Parameter('bounds.max', arr, [499.0, 499.0, 250.0]),
            Parameter('terrain.hills.x', arr, [100.0, 400.0]),
            Parameter('terrain.hills.y', arr, [400.0, 100.0]),
            Parameter('terrain.hills.height', arr, [float(height), 40.0]),
            Parameter('terrain.hills.spread_x', arr, [30.0, 30.0]),
            Parameter('terrain.hills.spread_y', arr, [30.0, 30.0]),
            Parameter('threats.x', arr, []), Parameter('threats.y', arr, []),
            Parameter('threats.radius', arr, []),
            Parameter('start', arr, [250.0, 20.0, 150.0]),
            Parameter('goal', arr, [250.0, 479.0, 150.0])]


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
                    parameters=[p.to_parameter_msg() for p in big_world(50.0 + k)])
                t0 = time.perf_counter()
                future = c.set_atomic_client.call_async(request)
                waits = []
                while not future.done():      # every query sent before the answer came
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
    return f'median {np.median(v):.0f} ms, max {v.max():.0f} ms (n={v.size})'


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--delay', type=float, default=1.0)
    parser.add_argument('--no-ros', action='store_true')
    args = parser.parse_args(argv)
    check_sizes()
    print('| algorithm | partner mode | population | waypoints | samples '
          '| stop -> plan() returns |')
    print('| --- | --- | --- | --- | --- | --- |')
    for size in SIZES:
        values = [in_process(*size, args.delay) for _ in range(args.runs)]
        print(f'| {" | ".join(map(str, size))} | {_fmt(values)} |', flush=True)
    if not args.no_ros:
        pre, sig, stopped = over_dds(args.runs)
        at = '{} ({}) N={} n={} M={}'.format(*NODE_SIZE)
        print(f'\nnode at {at}: new goal -> preempted status: {_fmt(pre)}')
        print(f'node at {at}: SIGINT mid-plan -> plan stopped: {_fmt(stopped)}')
        print(f'node at {at}: SIGINT mid-plan -> process exit: {_fmt(sig)}')
        runs = set_up_while_serving(args.runs)
        waits = [w for _, w in runs for w in w]
        print(f'node: a new terrain at the set-up budget -> change answered: '
              f'{_fmt([a for a, _ in runs])}')
        print(f'node: ~/get_parameters sent during that set-up, answered after: {_fmt(waits)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
