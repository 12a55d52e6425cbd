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
The cost's terrain check points at fine spacings past a narrow hill: time and memory.

    bash run.sh python -m benchmarks.check_points [--population 300] [--spacing 0.005 0.001]

The simple forest's box with one hill of spread 0.05 (every segment near it is split into
pieces of at most ``cost.check_spacing``); per spacing, in a fresh process, one plan of
one iteration in the paper's mode: its wall time and the process's peak RSS, or the
refusal (the error's field, code and message). A benchmark, not a test.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')


def narrow_hill():
    """Return the simple forest's box with one narrow hill at its centre."""
    from grkoa_planner import Scenario
    from grkoa_planner.resources import config_path

    values = Scenario.from_yaml(config_path('simple_forest.yaml')).to_parameters()
    values.update(
        {
            'terrain.hills.x': [50.0],
            'terrain.hills.y': [50.0],
            'terrain.hills.height': [60.0],
            'terrain.hills.spread_x': [0.05],
            'terrain.hills.spread_y': [0.05],
        }
    )
    return Scenario.from_dict(values)


def one(spacing: float, population: int) -> dict:
    """Plan once in this process; return what happened."""
    from grkoa_planner import PAPER_MODE, plan

    t0 = time.perf_counter()
    try:
        plan(
            narrow_hill(),
            population=population,
            iterations=1,
            seed=0,
            cost_options={'check_spacing': spacing},
            **PAPER_MODE,
        )
        out = {'planned': True}
    except MemoryError as exc:
        out = {'planned': False, 'error': f'MemoryError: {exc}'}
    except ValueError as exc:
        out = {
            'planned': False,
            'error': str(exc),
            'field': getattr(exc, 'field', ''),
            'code': getattr(exc, 'code', ''),
        }
    out['seconds'] = time.perf_counter() - t0
    out['peak_rss_mb'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--population', type=int, default=300)
    parser.add_argument('--spacing', type=float, nargs='+', default=[0.005, 0.001])
    parser.add_argument('--one', type=float, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.one is not None:
        print(json.dumps(one(args.one, args.population)))
        return 0
    print(
        f'population {args.population}, one hill of spread 0.05, 1 iteration; '
        f'load average {os.getloadavg()[0]:.1f}'
    )
    for spacing in args.spacing:
        proc = subprocess.run(
            [
                sys.executable,
                '-m',
                'benchmarks.check_points',
                '--one',
                repr(spacing),
                '--population',
                str(args.population),
            ],
            capture_output=True,
            text=True,
        )
        try:
            r = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, ValueError):
            print(f'spacing {spacing:g}: the run failed: {proc.stderr[-500:]}')
            continue
        what = 'planned' if r['planned'] else f'refused or failed: {r["error"][:160]}'
        print(
            f'spacing {spacing:g}: {what}; {r["seconds"]:.1f} s, peak RSS '
            f'{r["peak_rss_mb"]:.0f} MB',
            flush=True,
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
