# Copyright 2026 grkoa_planner developers  # noqa: A005 (benchmarks.site, not site)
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
Planning over kilometre-scale elevation rasters: set-up and plan time, feasibility, memory.

    bash run.sh python -m benchmarks.site [--sites 1000:1,5000:5] [--plans 5] [--core 0]

For each site (side in metres : cell in metres) a raster with ridges, valleys and rough
ground is generated (benchmarks/make_site.py), saved as .npy with a parameters file beside
it (three threat cylinders across the diagonal, clearance 10 m, ceiling 120 m above
ground), and, in a fresh process pinned to one core:

- load + prepare: ``Scenario.from_yaml`` (reading the raster, checking it, the box) and
  ``Terrain.prepare()``, the set-up that the first plan would otherwise pay (bilinear
  coefficients, block pyramid; the node does it on its set-up thread), wall and CPU time;
- plan: ``plan()`` in the pipeline's mode (corridors, GRKOA, refinement) for ``--plans``
  seeds, and in the paper's mode (refine off, random seeding); median wall and CPU time
  (``time.process_time``; on a shared machine the wall time also counts the time the
  pinned core spent on other processes, so the 1-minute load average is printed beside);
- feasibility: by ``check_path`` and by the stress suite's independent judge
  (stress/feasibility.py, dense sampling every cell / 4 on its own bilinear surface), and
  on how many paths the two agree;
- peak RSS of that process (``ru_maxrss``);
- the node's ``~/markers`` world array for the site (``world_markers``, serialised by
  rclpy when it is installed): its size in bytes and the terrain mesh's triangles.

With ``--ompl`` (the ``bench`` extra: ompl 2.0.1), OMPL's Informed RRT* solves the same
problems at the pipeline's median wall time: the same box, the same validity (clearance
and ceiling over the same bilinear surface by ``segment_extremes``, threat cylinders
exactly) and the same objective, length + w_T x the threat band, as a
``MultiOptimizationObjective`` (path length + a state-cost integral). Both sides' paths are
then scored by one function, ``polyline_cost``, and judged by ``check_path``.

Prints Markdown tables. A benchmark, not a test: the machine is shared and noisy.
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
os.environ.setdefault('OMP_NUM_THREADS', '1')

from grkoa_planner import PAPER_MODE  # noqa: E402
import numpy as np  # noqa: E402

CLEARANCE, CEILING = 10.0, 120.0


def write_site(folder: str, side: float, cell: float, seed: int = 3) -> str:
    """Write the raster and its parameters file; return the file's path."""
    from benchmarks.make_site import site_heights

    Z = site_heights(side, side, cell, seed=seed)
    np.save(os.path.join(folder, 'site.npy'), Z)

    def ground(x, y):
        j = min(int(x / cell), Z.shape[1] - 1)
        i = min(int(y / cell), Z.shape[0] - 1)
        i0, j0, i1, j1 = max(i - 2, 0), max(j - 2, 0), i + 3, j + 3
        return float(Z[i0:i1, j0:j1].max())

    a, b = 0.05 * side, 0.95 * side
    lines = [
        '/**:',
        '  ros__parameters:',
        '    terrain.source: grid',
        '    terrain.grid.file: site.npy',
        f'    terrain.grid.resolution: [{cell}, {cell}]',
        f'    terrain.grid.origin: [{cell / 2}, {cell / 2}]',
        f'    threats.x: [{0.35 * side}, {0.55 * side}, {0.7 * side}]',
        f'    threats.y: [{0.4 * side}, {0.5 * side}, {0.75 * side}]',
        f'    threats.radius: [{0.05 * side}, {0.04 * side}, {0.05 * side}]',
        '    uav.diameter: 1.0',
        f'    uav.safety_margin: {0.02 * side}',
        f'    uav.clearance: {CLEARANCE}',
        f'    uav.max_height_agl: {CEILING}',
        f'    start: [{a}, {a}, {ground(a, a) + 40.0}]',
        f'    goal: [{b}, {b}, {ground(b, b) + 40.0}]',
    ]
    path = os.path.join(folder, 'site.yaml')
    with open(path, 'w') as fh:
        fh.write('\n'.join(lines) + '\n')
    return path


def polyline_cost(sc, P: np.ndarray, threat_weight: float = 1.0) -> float:
    """L + w_T T of a polyline (M, 3): T is the threat band at each segment's exact distance."""
    from grkoa_planner.path.cost import segment_axis_distance

    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    if not sc.n_effective_threats:
        return float(seg.sum())
    d = segment_axis_distance(
        P[:-1, :2], P[1:, :2], np.stack([sc.effective_threats_x, sc.effective_threats_y], axis=-1)
    )  # (Kt, M-1)
    reach = (sc.effective_threats_radius + sc.uav_diameter)[:, None]
    band = np.clip(reach + sc.safety_margin - d, 0.0, sc.safety_margin)
    return float(seg.sum() + threat_weight * (band * seg).sum())


