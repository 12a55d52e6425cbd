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
Pool the paired tests of several grkoa-experiment runs into one Holm family.

``python -m grkoa_planner.apps.experiment.pool DIR [DIR ...]`` reads each ``DIR/tests.json``
(and the settings in its forests' ``summary.json``), drops the tests that two runs share
(the same forest, scenario overrides, column definitions and metric: the same data), applies
Holm's correction once over the rest, and prints how many tests there are and every test
whose verdict at 5 % differs between its own run's family and the pooled one.
"""

import json
import os
import sys

from .report import holm


def _columns(folder: str, forest: str) -> dict:
    with open(os.path.join(folder, forest, 'summary.json'), encoding='utf-8') as fh:
        settings = json.load(fh)['settings']
    return settings.get('set', {}), settings.get('columns', {})


def pooled(folders):
    """Return the distinct tests of ``folders``, each with ``p_pooled`` added."""
    rows, seen = [], set()
    for folder in folders:
        with open(os.path.join(folder, 'tests.json'), encoding='utf-8') as fh:
            tests = json.load(fh)
        for t in tests:
            overrides, columns = _columns(folder, t['forest'])
            key = json.dumps(
                [
                    overrides,
                    t['forest'],
                    columns.get(t['a'], t['a']),
                    columns.get(t['b'], t['b']),
                    t['metric'],
                ],
                sort_keys=True,
            )
            if key not in seen:
                seen.add(key)
                rows.append({**t, 'run': os.path.basename(os.path.normpath(folder))})
    for row, p in zip(rows, holm([r['p'] for r in rows])):
        row['p_pooled'] = p
    return rows


def main(argv=None) -> int:
    """Print the pooled family's size and the tests whose verdict it changes."""
    folders = sys.argv[1:] if argv is None else argv
    if not folders:
        print('usage: python -m grkoa_planner.apps.experiment.pool DIR [DIR ...]', file=sys.stderr)
        return 2
    rows = pooled(folders)
    changed = [r for r in rows if (r['p_holm'] < 0.05) != (r['p_pooled'] < 0.05)]
    print(
        f'{len(rows)} distinct tests in {len(folders)} runs; {len(changed)} change their '
        'verdict at 5 % when Holm is applied over all of them:'
    )
    print('| run | forest | A | B | metric | p | p (Holm, own run) | p (Holm, pooled) |')
    print('|---|---|---|---|---|---:|---:|---:|')
    for r in changed:
        print(
            f'| {r["run"]} | {r["forest"]} | {r["a"]} | {r["b"]} | {r["metric"]} '
            f'| {r["p"]:.2g} | {r["p_holm"]:.2g} | {r["p_pooled"]:.2g} |'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
