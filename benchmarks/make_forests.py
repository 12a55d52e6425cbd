#!/usr/bin/env python3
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
Write the hard forests of the quality benchmark to benchmarks/forests/*.yaml.

    bash run.sh python benchmarks/make_forests.py

Each file is a ROS 2 parameters file, loaded unchanged by the node (``--params-file``),
``Scenario.from_yaml``, ``grkoa-plan --config`` and benchmarks/quality.py. The random
layouts come from fixed seeds, so rerunning this script rewrites the same files.
"""

import math
import os

import numpy as np

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'forests')


def _fmt(values):
    return '[' + ', '.join(f'{float(v):.2f}' for v in values) + ']'


def write(
    name,
    comment,
    hills,
    threats=(),
    start=(10.0, 10.0, 50.0),
    goal=(90.0, 90.0, 50.0),
    box=(100.0, 100.0, 250.0),
):
    """Write one forest; ``hills`` rows (x, y, h, sx, sy), ``threats`` rows (x, y, r)."""
    from grkoa_planner import Scenario

    H = np.array(hills, dtype=float).reshape(-1, 5)
    T = np.array(threats, dtype=float).reshape(-1, 3)
    lines = [f'# {line}'.rstrip() for line in comment.strip().splitlines()]
    lines += [
        '# Written by benchmarks/make_forests.py; a ROS 2 parameters file.',
        '/**/grkoa_planner:',
        '  ros__parameters:',
        '    frame_id: map',
        '    bounds.min: [0.0, 0.0, 0.0]',
        f'    bounds.max: {_fmt(box)}',
        f'    terrain.hills.x: {_fmt(H[:, 0])}',
        f'    terrain.hills.y: {_fmt(H[:, 1])}',
        f'    terrain.hills.height: {_fmt(H[:, 2])}',
        f'    terrain.hills.spread_x: {_fmt(H[:, 3])}',
        f'    terrain.hills.spread_y: {_fmt(H[:, 4])}',
    ]
    if len(T):
        lines += [
            f'    threats.x: {_fmt(T[:, 0])}',
            f'    threats.y: {_fmt(T[:, 1])}',
            f'    threats.radius: {_fmt(T[:, 2])}',
        ]
    lines += [
        '    uav.diameter: 1.0',
        '    uav.safety_margin: 5.0',
        '    uav.clearance: 2.0',
        f'    start: {_fmt(start)}',
        f'    goal: {_fmt(goal)}',
        '    planner.algorithm: grkoa',
        '    planner.population: 30',
        '    planner.iterations: 50',
        '    planner.waypoints: 5',
        '    planner.samples: 100',
        '    planner.seed: -1',
        '',
    ]
    path = os.path.join(HERE, f'{name}.yaml')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('\n'.join(lines))
    Scenario.from_yaml(path)  # valid: start and goal clear, arrays consistent
    print(path)


