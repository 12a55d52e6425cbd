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
Client faults: ``kill -9`` of a client process in the middle of a plan, then a new one.

Each round makes the next plan endless (planner.iterations = 10,000,000, so it runs until
pre-empted), starts client A, lets the plan run, and SIGKILLs A at a random moment. A is,
in turn: the goal's publisher; a ~/get_plan caller still waiting for its answer; a flooder
killed mid-flood at 200 Hz; a mere subscriber of planned_path and ~/status. Then the
budget goes back to normal and a new client B (another process) sends a goal, by topic or
by ~/get_plan, and must get its path, which the independent checker must accept.

    .venv/bin/python -m stress.client_faults [--rounds 3] [--seed 0]
"""

import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np
from rclpy.parameter import Parameter
from stress.common import CONFIG, path_problems, Session, warm_up
from stress.figures import (
    environment_figure,
    percentiles,
    Report,
    script_main,
    stop_and_count,
    tally,
)

KINDS = ('goal publisher', 'get_plan caller', 'flooder', 'path subscriber')
ENDLESS = 10_000_000


def _points_problems(world, points, start, goal):
    """Independent check of a path a client process reported as a list of points."""
    P = np.asarray(points, dtype=float).reshape(-1, 3)
    problems = list(world.check(P).problems) if len(P) >= 2 else ['no path']
    if len(P) and not (np.allclose(P[0], start) and np.allclose(P[-1], goal)):
        problems.append('does not run from the start to the goal')
    return problems


def _client_a(session, kind, goal, goals_file):
    args = {
        'goal publisher': ['hold', '--goal', *map(str, goal)],
        'get_plan caller': ['hold', '--goal', *map(str, goal), '--get-plan'],
        'flooder': ['flood', '--goals-file', goals_file, '--rate', '200', '--pause', '0'],
        'path subscriber': ['hold'],
    }[kind]
    return session.client(*args)


def run(
    rounds: int = 3,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    kinds=KINDS,
) -> Report:
    report = Report(
        'client_faults',
        f'kill -9 of a client mid-plan, then a new client; '
        f'{rounds} rounds of each of {len(kinds)} kinds',
    )
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        world = session.world
        budget = int(world.params['planner.iterations'])
        report.figure(
            'planning budget',
            f'planner.iterations={ENDLESS} for the plan that '
            f"is interrupted, {budget} (the file's) for the new client's",
        )
        rng = np.random.default_rng(seed)
        planner = session.start_planner()
        observer = session.observer()
        ready = warm_up(session, planner, observer)
        report.figure(
            'node at start (after one warm-up plan)',
            f'RSS {ready["rss_mb"]:.1f} MB, {ready["threads"]} threads',
        )
        with tempfile.NamedTemporaryFile('w', suffix='.json', delete=False) as fh:
            json.dump([[world.random_point(rng).tolist() for _ in range(4000)]], fh)
        since_all = observer.mark()
        a_codes, b_codes, bad, latencies, failures = [], [], [], [], []
        threads_after = []
        by_mode = {'goal_pose': [], 'get_plan': []}
        try:
            for r in range(rounds):
                for i, kind in enumerate(kinds):
                    observer.set_parameters(Parameter('planner.iterations', value=ENDLESS))
                    goal = world.random_point(rng)
                    since = observer.mark()
                    a = _client_a(session, kind, goal, fh.name)
                    if a.event('ready', 30.0) is None:
                        failures.append(f'{kind}: client A never got ready: {a.stderr[-300:]}')
                        a.close()
                        continue
                    if kind == 'path subscriber':
                        observer.publish_goal(goal)
                    if (
                        kind != 'flooder'
                        and observer.wait_status(
                            lambda s, g=goal: (
                                s['state'] == 'planning'
                                and np.allclose(s.get('goal', np.full(3, np.nan)), g)
                            ),
                            since,
                            10.0,
                        )
                        is None
                    ):
                        failures.append(f"{kind}: A's plan never started")
                    time.sleep(rng.uniform(0.1, 1.0))
                    a.kill9()
                    a_codes.append(a.proc.returncode)
                    time.sleep(0.2)
                    if not planner.alive():
                        failures.append(f'{kind}: the node died when A was killed')
                        break
                    observer.set_parameters(Parameter('planner.iterations', value=budget))
                    start, goal_b = world.start, world.random_point(rng)
                    mode = ('goal_pose', 'get_plan')[(r + i) % 2]  # both, for each kind
                    if mode == 'goal_pose':
                        b = session.client('goal', *map(str, goal_b))
                    else:
                        b = session.client('get_plan', *map(str, start), *map(str, goal_b))
                    code = b.wait(60.0)
                    b_codes.append(code)
                    sent = b.event('sent', 0.1)
                    got = b.event('path', 0.1) or b.event('answer', 0.1)
                    if code != 0 or got is None or sent is None:
                        failures.append(f'{kind}: client B exit {code}, {b.stderr[-300:]!r}')
                        continue
                    latencies.append(got['t'] - sent['t'])
                    by_mode[mode].append(got['t'] - sent['t'])
                    problems = _points_problems(world, got['points'], start, goal_b)
                    if problems:
                        bad.append([f"{kind}: B's path"] + problems)
                    s = planner.probe()
                    threads_after.append(s['threads'] if s else -1)
        finally:
            os.unlink(fh.name)
        time.sleep(1.0)
        end = planner.probe()
        peak = planner.peak()
        alive = planner.alive()
        statuses = observer.statuses_since(since_all)
        paths = observer.paths_since(since_all)
        for _, msg in paths:
            problems = path_problems(world, msg)
            if problems:
                bad.append(['planned_path'] + problems)
        code, logged = stop_and_count(planner)

    counts = tally(statuses)
    goals = tally(statuses, source='goal_pose')
    report.figure('rounds', f'{rounds} x {len(kinds)} kinds: {", ".join(kinds)}')
    report.figure(
        'goals received (~/status | node log)',
        f'{goals["received"]} | {logged["goal_accepted"] + logged["goal_refused"]}',
    )
    report.figure('~/get_plan requests (node log)', logged['get_plan_accepted'])
    report.figure(
        'paths published (succeeded on ~/status | log)',
        f'{counts["states"].get("succeeded", 0)} | {logged["succeeded"]}',
    )
    report.figure(
        'pre-empted plans (~/status | log)',
        f'{counts["states"].get("preempted", 0)} | {logged["preempted"]}',
    )
    report.figure('refusals by reason', counts['refusals'])
    report.figure('infeasible or malformed paths published', len(bad))
    report.figure("latency, new client's goal -> its path", percentiles(latencies))
    for mode, values in by_mode.items():
        report.figure(f'  ... by {mode}', ' '.join(f'{v * 1e3:.0f}' for v in values) + ' ms')
    report.figure('node threads after each round', ' '.join(map(str, threads_after)))
    report.resources(ready, end, peak)
    report.attach('node log', logged['log'])
    report.figure(
        'exit codes',
        f'node {code} (SIGINT at the end, {planner.exit_seconds:.2f} '
        f's); killed clients {sorted(set(a_codes))}; new clients '
        f'{sorted(set(b_codes))}',
    )
    report.check(
        'every new client got a feasible path',
        b_codes.count(0) == rounds * len(kinds) and not failures,
        '; '.join(failures[:3]),
    )
    report.check('infeasible paths published = 0', not bad, '; '.join(bad[0]) if bad else '')
    report.check(
        'killed clients died of SIGKILL',
        all(c == -9 for c in a_codes) and len(a_codes) == rounds * len(kinds),
        str(sorted(set(a_codes))),
    )
    report.node_health(alive, logged, code, ended_once=True)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--seed', type=int, default=0)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
