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
Params files: how long the real node takes to its first log line, by the file's size.

Each file is the complex forest plus one long array (``--shape array``: one key of N
doubles of one decimal, ``12.3``) or a world of N hills and N threats written with full
double precision, as ``ros2 param dump`` writes them (``--shape world``). The node is started with
``--params-file``; the time from the start to its first log line ('ready', a WARN or
a FATAL) is printed with the file's size. rcl parses the file inside ``rclpy.init``,
which no signal interrupts, so this time is also how long a Ctrl-C may wait. The
node's own start-up (no file beyond the forest) is the first row.

    .venv/bin/python -m benchmarks.params_parse [--sizes 0,20000,40000,80000]
        [--shape array|world]
"""

import argparse
import os
import sys
import tempfile
import time

from grkoa_planner.resources import config_path
from grkoa_planner.ros.launching import NodeProcess, use_private_domain, wait_until
import numpy as np
import yaml


def _params(n: int, shape: str) -> dict:
    with open(config_path('complex_forest.yaml'), encoding='utf-8') as fh:
        params = next(iter(yaml.safe_load(fh).values()))['ros__parameters']
    rng = np.random.default_rng(0)
    if shape == 'array':
        if n:
            params['padding'] = [round(float(v), 1) for v in rng.uniform(0, 100, n)]
        return params
    if n:
        for name, (lo, hi) in {
            'terrain.hills.x': (0, 100),
            'terrain.hills.y': (0, 100),
            'terrain.hills.height': (1, 150),
            'terrain.hills.spread_x': (2, 10),
            'terrain.hills.spread_y': (2, 10),
        }.items():
            params[name] = [float(v) for v in rng.uniform(lo, hi, n)]
        for name, (lo, hi) in {
            'threats.x': (0, 100),
            'threats.y': (0, 100),
            'threats.radius': (0.5, 1.0),
        }.items():
            params[name] = [float(v) for v in rng.uniform(lo, hi, n)]
    return params


def measure(n: int, shape: str, timeout: float) -> tuple:
    """Return (file bytes, seconds to the first log line or None, exit code or None)."""
    fh = tempfile.NamedTemporaryFile('w', suffix='.yaml', delete=False)
    with fh:
        yaml.safe_dump(
            {'/**': {'ros__parameters': _params(n, shape)}},
            fh,
            default_flow_style=None,
            width=1 << 30,
        )
    size = os.path.getsize(fh.name)
    try:
        t0 = time.monotonic()
        with NodeProcess(['-r', '__ns:=/params_parse', '--params-file', fh.name]) as proc:
            seen = wait_until(lambda: '[' in proc.log() or not proc.alive(), timeout, 0.01)
            seconds = time.monotonic() - t0 if seen else None
            code = proc.wait(2.0)  # a refusal exits at once; a started node runs on
        return size, seconds, code
    finally:
        os.unlink(fh.name)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument(
        '--sizes',
        default='0,20000,40000,80000',
        type=lambda t: [int(v) for v in t.split(',')],
        help='N: doubles in the array, or hills and threats in the world',
    )
    parser.add_argument('--shape', default='array', choices=('array', 'world'))
    parser.add_argument('--timeout', type=float, default=120.0)
    args = parser.parse_args(argv)
    use_private_domain(reuse_ambient=True)
    print(f'{"N":>7} {"bytes":>9} {"first line (s)":>15} {"exit":>5}')
    for n in args.sizes:
        size, seconds, code = measure(n, args.shape, args.timeout)
        shown = f'{seconds:.2f}' if seconds is not None else f'>{args.timeout:g}'
        print(f'{n:>7} {size:>9} {shown:>15} {str(code):>5}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