def main():
    os.makedirs(HERE, exist_ok=True)
    # 1. A ridge across the start-goal line with one low pass, off the line.
    ridge = [
        (x, 100.0 - x, 220.0, 7.0, 7.0) for x in np.arange(-4.0, 105.0, 6.0) if abs(x - 72.0) > 8.0
    ]
    write(
        'ridge_pass',
        """
A ridge 220 high across the start-goal line (x + y = 100) with one pass near (72, 28):
fly over the ridge (a 200-unit climb and descent) or detour through the pass.
""",
        ridge,
        start=(10.0, 10.0, 30.0),
        goal=(90.0, 90.0, 30.0),
    )

    # 2. A deep valley that bends: tall hills everywhere except along a Z-shaped channel.
    valley = np.array([(10, 10), (20, 80), (80, 20), (90, 90)], dtype=float)
    hills = []
    for x in np.arange(4.0, 100.0, 11.0):
        for y in np.arange(4.0, 100.0, 11.0):
            p = np.array([x, y])
            d = min(_seg_dist(p, a, b) for a, b in zip(valley[:-1], valley[1:]))
            if d > 12.0:
                hills.append((x, y, 170.0 + 10.0 * ((x * 7 + y * 3) % 5), 7.0, 7.0))
    write(
        'deep_valley',
        """
A deep valley: hills 170-210 high everywhere except a Z-shaped channel from start to goal.
Flying down the channel is long; climbing over the hills is high: both are candidates.
""",
        hills,
        start=(10.0, 10.0, 20.0),
        goal=(90.0, 90.0, 20.0),
    )

    # 3. A dense field of threat cylinders over low hills.
    rng = np.random.default_rng(3)
    threats = []
    while len(threats) < 30:
        x, y = rng.uniform(12, 88, 2)
        r = rng.uniform(2.5, 4.5)
        if all(math.hypot(x - a, y - b) > r + c + 4.0 for a, b, c in threats):
            threats.append((x, y, r))
    low = [(x, y, h, 12.0, 12.0) for x, y, h in rng.uniform([0, 0, 20], [100, 100, 60], (6, 3))]
    write(
        'dense_threats',
        """
A dense field of 30 threat cylinders (radius 2.5-4.5) over six low hills: many corridors of
nearly equal length between the cylinders, each with its own threat-band exposure.
""",
        low,
        threats,
        start=(5.0, 5.0, 70.0),
        goal=(95.0, 95.0, 80.0),
    )

    # 4. A narrow gap between two threats, in a wall of threats across the line.
    wall = []
    gap = 3.0  # free width between the two middle cylinders
    r = 6.0
    u = np.array([1.0, -1.0]) / math.sqrt(2.0)  # along the wall, x + y = 100
    half = (2 * (r + 1.0) + gap) / 2.0
    for k in range(5):
        for sgn in (1.0, -1.0):
            c = np.array([50.0, 50.0]) + sgn * u * (half + k * 2 * r * 0.95)
            wall.append((c[0], c[1], r))
    write(
        'narrow_gap',
        f"""
A wall of threat cylinders (radius 6) across the start-goal line, open only through a
{gap:g}-unit gap between its two middle cylinders and around its ends: thread the gap (short,
inside both threat bands) or go around the wall (long, free).
""",
        [(30.0, 70.0, 60.0, 10.0, 10.0), (70.0, 30.0, 60.0, 10.0, 10.0)],
        wall,
        start=(10.0, 10.0, 40.0),
        goal=(90.0, 90.0, 40.0),
    )

    # 5. Start and goal low, each behind a tall hill.
    write(
        'low_behind_hills',
        """
Start and goal 5 units above the ground, each behind a tall hill that blocks the straight
line: climb over it or go round it, at both ends, with more hills between.
""",
        [
            (20.0, 20.0, 160.0, 7.0, 7.0),
            (80.0, 80.0, 160.0, 7.0, 7.0),
            (50.0, 50.0, 120.0, 10.0, 10.0),
            (35.0, 60.0, 90.0, 9.0, 9.0),
            (62.0, 35.0, 90.0, 9.0, 9.0),
        ],
        [(50.0, 25.0, 5.0), (25.0, 50.0, 5.0)],
        start=(10.0, 10.0, 5.0),
        goal=(90.0, 90.0, 5.0),
    )

    # 6. A 300 x 300 box with 40 hills and 8 threats.
    rng = np.random.default_rng(6)
    hills = [
        (x, y, h, s1, s2)
        for x, y, h, s1, s2 in rng.uniform([0, 0, 40, 10, 10], [300, 300, 200, 25, 25], (40, 5))
    ]
    threats = []
    while len(threats) < 8:
        x, y = rng.uniform(40, 260, 2)
        if all(math.hypot(x - a, y - b) > 30 for a, b, _ in threats):
            threats.append((x, y, rng.uniform(6, 12)))
    from grkoa_planner import Scenario

    probe = Scenario(*np.array(hills).T)
    start = (15.0, 15.0, float(probe.terrain_height(15.0, 15.0)) + 20.0)
    goal = (285.0, 285.0, float(probe.terrain_height(285.0, 285.0)) + 20.0)
    write(
        'big_box',
        """
A larger box, 300 x 300 x 250, with 40 random hills (40-200 high) and 8 threats: a path
three times as long, over many more alternatives.
""",
        hills,
        threats,
        start=start,
        goal=goal,
        box=(300.0, 300.0, 250.0),
    )


def _seg_dist(p, a, b):
    d = b - a
    t = np.clip(np.dot(p - a, d) / np.dot(d, d), 0.0, 1.0)
    return float(np.linalg.norm(p - a - t * d))


if __name__ == '__main__':
    main()
