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
Every resource limit, in one table: its name, value, unit and what it bounds.

Each limit keeps a piece of work, memory or text within what a plan, a parameter change
or a log line can afford. The library's limits hold for every caller (``plan()``, the
CLI, the experiment); the node's are stricter, because it must answer every request and
parameter change within a second: each limit keeps one piece of work that cannot be
interrupted (an optimiser's population step, the spline basis, the terrain curvature
bound) within ~0.1-0.5 s and ~100 MB on one core, so pre-emption and SIGINT stay prompt
(docs/RELIABILITY.md shows the figures). Where a limit is used:

- the library: ``settings.check_resources`` (MEMORY_BUDGET, CHECK_WORK, CHECK_POINTS),
  ``scenario`` (MAX_COORDINATE, MIN_SPREAD, MAX_HILLS, MAX_THREATS, MAX_CONFIG_BYTES),
  ``world.raster`` (MAX_CELLS), ``world.hills`` (CURVATURE_WORK);
- the node: ``ros/requests.check_budget`` (the NODE_* limits, MAX_COORDINATE, MIN_SPREAD,
  CURVATURE_WORK), ``ros/parameters`` (``PARAMETER_CAPS``: the declared ranges),
  ``ros/lifetime`` (PARAMS_FILE_LIMIT, PARAMS_ITEMS_LIMIT) and ``ros/requests.clip``
  (ECHO_LIMIT, TEXT_LIMIT).

