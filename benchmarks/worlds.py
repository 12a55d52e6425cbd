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
A seeded population of forests that nobody tuned the planner to, and the named ones.

    bash run.sh python -m benchmarks.worlds [--per-family 15] [--seed 0] [--list]

Every world is a parameters mapping with the scenario's own names (``terrain.hills.*``,
``threats.*``, ``bounds.*``, ``uav.*``, ``start``, ``goal``), so it loads with
``Scenario.from_dict`` and with the stress suite's independent ``World``. A generated world
is a pure function of ``(family, index, seed)``: its generator draws from
``numpy.random.default_rng([family code, index, seed])`` only. Families:

- ``ridge``: a ridge across the start-goal line with one pass, the pass at a random place
  along the ridge and at 15-75 % of the ridge's height; start and goal low on either side.
- ``valley``: a bending channel between tall hills; start and goal low inside it.
- ``threat_wall``: a wall of threat cylinders across the line with one to three gaps of
  varied width (some narrower than the UAV can use), over low hills.
- ``hill_cluster``: rows of tall hills at an angle to the line, the gaps between the rows
  running diagonally; start and goal low.
- ``low_start``: start and goal 1-6 units above the ground, each right behind a tall hill.
- ``threat_field``: a dense random field of threats over low hills.
- ``mixed_scale``: a box of 150 m to 2 km, random hills and threats scaled to it.

