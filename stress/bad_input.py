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
Bad-input barrage: bad poses and bad parameter values, each followed by a good goal.

Every class below is sent ``--rounds`` times, in a shuffled order, each time followed by a
valid goal. A bad pose must be refused with a 'rejected' ~/status naming the field, start
no plan and publish nothing; a bad parameter set (through the SetParameters service) must
be refused with a reason and leave the parameter as it was. After each, the good goal
must be answered with a path that the independent checker accepts (so the scenario was
kept, too).

    .venv/bin/python -m stress.bad_input [--rounds 3] [--seed 0]
"""

import argparse
import sys
import time

from grkoa_planner.ros.client import pose
import numpy as np
from rclpy.parameter import Parameter
from stress.common import CONFIG, ends_at, path_problems, Session, warm_up
from stress.figures import (
    add_budget_figure,
    environment_figure,
    percentiles,
    Report,
    script_main,
    stop_and_count,
    tally,
)

NAN, INF = float('nan'), float('inf')
ARRAY = Parameter.Type.DOUBLE_ARRAY


def pose_cases(world):
    """Map each class of bad pose to (channel, xyz, frame_id, source, expected reason text)."""
    s = world.start.tolist()
    return {
        'goal x = NaN': ('goal', (NAN, 50.0, 150.0), 'map', 'goal_pose', 'not finite'),
        'goal z = +inf': ('goal', (50.0, 50.0, INF), 'map', 'goal_pose', 'not finite'),
        'goal y = -inf': ('goal', (50.0, -INF, 150.0), 'map', 'goal_pose', 'not finite'),
        'goal in a wrong frame': (
            'goal',
            (50.0, 50.0, 150.0),
            'odom',
            'goal_pose',
            "frame_id is 'odom'",
        ),
        'goal with an empty frame': (
            'goal',
            (50.0, 50.0, 150.0),
            '',
            'goal_pose',
            'frame_id is empty',
        ),
        'goal outside the bounds (x)': (
            'goal',
            (150.0, 50.0, 150.0),
            'map',
            'goal_pose',
            'outside the bounds',
        ),
        'goal above the ceiling': (
            'goal',
            (50.0, 50.0, 300.0),
            'map',
            'goal_pose',
            'outside the bounds',
        ),
        'goal under the terrain': (
            'goal',
            (52.0, 52.0, 30.0),
            'map',
            'goal_pose',
            'below the terrain',
        ),
        'goal inside a threat': (
            'goal',
            (45.0, 30.0, 150.0),
            'map',
            'goal_pose',
            'inside threat 0',
        ),
        'goal equal to the start': ('goal', tuple(s), 'map', 'goal_pose', 'equals the start'),
        'start_pose = NaN': ('start', (NAN, 10.0, 50.0), 'map', 'start_pose', 'not finite'),
        'start_pose under the terrain': (
            'start',
            (52.0, 52.0, 30.0),
            'map',
            'start_pose',
            'below the terrain',
        ),
        'start_pose in a wrong frame': (
            'start',
            (12.0, 12.0, 50.0),
            'base_link',
            'start_pose',
            "frame_id is 'base_link'",
        ),
        'get_plan goal outside the bounds': (
            'get_plan',
            (50.0, 150.0, 150.0),
            'map',
            'get_plan',
            'outside the bounds',
        ),
        'get_plan goal inside a threat': (
            'get_plan',
            (58.0, 62.0, 150.0),
            'map',
            'get_plan',
            'inside threat 1',
        ),
    }


def parameter_cases(world):
    """Map each class of bad parameter value to (parameters, expected reason text)."""
    p = world.params

    def changed(name, index, value):
        v = [float(x) for x in p[name]]
        v[index] = value
        return Parameter(name, ARRAY, v)

    return {
        'hill arrays of unequal length': (
            [Parameter('terrain.hills.x', ARRAY, [1.0])],
            'must have equal lengths',
        ),
        'zero hill spread': ([changed('terrain.hills.spread_x', 0, 0.0)], 'must be > 0'),
        'negative hill spread': ([changed('terrain.hills.spread_y', 3, -3.0)], 'must be > 0'),
        'negative hill height': ([changed('terrain.hills.height', 1, -10.0)], 'must be >= 0'),
        'NaN in a hill array': ([changed('terrain.hills.height', 2, NAN)], 'non-finite'),
        'bounds in the wrong order': (
            [Parameter('bounds.min', ARRAY, [0.0, 0.0, 300.0])],
            'must be below',
        ),
        'bounds with two numbers': (
            [Parameter('bounds.max', ARRAY, [100.0, 100.0])],
            'must have 3 numbers',
        ),
        'threat arrays of unequal length': (
            [Parameter('threats.x', ARRAY, [float(v) for v in p['threats.x']] + [90.0])],
            'must have equal lengths',
        ),
        'negative threat radius': ([changed('threats.radius', 0, -1.0)], 'must be > 0'),
        'unknown algorithm': (
            [Parameter('planner.algorithm', value='astar')],
            "planner.algorithm='astar'",
        ),
        'population 1 (< 2)': ([Parameter('planner.population', value=1)], 'planner.population'),
        'population -5 (< 2)': ([Parameter('planner.population', value=-5)], 'planner.population'),
        'wrong type: string for a double': (
            [Parameter('uav.clearance', value='high')],
            'Wrong parameter type',
        ),
        'wrong type: double for an integer': (
            [Parameter('planner.iterations', value=3.5)],
            'Wrong parameter type',
        ),
        'wrong type: integers for a double array': (
            [Parameter('terrain.hills.x', value=[int(v) for v in p['terrain.hills.x']])],
            'Wrong parameter type',
        ),
        'NaN clearance': ([Parameter('uav.clearance', value=NAN)], 'uav.clearance'),
        'zero UAV diameter': ([Parameter('uav.diameter', value=0.0)], 'uav.diameter'),
        'default start under the terrain': (
            [Parameter('start', ARRAY, [52.0, 52.0, 30.0])],
            'start z=',
        ),
        'empty frame_id': ([Parameter('frame_id', value='')], 'frame_id'),
        'lift height below the clearance': (
            [Parameter('planner.goal_height_above_ground', value=1.0)],
            'planner.goal_height_above_ground',
        ),
    }


def _send_pose(observer, start, case):
    """Send one bad pose; return (refused, reason, planned, published, answer_ok)."""
    channel, xyz, frame, source, _ = case
    since = observer.mark()
    answer_ok = True
    if channel == 'goal':
        observer.publish_goal(xyz, frame)
    elif channel == 'start':
        observer.publish_start(xyz, frame)
    else:
        answer = observer.get_plan(pose(start), pose(xyz, frame))
        answer_ok = not answer.poses and answer.header.frame_id == 'map'
    status = observer.wait_status(
        lambda s: s['state'] == 'rejected' and s.get('source') == source, since, 5.0
    )
    time.sleep(0.05)  # a plan it wrongly started would show by now
    planned = any(s['state'] == 'planning' for s in observer.statuses_since(since))
    published = bool(observer.paths_since(since))
    return (status is not None, status['reason'] if status else '', planned, published, answer_ok)


def _send_parameters(observer, params):
    """Set a bad parameter set; return (refused, reason, unchanged, on_status)."""
    names = [p.name for p in params]
    before = observer.get_parameters(*names)
    since = observer.mark()
    results = observer.set_parameters(*params)
    refused = all(not r.successful for r in results)
    reason = '; '.join(r.reason for r in results)
    after = observer.get_parameters(*names)
    unchanged = all(_same(a, b) for a, b in zip(before, after))
    on_status = observer.wait_status(
        lambda s: s['state'] == 'rejected' and s.get('source') == 'parameters', since, 0.5
    )
    return refused, reason, unchanged, on_status is not None


def _same(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def _good_goal(world, rng):
    """Draw a valid goal high above the hills, which the planner reaches nearly always."""
    while True:
        xy = rng.uniform(world.lo[:2] + 5.0, world.hi[:2] - 5.0)
        goal = np.array([xy[0], xy[1], rng.uniform(170.0, world.hi[2] - 10.0)])
        if world.point_problem(goal, margin=2.0) is None:
            return goal


def run(
    rounds: int = 3,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    overrides=None,
    only=None,
) -> Report:
    overrides = dict(overrides or {})
    report = Report(
        'bad_input', f'bad poses and parameters, {rounds} rounds, each followed by a good goal'
    )
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        add_budget_figure(report, overrides, session.world)
        world = session.world
        poses, params = pose_cases(world), parameter_cases(world)
        cases = [(k, 'pose') for k in poses] + [(k, 'parameters') for k in params]
        if only is not None:
            cases = [c for c in cases if c[0] in only]
        rng = np.random.default_rng(seed)
        planner = session.start_planner(overrides)
        observer = session.observer()
        ready = warm_up(session, planner, observer)
        report.figure(
            'node at start (after one warm-up plan)',
            f'RSS {ready["rss_mb"]:.1f} MB, {ready["threads"]} threads',
        )
        since_all = observer.mark()
        rows = {
            name: {'sent': 0, 'refused': 0, 'named': 0, 'kept': 0, 'next good': 0, 'reason': ''}
            for name, _ in cases
        }
        bad_paths, latencies, failures, good_failed = [], [], [], 0
        for r in range(rounds):
            for j in rng.permutation(len(cases)):
                name, kind = cases[j]
                row = rows[name]
                row['sent'] += 1
                if kind == 'pose':
                    case = poses[name]
                    refused, reason, planned, published, answer_ok = _send_pose(
                        observer, world.start, case
                    )
                    kept = not planned and not published and answer_ok
                    expected = case[4]
                else:
                    plist, expected = params[name]
                    refused, reason, kept, _ = _send_parameters(observer, plist)
                row['refused'] += refused and bool(reason)
                row['named'] += expected in reason
                row['kept'] += kept
                row['reason'] = row['reason'] or reason
                if not (refused and reason and expected in reason and kept):
                    failures.append(f'{name}: refused={refused} kept={kept} reason={reason!r}')
                goal = _good_goal(world, rng)
                since = observer.mark()
                t0 = time.time()
                observer.publish_goal(goal)
                status = observer.wait_status(
                    lambda s, g=goal: (
                        s['state'] in ('succeeded', 'failed')
                        and np.allclose(s.get('goal', np.full(3, np.nan)), g)
                    ),
                    since,
                    15.0,
                )
                if status is None:
                    failures.append(f'{name}: the next good goal got no answer')
                    continue
                row['next good'] += 1
                if status['state'] == 'failed':
                    good_failed += 1
                    continue
                msg = observer.wait_path(lambda m, g=goal: ends_at(m, g), since, 5.0)
                if msg is None:
                    bad_paths.append([f'after {name}: succeeded, but no path arrived'])
                    continue
                t = next(t for t, m in observer.paths_since(since) if m is msg)
                latencies.append(t - t0)
                problems = path_problems(world, msg, start=world.start, goal=goal)
                if problems:
                    bad_paths.append([f'after {name}'] + problems)
        time.sleep(0.5)
        end = planner.probe()
        peak = planner.peak()
        alive = planner.alive()
        statuses = observer.statuses_since(since_all)
        code, logged = stop_and_count(planner)

    counts = tally(statuses)
    n_pose = sum(1 for _, k in cases if k == 'pose')
    report.figure(
        'classes', f'{len(cases)} ({n_pose} of poses, {len(cases) - n_pose} of parameter values)'
    )
    report.figure('bad inputs sent', sum(r['sent'] for r in rows.values()))
    report.figure(
        'per class: refused / reason names the field / nothing changed / next good goal answered',
        {
            name: f'{r["refused"]}/{r["sent"]} {r["named"]}/{r["sent"]} '
            f'{r["kept"]}/{r["sent"]} {r["next good"]}/{r["sent"]}  '
            f'<- {r["reason"][:110]}'
            for name, r in rows.items()
        },
    )
    goals = tally(statuses, source='goal_pose')
    report.figure(
        'goals received (~/status | node log)',
        f'{goals["received"]} | {logged["goal_accepted"] + logged["goal_refused"]}',
    )
    report.figure('paths published (succeeded on ~/status)', counts['states'].get('succeeded', 0))
    report.figure(
        'good goals whose best path was infeasible (failed, nothing published)', good_failed
    )
    report.figure('pre-empted plans', counts['states'].get('preempted', 0))
    report.figure('refusals by code (~/status)', counts['refusal_codes'])
    report.check(
        'every refusal carries a code',
        '(none)' not in counts['refusal_codes'],
        f'{counts["refusal_codes"]}',
    )
    report.figure('refusals by reason (~/status)', counts['refusals'])
    param_rows = [rows[name] for name, k in cases if k == 'parameters']
    on_status = sum(v for k, v in counts['refusals'].items() if k.startswith('parameters:'))
    report.figure(
        'parameter refusals that reached ~/status',
        f'{on_status} of {sum(r["sent"] for r in param_rows)} (rclpy refuses wrong '
        'types and out-of-range values before the node sees them)',
    )
    report.figure('infeasible or malformed paths published', len(bad_paths))
    report.figure('latency, good goal -> its path', percentiles(latencies))
    report.resources(ready, end, peak)
    report.attach('node log', logged['log'])
    report.figure('exit codes', f'node {code} (SIGINT at the end, {planner.exit_seconds:.2f} s)')
    if only is None:
        report.check('at least 15 classes of bad input', len(cases) >= 15, str(len(cases)))
    report.check(
        'every bad input refused with a reason naming it, nothing changed',
        not [f for f in failures if 'next good' not in f],
        '; '.join(failures[:3]),
    )
    report.check(
        'the next good goal answered after every bad input',
        all(r['next good'] == r['sent'] for r in rows.values()),
        '; '.join(f for f in failures if 'next good' in f)[:300],
    )
    report.check(
        'infeasible paths published = 0',
        not bad_paths,
        '; '.join(bad_paths[0]) if bad_paths else '',
    )
    report.node_health(alive, logged, code)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--seed', type=int, default=0)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