Standard library only: the node's process reads the params-file limits before numpy is
imported (``ros/lifetime.py``). ``python -m grkoa_planner.limits`` prints the table.
"""

from dataclasses import dataclass
from typing import Dict, Union

Number = Union[int, float]


@dataclass(frozen=True)
class Limit:
    """One limit: ``value`` in ``unit``; ``bounds`` says what; ``parameter``, what it caps."""

    name: str
    value: Number
    unit: str
    bounds: str
    node: bool = False  # the node's own budget (stricter than the library's)
    parameter: str = ''  # the ROS parameter whose declared range it caps, if any


TABLE: Dict[str, Limit] = {}


def _limit(
    name: str, value: Number, unit: str, bounds: str, node: bool = False, parameter: str = ''
) -> Number:
    TABLE[name] = Limit(name, value, unit, bounds, node, parameter)
    return value


# ---- the library ------------------------------------------------------------------------
MEMORY_BUDGET = _limit(
    'MEMORY_BUDGET',
    1 << 30,
    'bytes',
    "one plan's large arrays, estimated before any work (settings.plan_memory)",
)
CHECK_WORK = _limit(
    'CHECK_WORK',
    2e7,
    'terrain terms',
    "one path's terrain check points x (hills + 40): the smallest piece of an evaluation "
    'that a stop cannot interrupt, about 0.1 s of one core',
)
CHECK_POINTS = _limit(
    'CHECK_POINTS',
    1 << 18,
    'points',
    "the cost's terrain check points sent to one terrain_deficits call (a group of rows)",
)
MAX_COORDINATE = _limit(
    'MAX_COORDINATE',
    1e6,
    'frame units',
    'any coordinate, size, height or radius of the world (a 1e300 bound is a typo, not a '
    'map; squares of world coordinates must stay finite)',
)
MIN_SPREAD = _limit(
    'MIN_SPREAD',
    0.01,
    'frame units',
    "a hill's spread (a narrower hill is a needle whose curvature bound, h / spread^2, is "
    'meaningless)',
)
MAX_HILLS = _limit('MAX_HILLS', 10_000, 'hills', 'the hills of a world')
MAX_THREATS = _limit('MAX_THREATS', 10_000, 'threats', 'the threats of a world')
MAX_CONFIG_BYTES = _limit(
    'MAX_CONFIG_BYTES',
    1 << 20,
    'bytes',
    'a parameters file read by Scenario.from_yaml, refused before it is parsed',
)
MAX_CELLS = _limit(
    'MAX_CELLS',
    25_000_000,
    'cells',
    'an elevation raster, refused before it is read (a 5 km square at 1 m, 200 MB as float64)',
)
CURVATURE_WORK = _limit(
    'CURVATURE_WORK',
    1 << 21,
    'cell-hill pairs',
    "the terrain curvature bound's lattice, some 0.3 s of one core (world/hills.py widens "
    'it until it fits: the work charged is the work done)',
)

# ---- the node's budget ------------------------------------------------------------------
NODE_POPULATION = _limit(
    'NODE_POPULATION',
    1000,
    'planets',
    'planner.population (GRKOA/KOA build N x N arrays every iteration)',
    node=True,
    parameter='planner.population',
)
NODE_WAYPOINTS = _limit(
    'NODE_WAYPOINTS',
    100,
    'waypoints',
    'planner.waypoints',
    node=True,
    parameter='planner.waypoints',
)
NODE_SAMPLES = _limit(
    'NODE_SAMPLES', 10000, 'samples', 'planner.samples', node=True, parameter='planner.samples'
)
NODE_PAIR_WORK = _limit(
    'NODE_PAIR_WORK',
    1e8,
    'pair terms',
    'N^2 x 3n: the pairwise distances of one GRKOA/KOA iteration',
    node=True,
)
NODE_BASIS = _limit(
    'NODE_BASIS',
    1e6,
    'entries',
    'samples x (waypoints + 2): the spline basis (and x (more_waypoints + 2) with the refinement)',
    node=True,
)
NODE_HILLS = _limit('NODE_HILLS', 1000, 'hills', 'the hills of the world', node=True)
NODE_THREATS = _limit('NODE_THREATS', 1000, 'threats', 'the threats of the world', node=True)
NODE_ROW_WORK = _limit(
    'NODE_ROW_WORK', 2e6, 'terms', "samples x (hills + threats): one path's cost", node=True
)
NODE_EXTENT = _limit('NODE_EXTENT', 1e5, 'frame units', 'each side of the box', node=True)
PARAMS_FILE_LIMIT = _limit(
    'PARAMS_FILE_LIMIT',
    512 * 1024,
    'bytes',
    "a --params-file, refused before rcl reads it (rcl's parse cannot be interrupted)",
    node=True,
)
PARAMS_ITEMS_LIMIT = _limit(
    'PARAMS_ITEMS_LIMIT',
    20000,
    'list items',
    'the list items of a --params-file, counted by a linear scan before rcl reads it: '
    "rcl's parse time grows with the square of a list's length",
    node=True,
)
ECHO_LIMIT = _limit(
    'ECHO_LIMIT',
    64,
    'characters',
    "a string from outside (a frame_id, a parameter's text) echoed into the log, "
    '~/status and /diagnostics',
    node=True,
)
TEXT_LIMIT = _limit(
    'TEXT_LIMIT', 2000, 'characters', 'one log line or one ~/status value', node=True
)

# The declared upper bound of a ROS parameter, where the node's budget is the tighter one.
PARAMETER_CAPS: Dict[str, Number] = {
    lim.parameter: lim.value for lim in TABLE.values() if lim.parameter
}


def show(value: Number) -> str:
    """Write a limit for people: ``1000``, ``0.01``, ``1e6``, ``2.5e7``."""
    if isinstance(value, int):
        return str(value)
    return f'{value:g}'.replace('e+0', 'e').replace('e+', 'e')


def table_text() -> str:
    """Return the table as Markdown: name, value, unit, what it bounds, whose."""
    rows = ['| limit | value | unit | bounds | whose |', '|---|---|---|---|---|']
    for lim in TABLE.values():
        rows.append(
            f'| `{lim.name}` | {show(lim.value)} | {lim.unit} | {lim.bounds} | '
            f'{"node" if lim.node else "library"} |'
        )
    return '\n'.join(rows)


if __name__ == '__main__':
    print(table_text())
