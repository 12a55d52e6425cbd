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
Command-line entry points: ``grkoa-plan`` and ``grkoa-experiment``.

Both read the planner settings from the same parameters file as the Scenario; a flag
overrides the file, the file overrides the defaults. Bad input, an unusable output path or
a refused file gives one line on stderr naming the file or field, and exit status 2.
"""

import argparse
import json
import sys

import numpy as np

from ..resources import check_output_file, config_path
from ..settings import SEEDINGS

PRECEDENCE = (
    'Settings: a flag given here overrides the same planner.* or cost.* key of the '
    '--config file, which overrides the built-in default (see the README). Every '
    'planner.* and cost.* key of the file applies, exactly as it does in the node.'
)


def _plan_parser():
    p = argparse.ArgumentParser(
        prog='grkoa-plan',
        description='Plan one smoothed 3-D UAV path over a forest scenario.',
        epilog=PRECEDENCE,
    )
    p.add_argument(
        '--config',
        default='complex_forest.yaml',
        help='ROS parameters file of the scenario and the planner settings '
        '(default: the bundled complex forest)',
    )
    p.add_argument(
        '--start',
        nargs=3,
        type=float,
        metavar=('X', 'Y', 'Z'),
        help="start (default: the file's start)",
    )
    p.add_argument(
        '--goal',
        nargs=3,
        type=float,
        metavar=('X', 'Y', 'Z'),
        help="goal (default: the file's goal)",
    )
    p.add_argument(
        '--algorithm',
        default=None,
        help='grkoa | koa | pso | woa, or an ablation variant '
        '(default: planner.algorithm of the file, else grkoa)',
    )
    p.add_argument(
        '--seed',
        type=int,
        default=None,
        help='random seed; -1 for a fresh one (default: planner.seed of the file, else 0)',
    )
    p.add_argument(
        '--population',
        type=int,
        default=None,
        help='population N (default: planner.population of the file, else 30)',
    )
    p.add_argument(
        '--iterations',
        type=int,
        default=None,
        help='iterations K (default: planner.iterations of the file, else 50)',
    )
    p.add_argument(
        '--no-refine',
        dest='refine',
        action='store_const',
        const=False,
        default=None,
        help='skip the gradient refinement of the best paths (with --seeding '
        "random: the paper's algorithm alone; default: planner.refine of the "
        'file, else refine)',
    )
    p.add_argument(
        '--seeding',
        choices=SEEDINGS,
        default=None,
        help='initial population: partly from free-space corridors, or all '
        'uniform as in the paper (default: planner.seeding of the file, else '
        'corridors)',
    )
    p.add_argument('--json', action='store_true', help='print the result as one JSON object')
    p.add_argument('--plot', metavar='OUT.png', help='write a PNG of the path over the terrain')
    return p


def plan_main(argv=None):
    """Entry point of ``grkoa-plan``."""
    from ..planning.planner import plan
    from ..world.scenario import Scenario

    args = _plan_parser().parse_args(argv)
    try:
        if args.plot:
            check_output_file(args.plot, '--plot')
        scenario = Scenario.from_yaml(config_path(args.config))
        names = ('algorithm', 'seed', 'population', 'iterations', 'refine', 'seeding')
        given = {k: getattr(args, k) for k in names if getattr(args, k) is not None}
        result = plan(scenario, start=args.start, goal=args.goal, **given)
    except ValueError as exc:
        print(f'grkoa-plan: error: {exc}', file=sys.stderr)
        return 2
    if args.plot:
        from .plotting import plot_paths

        try:
            plot_paths(
                scenario,
                {f'{result.algorithm} (length {result.length:.2f})': result.path},
                args.plot,
                title=f'{args.config}: feasible={result.feasible}',
            )
        except OSError as exc:
            print(
                f'grkoa-plan: error: --plot {args.plot!r}: {exc.strerror or exc}', file=sys.stderr
            )
            return 2
    if args.json:
        print(json.dumps(result_to_dict(result)))
    else:
        print(f'algorithm   {result.algorithm} (seed {result.seed})')
        print(f'length      {result.length:.3f}')
        print(f'cost        {result.cost:.3f}')
        print(
            f'feasible    {result.feasible}'
            + (f'  ({result.reason})' if not result.feasible else '')
        )
        print(
            f'evaluations {result.evaluations}'
            + (
                f' (+ {result.refine_evaluations} in the refinement)'
                if result.refine_evaluations
                else ''
            )
        )
        print(
            f'seeding     {result.seeding}'
            + (f' ({result.corridors} corridors)' if result.corridors else '')
            + ('; refined' if result.refined else '')
        )
        if result.notes:
            print(f'notes       {result.notes}')
        print(f'seconds     {result.seconds:.4f}')
        rows = '; '.join(' '.join(f'{v:.2f}' for v in w) for w in result.waypoints)
        print(f'waypoints   {rows}')
        if args.plot:
            print(f'plot        {args.plot}')
    return 0


def result_to_dict(result):
    """Return a JSON-ready dict of a PlanResult."""
    return {
        'algorithm': result.algorithm,
        'seed': result.seed,
        'length': result.length,
        'cost': result.cost,
        'feasible': result.feasible,
        'reason': result.reason,
        'seconds': result.seconds,
        'evaluations': result.evaluations,
        'stopped': result.stopped,
        'seeding': result.seeding,
        'corridors': result.corridors,
        'refined': result.refined,
        'refine_evaluations': result.refine_evaluations,
        'notes': result.notes,
        'waypoints': np.asarray(result.waypoints).tolist(),
        'path': np.asarray(result.path).tolist(),
        'history': np.asarray(result.history).tolist(),
    }


def experiment_main(argv=None):
    """Entry point of ``grkoa-experiment`` (the paper's trials; see experiment.py)."""
    from .experiment import main

    return main(argv)


if __name__ == '__main__':  # pragma: no cover
    sys.exit(plan_main())