The named worlds are the hand-made forests: config/simple_forest.yaml, config/
complex_forest.yaml and benchmarks/forests/*.yaml, loaded from their files unchanged.
Run as a module, it builds every world, checks it (``Scenario.from_dict`` and
``Scenario.check_point`` on start and goal) and prints one line per family.
"""

import argparse
import glob
import math
import os
import sys
from typing import Callable, Dict, List

from grkoa_planner import Scenario
from grkoa_planner.world.scenario import flatten_parameters
import numpy as np
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FORESTS = os.path.join(ROOT, 'benchmarks', 'forests')
UAV = {'uav.diameter': 1.0, 'uav.safety_margin': 5.0, 'uav.clearance': 2.0}
PLANNER = {'planner.waypoints': 5, 'planner.samples': 100}


# ---- helpers ------------------------------------------------------------------------------
def _height(hills: np.ndarray, x, y) -> np.ndarray:
    """Terrain of hill rows (x, y, h, sx, sy) at (x, y): the scenario's formula."""
    x = np.asarray(x, dtype=float)[..., None]
    y = np.asarray(y, dtype=float)[..., None]
    H = np.asarray(hills, dtype=float).reshape(-1, 5)
    return (
        H[:, 2] * np.exp(-(((x - H[:, 0]) / H[:, 3]) ** 2) - ((y - H[:, 1]) / H[:, 4]) ** 2)
    ).sum(axis=-1)


def _diagonal(rng, size: float, inset: float = 0.1):
    """Start and goal (x, y) near opposite corners (or sides) of a square of ``size``."""
    a = rng.uniform(inset, 2 * inset, 2) * size
    b = size - rng.uniform(inset, 2 * inset, 2) * size
    if rng.random() < 0.3:  # sides instead of corners, now and then
        a[1], b[1] = rng.uniform(0.3, 0.7, 2) * size
    return a, b


def _world(hills, threats, box, start_xy, goal_xy, agl) -> dict:
    """
    Assemble the parameters; start and goal at ``agl`` (2,) above ground + clearance.

    The box top is raised above the highest ground (+40) so that flying over is always
    possible; a start or goal inside a threat is moved away from the threat's axis.
    """
    H = np.asarray(hills, dtype=float).reshape(-1, 5)
    T = np.asarray(threats, dtype=float).reshape(-1, 3)
    gx = np.linspace(0.0, box[0], 81)
    G = _height(H, *np.meshgrid(gx, np.linspace(0.0, box[1], 81)))
    top = max(float(box[2]), float(G.max()) * 1.05 + 40.0)
    points = []
    for xy, z in ((start_xy, agl[0]), (goal_xy, agl[1])):
        xy = np.clip(np.asarray(xy, dtype=float), 1.0, np.asarray(box[:2]) - 1.0)
        for k, (tx, ty, r) in enumerate(T):
            d = math.hypot(xy[0] - tx, xy[1] - ty)
            if d <= r + UAV['uav.diameter'] + 1.0:
                u = (xy - (tx, ty)) / d if d > 0 else np.array([1.0, 0.0])
                xy = np.array([tx, ty]) + u * (r + UAV['uav.diameter'] + 1.5)
        ground = float(_height(H, xy[0], xy[1]))
        points.append(
            [float(xy[0]), float(xy[1]), min(ground + UAV['uav.clearance'] + z, top - 1.0)]
        )
    params = {
        'frame_id': 'map',
        'bounds.min': [0.0, 0.0, 0.0],
        'bounds.max': [float(box[0]), float(box[1]), round(top, 2)],
        'terrain.hills.x': H[:, 0].tolist(),
        'terrain.hills.y': H[:, 1].tolist(),
        'terrain.hills.height': H[:, 2].tolist(),
        'terrain.hills.spread_x': H[:, 3].tolist(),
        'terrain.hills.spread_y': H[:, 4].tolist(),
        **UAV,
        'start': points[0],
        'goal': points[1],
        **PLANNER,
    }
    if len(T):
        params.update(
            {
                'threats.x': T[:, 0].tolist(),
                'threats.y': T[:, 1].tolist(),
                'threats.radius': T[:, 2].tolist(),
            }
        )
    return params


def _across(a, b):
    """Return the unit vectors along a -> b and across it, and the midpoint."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = (b - a) / np.linalg.norm(b - a)
    return u, np.array([-u[1], u[0]]), (a + b) / 2


# ---- families -----------------------------------------------------------------------------
def ridge(rng) -> dict:
    """Make a ridge across the line, with one pass at a random place and height."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    u, v, m = _across(a, b)
    m = m + u * rng.uniform(-0.1, 0.1) * L
    v = v + u * rng.uniform(-0.3, 0.3)  # not quite perpendicular
    v /= np.linalg.norm(v)
    top = rng.uniform(110.0, 220.0)
    spread = rng.uniform(5.0, 9.0)
    where = rng.uniform(-0.4, 0.4) * L  # the pass, along the ridge from the line
    low, width = rng.uniform(0.15, 0.75) * top, rng.uniform(1.5, 3.0) * spread
    # Hills 0.9 spread apart along the ridge add up to sqrt(pi) spread / pitch times their
    # height: scaled so that the ridge's crest follows the profile, pass included.
    pitch = 0.9 * spread
    scale = pitch / (math.sqrt(math.pi) * spread)
    hills = []
    for s in np.arange(-1.0 * L, 1.0 * L, pitch):
        c = m + v * s
        h = top - (top - low) * math.exp(-(((s - where) / width) ** 2))
        hills.append((c[0], c[1], h * scale, spread, spread))
    hills += [
        (x, y, h, s, s)
        for x, y, h, s in rng.uniform([0, 0, 10, 8], [L, L, 50, 16], (int(rng.integers(0, 5)), 4))
    ]
    threats = []
    if rng.random() < 0.5:  # a threat near the pass, now and then
        c = m + v * (where + rng.uniform(-1.5, 1.5) * width) + u * rng.uniform(-15, 15)
        threats.append((c[0], c[1], rng.uniform(2.0, 5.0)))
    return _world(hills, threats, (L, L, 250.0), a, b, rng.uniform(3.0, 30.0, 2))


def valley(rng) -> dict:
    """Tall hills everywhere but along a bending channel from start to goal."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    u, v, _ = _across(a, b)
    bends = (
        [a]
        + [
            a + (b - a) * t + v * rng.uniform(-0.3, 0.3) * L
            for t in np.sort(rng.uniform(0.2, 0.8, int(rng.integers(1, 4))))
        ]
        + [b]
    )
    bends = np.clip(np.array(bends), 5.0, L - 5.0)
    half = rng.uniform(6.0, 14.0)  # channel half-width
    step, spread = rng.uniform(8.0, 12.0), rng.uniform(5.0, 8.0)
    hills = []
    for x in np.arange(step / 2, L, step):
        for y in np.arange(step / 2, L, step):
            p = np.array([x, y])
            if min(_segment_distance(p, c, d) for c, d in zip(bends[:-1], bends[1:])) > half:
                hills.append((x, y, rng.uniform(120.0, 210.0), spread, spread))
    return _world(hills, [], (L, L, 250.0), a, b, rng.uniform(2.0, 15.0, 2))


def threat_wall(rng) -> dict:
    """Make a wall of threats across the line, open at one to three gaps."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    u, v, m = _across(a, b)
    m = m + u * rng.uniform(-0.15, 0.15) * L
    r = rng.uniform(3.0, 7.0)
    gaps = np.sort(rng.uniform(-0.4, 0.4, int(rng.integers(1, 4))) * L)
    widths = rng.uniform(0.5, 12.0, gaps.size)  # free width between two cylinders' reach
    threats, s, pending = [], -1.5 * L, list(zip(gaps, widths))
    while s < 1.5 * L:
        c = m + v * s
        if 0 <= c[0] <= L and 0 <= c[1] <= L:
            threats.append((c[0], c[1], r))
        if pending and s + 2 * r * 0.95 > pending[0][0]:
            # The next cylinder leaves ``width`` between the two reaches R + D.
            s += 2 * (r + UAV['uav.diameter']) + pending.pop(0)[1]
        else:
            s += 2 * r * 0.95  # overlapping: no way between
    hills = [
        (x, y, h, sx, sy)
        for x, y, h, sx, sy in rng.uniform(
            [0, 0, 10, 8, 8], [L, L, 70, 18, 18], (int(rng.integers(2, 7)), 5)
        )
    ]
    return _world(hills, threats, (L, L, 250.0), a, b, rng.uniform(10.0, 50.0, 2))


def hill_cluster(rng) -> dict:
    """Rows of tall hills at an angle to the line, with diagonal gaps between the rows."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    u, v, m = _across(a, b)
    angle = rng.uniform(0.4, 1.1) * rng.choice([-1.0, 1.0])
    w = u * math.cos(angle) + v * math.sin(angle)  # along the rows
    n = np.array([-w[1], w[0]])  # across them
    spread, gap = rng.uniform(5.0, 9.0), rng.uniform(2.0, 8.0)
    pitch = 2 * 1.6 * spread + gap  # row to row
    # Each row is broken by a hole; the holes shift from row to row, so that they line up
    # into a gap that runs diagonally through the rows.
    hole, shift = rng.uniform(-0.3, 0.3) * L, rng.uniform(-1.0, 1.0) * pitch
    width = rng.uniform(2.5, 4.5) * spread
    hills = []
    for row in np.arange(-L, L, pitch):
        centre = hole + shift * row / pitch
        for s in np.arange(-L, L, 1.4 * spread):
            if abs(s - centre) < width / 2:
                continue
            c = m + n * row + w * s + rng.normal(0.0, 0.3, 2)
            if -10 <= c[0] <= L + 10 and -10 <= c[1] <= L + 10:
                if np.linalg.norm(c - a) > 2.5 * spread and np.linalg.norm(c - b) > 2.5 * spread:
                    hills.append((c[0], c[1], rng.uniform(70.0, 150.0), spread, spread))
    return _world(hills, [], (L, L, 250.0), a, b, rng.uniform(2.0, 20.0, 2))


def low_start(rng) -> dict:
    """Start and goal just above the ground, each behind a tall hill facing the other."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    u, v, _ = _across(a, b)
    hills = []
    for p, sign in ((a, 1.0), (b, -1.0)):
        spread = rng.uniform(5.0, 10.0)
        c = p + sign * u * (spread * rng.uniform(1.3, 2.2)) + v * rng.uniform(-3, 3)
        hills.append((c[0], c[1], rng.uniform(100.0, 200.0), spread, spread))
    hills += [
        (x, y, h, s1, s2)
        for x, y, h, s1, s2 in rng.uniform(
            [0.2 * L, 0.2 * L, 40, 6, 6],
            [0.8 * L, 0.8 * L, 150, 14, 14],
            (int(rng.integers(1, 6)), 5),
        )
    ]
    threats = [
        (x, y, r)
        for x, y, r in rng.uniform(
            [0.25 * L, 0.25 * L, 2.0], [0.75 * L, 0.75 * L, 6.0], (int(rng.integers(0, 4)), 3)
        )
    ]
    return _world(hills, threats, (L, L, 250.0), a, b, rng.uniform(1.0, 6.0, 2))


def threat_field(rng) -> dict:
    """Make a dense random field of threat cylinders over low hills."""
    L = rng.uniform(90.0, 140.0)
    a, b = _diagonal(rng, L)
    threats, tries = [], 0
    want = int(rng.integers(15, 40))
    while len(threats) < want and tries < 5000:
        tries += 1
        x, y = rng.uniform(0.1 * L, 0.9 * L, 2)
        r = rng.uniform(2.0, 6.0)
        if all(math.hypot(x - p, y - q) > r + s + rng.uniform(2.0, 8.0) for p, q, s in threats):
            threats.append((x, y, r))
    hills = [
        (x, y, h, s, s)
        for x, y, h, s in rng.uniform([0, 0, 10, 8], [L, L, 80, 18], (int(rng.integers(3, 9)), 4))
    ]
    return _world(hills, threats, (L, L, 250.0), a, b, rng.uniform(5.0, 60.0, 2))


def mixed_scale(rng) -> dict:
    """Make a box of 150 m to 2 km with random hills and threats scaled to it."""
    L = float(np.exp(rng.uniform(math.log(150.0), math.log(2000.0))))
    a, b = _diagonal(rng, L)
    k = int(rng.integers(10, 50))
    hills = rng.uniform([0, 0, 0.05, 0.03, 0.03], [1, 1, 0.35, 0.12, 0.12], (k, 5)) * [
        L,
        L,
        L,
        L,
        L,
    ]
    hills[:, 2] = np.minimum(hills[:, 2], rng.uniform(150.0, 600.0))
    threats = []
    for _ in range(int(rng.integers(0, 12))):
        x, y = rng.uniform(0.15 * L, 0.85 * L, 2)
        threats.append((x, y, rng.uniform(0.01, 0.04) * L))
    return _world(hills, threats, (L, L, 0.3 * L), a, b, rng.uniform(5.0, 0.05 * L + 5.0, 2))


FAMILIES: Dict[str, Callable] = {
    'ridge': ridge,
    'valley': valley,
    'threat_wall': threat_wall,
    'hill_cluster': hill_cluster,
    'low_start': low_start,
    'threat_field': threat_field,
    'mixed_scale': mixed_scale,
}


def _segment_distance(p, a, b) -> float:
    d = b - a
    t = np.clip(np.dot(p - a, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(p - a - t * d))


# ---- the population -----------------------------------------------------------------------
def generate(family: str, index: int, seed: int = 0) -> dict:
    """Return the parameters of world ``index`` of ``family``: a function of the three."""
    if family not in FAMILIES:
        raise ValueError(f'family={family!r} is not one of {sorted(FAMILIES)}')
    code = list(FAMILIES).index(family)
    return FAMILIES[family](np.random.default_rng([code, int(index), int(seed)]))


def named_forests() -> Dict[str, str]:
    """Name -> parameters file of the hand-made forests (the bundled two first)."""
    out = {
        'simple': os.path.join(ROOT, 'config', 'simple_forest.yaml'),
        'complex': os.path.join(ROOT, 'config', 'complex_forest.yaml'),
    }
    for path in sorted(glob.glob(os.path.join(FORESTS, '*.yaml'))):
        out[os.path.splitext(os.path.basename(path))[0]] = path
    return out


def population(per_family: int = 15, seed: int = 0) -> List[dict]:
    """World specs ``{'name', 'family', 'index', 'seed'}``: ``per_family`` of each family."""
    return [
        {'name': f'{fam}-{i:02d}', 'family': fam, 'index': i, 'seed': int(seed)}
        for fam in FAMILIES
        for i in range(int(per_family))
    ]


def named() -> List[dict]:
    """World specs of the named forests: ``{'name', 'file'}``."""
    return [{'name': n, 'file': p} for n, p in named_forests().items()]


def parameters(spec: dict) -> dict:
    """Return the flat parameters mapping of a world spec (generated or named)."""
    if 'file' in spec:
        with open(spec['file'], encoding='utf-8') as fh:
            return flatten_parameters(yaml.safe_load(fh))
    return generate(spec['family'], spec['index'], spec.get('seed', 0))


def scenario(spec: dict) -> Scenario:
    """Build a world spec's Scenario; its start and goal pass Scenario.check_point."""
    sc = Scenario.from_dict(parameters(spec))
    sc.check_point('start', sc.start)
    sc.check_point('goal', sc.goal)
    return sc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument('--per-family', type=int, default=15)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--list', action='store_true', help='one line per world')
    args = ap.parse_args(argv)
    specs = population(args.per_family, args.seed) + named()
    by_family: Dict[str, list] = {}
    for spec in specs:
        sc = scenario(spec)
        size = float(sc.bounds_max[0] - sc.bounds_min[0])
        direct = float(np.linalg.norm(sc.goal - sc.start))
        by_family.setdefault(spec.get('family', 'named'), []).append((size, direct))
        if args.list:
            print(
                f'{spec["name"]:>18}: box {size:7.1f} x {sc.bounds_max[2]:6.1f}, '
                f'{sc.n_hills:3d} hills, {sc.n_threats:2d} threats, start-goal {direct:7.1f}'
            )
    print(f'{len(specs)} worlds, every one valid (Scenario.from_dict, check_point):')
    for fam, rows in by_family.items():
        s = np.array(rows)
        print(
            f'  {fam:>12}: {len(rows):3d} worlds, box {s[:, 0].min():.0f}-'
            f'{s[:, 0].max():.0f}, start-goal {s[:, 1].min():.0f}-{s[:, 1].max():.0f}'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