def ompl_runs(sc, limit: float, seeds: int) -> dict:
    """Informed RRT* at ``limit`` s per run: median cost, length, feasible count."""
    from grkoa_planner.path.cost import check_path, segment_axis_distance
    from ompl import base as ob, geometric as og, util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    t = sc.terrain
    axes = np.stack([sc.threats_x, sc.threats_y], axis=-1)
    reach = sc.threats_radius + sc.uav_diameter

    def point_ok(x, y, z):
        g = float(t.height(x, y))
        return sc.clearance <= z - g <= (sc.max_height_agl or np.inf) and bool(
            np.all(np.hypot(x - axes[:, 0], y - axes[:, 1]) > reach)
        )

    class Motion(ob.MotionValidator):
        def checkMotion(self, s1, s2):  # noqa: N802 - OMPL's name
            a, b = np.array([[s1[0], s1[1], s1[2]]]), np.array([[s2[0], s2[1], s2[2]]])
            if len(axes) and np.any(
                segment_axis_distance(a[:, :2], b[:, :2], axes)[:, 0] <= reach
            ):
                return False
            e = t.segment_extremes(a, b, sc.clearance, sc.max_height_agl)
            return not (e.floor_bad[0] or e.ceiling_bad[0])

    class Band(ob.StateCostIntegralObjective):
        def __init__(self, si):
            super().__init__(si, True)

        def stateCost(self, s):  # noqa: N802 - OMPL's name
            d = np.hypot(s[0] - sc.threats_x, s[1] - sc.threats_y)
            return ob.Cost(
                float(np.clip(reach + sc.safety_margin - d, 0.0, sc.safety_margin).sum())
            )

    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for j in range(3):
        bounds.setLow(j, float(sc.bounds_min[j]))
        bounds.setHigh(j, float(sc.bounds_max[j]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda s: point_ok(s[0], s[1], s[2]))
    mv = Motion(si)
    si.setMotionValidator(mv)
    si.setup()
    start, goal = si.allocState(), si.allocState()
    for j in range(3):
        start[j], goal[j] = float(sc.start[j]), float(sc.goal[j])
    costs, lengths, ok = [], [], 0
    for seed in range(seeds):
        ou.RNG.setSeed(seed + 1)
        objective = ob.MultiOptimizationObjective(si)
        objective.addObjective(ob.PathLengthOptimizationObjective(si), 1.0)
        band = Band(si)
        objective.addObjective(band, 1.0)  # w_T = 1 (cost.threat_weight)
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(start, goal)
        pdef.setOptimizationObjective(objective)
        planner = og.InformedRRTstar(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        planner.solve(limit)
        if not pdef.hasExactSolution():
            costs.append(np.inf)
            lengths.append(np.inf)
            continue
        P = np.array([[s[0], s[1], s[2]] for s in pdef.getSolutionPath().getStates()])
        feasible = check_path(sc, P).feasible
        ok += feasible
        costs.append(polyline_cost(sc, P) if feasible else np.inf)
        lengths.append(float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()))
    return {
        'cost': float(np.median(costs)),
        'length': float(np.median(lengths)),
        'ok': ok,
        'n': seeds,
        'limit': limit,
    }


def marker_bytes(sc) -> dict:
    """Return the size of the node's ~/markers world array for ``sc``, and its triangles."""
    try:
        from grkoa_msgs_py.markers import NS_TERRAIN, world_markers
        from rclpy.serialization import serialize_message
    except ImportError:  # no ROS in this venv: not measured
        return {}
    msg = world_markers(sc)
    (mesh,) = [m for m in msg.markers if m.ns == NS_TERRAIN]
    return {'bytes': len(serialize_message(msg)), 'triangles': len(mesh.points) // 3}


def measure(path: str, plans: int, cell: float, ompl: bool = False) -> dict:
    """Run in a fresh process: time the set-up and the plans; judge every path."""
    import resource

    from grkoa_planner import plan, Scenario
    from grkoa_planner.path.cost import check_path
    from stress.feasibility import World

    t0, c0 = time.perf_counter(), time.process_time()
    sc = Scenario.from_yaml(path)
    t = sc.terrain.prepare()  # what the node's set-up thread does: the tables
    setup, setup_cpu = time.perf_counter() - t0, time.process_time() - c0
    judge = World.from_file(path)
    out = {
        'cells': int(t.Z.size),
        'setup': setup,
        'setup_cpu': setup_cpu,
        'markers': marker_bytes(sc),
    }
    for mode, kw in (('pipeline', {}), ('paper', dict(PAPER_MODE))):
        times, cpu, ok_check, ok_judge, agree, lengths, costs = [], [], 0, 0, 0, [], []
        for seed in range(plans):
            t1, c1 = time.perf_counter(), time.process_time()
            r = plan(sc, seed=seed, **kw)
            times.append(time.perf_counter() - t1)
            cpu.append(time.process_time() - c1)
            lengths.append(r.length)
            costs.append(polyline_cost(sc, r.path) if r.feasible else np.inf)
            verdicts = (check_path(sc, r.path).feasible, judge.check(r.path, spacing=cell / 4).ok)
            ok_check += verdicts[0]
            ok_judge += verdicts[1]
            agree += verdicts[0] == verdicts[1]
        out[mode] = {
            'median': float(np.median(times)),
            'check': ok_check,
            'judge': ok_judge,
            'agree': agree,
            'length': float(np.median(lengths)),
            'n': plans,
            'cost': float(np.median(costs)),
            'cpu': float(np.median(cpu)),
        }
    out['rss_mb'] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if ompl:
        out['ompl'] = ompl_runs(sc, out['pipeline']['median'], plans)
    return out


def cpu_name() -> str:
    """Return the processor's model name (Linux), or the platform's word for it."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8') as fh:
            for line in fh:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown CPU'


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    p.add_argument(
        '--sites', default='1000:1,5000:5', help='comma-separated side:cell pairs in metres'
    )
    p.add_argument('--plans', type=int, default=5)
    p.add_argument('--core', type=int, default=0)
    p.add_argument(
        '--ompl',
        action='store_true',
        help="also OMPL's Informed RRT* at the pipeline's median wall time",
    )
    p.add_argument(
        '--child', nargs=4, metavar=('PATH', 'PLANS', 'CELL', 'OMPL'), help=argparse.SUPPRESS
    )
    a = p.parse_args(argv)
    if a.child:
        print(
            json.dumps(measure(a.child[0], int(a.child[1]), float(a.child[2]), a.child[3] == '1')),
            flush=True,
        )
        os._exit(0)  # skip interpreter teardown (nanobind's leak report)
    print(
        f'# benchmarks.site on {platform.node()}: {platform.platform()}, {cpu_name()}, '
        f'{os.cpu_count()} cores (one pinned), Python {platform.python_version()}, '
        f'numpy {np.__version__}\n'
    )
    print(
        '| site | cells | load + prepare s (CPU s) | mode | plan s (median) '
        '| plan CPU s (median) | feasible check_path | feasible judge | verdicts agree '
        '| length m | peak RSS MB | load average |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|---|')
    rows = []
    for item in a.sites.split(','):
        side, cell = (float(v) for v in item.split(':'))
        with tempfile.TemporaryDirectory() as folder:
            path = write_site(folder, side, cell)
            cmd = [
                sys.executable,
                '-m',
                'benchmarks.site',
                '--child',
                path,
                str(a.plans),
                str(cell),
                '1' if a.ompl else '0',
            ]
            if hasattr(os, 'sched_setaffinity'):
                cmd = ['taskset', '-c', str(a.core)] + cmd
            before = os.getloadavg()[0]
            res = subprocess.run(cmd, capture_output=True, text=True, check=False)
            load = f'{before:.1f} -> {os.getloadavg()[0]:.1f}'  # 1-minute, start -> end
            if res.returncode:
                print(f'| {side:g} m at {cell:g} m | failed: {res.stderr.strip()[-300:]} |')
                continue
            r = json.loads(res.stdout.strip().splitlines()[-1])
            rows.append((side, cell, r))
        for mode in ('pipeline', 'paper'):
            m = r[mode]
            print(
                f'| {side / 1000:g} km at {cell:g} m | {r["cells"]} | {r["setup"]:.2f} '
                f'({r["setup_cpu"]:.2f}) | {mode} | {m["median"]:.2f} | {m["cpu"]:.2f} '
                f'| {m["check"]}/{m["n"]} | {m["judge"]}/{m["n"]} '
                f'| {m["agree"]}/{m["n"]} | {m["length"]:.0f} | {r["rss_mb"]:.0f} | {load} |'
            )
    if any(r['markers'] for _, _, r in rows):
        print('\n| site | ~/markers world array | terrain mesh triangles |')
        print('|---|---|---|')
        for side, cell, r in rows:
            if r['markers']:
                print(
                    f'| {side / 1000:g} km at {cell:g} m | {r["markers"]["bytes"] / 1e6:.2f} MB '
                    f'| {r["markers"]["triangles"]} |'
                )
    if a.ompl:
        print(
            '\n| site | planner | wall s per run | feasible (check_path) | cost L + w_T T '
            '(median) | length m (median) |'
        )
        print('|---|---|---|---|---|---|')
        for side, cell, r in rows:
            m, o = r['pipeline'], r['ompl']
            print(
                f'| {side / 1000:g} km at {cell:g} m | grkoa pipeline | {m["median"]:.2f} | '
                f'{m["check"]}/{m["n"]} | {m["cost"]:.0f} | {m["length"]:.0f} |'
            )
            print(
                f'| {side / 1000:g} km at {cell:g} m | Informed RRT* | {o["limit"]:.2f} | '
                f'{o["ok"]}/{o["n"]} | {o["cost"]:.0f} | {o["length"]:.0f} |'
            )
    return 0


if __name__ == '__main__':
    sys.exit(main())
