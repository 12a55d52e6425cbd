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
Fingerprints of plans: whether a change moved any result, bit for bit.

    bash run.sh python -m benchmarks.fingerprints --json before.json
    ... change the code ...
    bash run.sh python -m benchmarks.fingerprints --compare before.json

The sha256 of ``plan()``'s path and history, for: the paper's mode (``refine=False,
seeding='random'``) with the four algorithms on both forests, seeds 0-2 (what
grkoa-experiment runs); KOA's and GRKOA's sequential update order (both partner modes,
the reference code's mu), each with and without a ``should_stop`` that never fires; and
the default pipeline, with and without it. ``--compare`` prints every key that differs
and exits 1 if one does.
"""

import argparse
import hashlib
import json
import sys

from grkoa_planner import PAPER_MODE, plan, Scenario
from grkoa_planner.resources import config_path

PAPER = PAPER_MODE
SEQUENTIAL = [
    ('grkoa', {'update_order': 'sequential'}),
    ('grkoa', {'update_order': 'sequential', 'partner_mode': 'mean'}),
    ('koa', {'update_order': 'sequential'}),
    ('koa', {'update_order': 'sequential', 'reference_mu_bug': True}),
]


def _digest(result) -> str:
    return hashlib.sha256(result.path.tobytes() + result.history.tobytes()).hexdigest()


def fingerprints():
    """Return key -> sha256 of path and history, for every plan of the module text."""
    out = {}
    never = {'should_stop': lambda: False}
    for forest in ('simple_forest.yaml', 'complex_forest.yaml'):
        sc = Scenario.from_yaml(config_path(forest))
        for algo in ('grkoa', 'koa', 'pso', 'woa'):
            for seed in (0, 1, 2):
                out[f'paper {forest} {algo} {seed}'] = _digest(
                    plan(sc, algorithm=algo, seed=seed, **PAPER)
                )
        for algo, hyper in SEQUENTIAL:
            for seed in (0, 1):
                name = f'{forest} {algo} {sorted(hyper.items())} {seed}'
                for label, extra in (('sequential', {}), ('sequential, polled', never)):
                    out[f'{label} {name}'] = _digest(
                        plan(
                            sc,
                            algorithm=algo,
                            seed=seed,
                            hyper=hyper,
                            population=20,
                            iterations=15,
                            **PAPER,
                            **extra,
                        )
                    )
        for seed in (0, 1):
            out[f'pipeline {forest} {seed}'] = _digest(plan(sc, seed=seed))
            out[f'pipeline, polled {forest} {seed}'] = _digest(plan(sc, seed=seed, **never))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--json', help='write the fingerprints to this file')
    parser.add_argument('--compare', help='compare with the fingerprints in this file')
    args = parser.parse_args(argv)
    now = fingerprints()
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(now, fh, indent=1, sort_keys=True)
    if args.compare:
        with open(args.compare, encoding='utf-8') as fh:
            then = json.load(fh)
        moved = sorted(k for k in set(now) | set(then) if now.get(k) != then.get(k))
        for key in moved:
            print(f'moved: {key}')
        print(f'{len(now)} plans, {len(moved)} moved')
        return 1 if moved else 0
    print(f'{len(now)} plans fingerprinted')
    return 0


if __name__ == '__main__':
    sys.exit(main())
