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
Random-goal soak: 500 random valid start/goal pairs, one after another.

Pairs alternate between the two ways in: start_pose then goal_pose (topics), and one
~/get_plan call carrying both (a query: its answer must not appear on planned_path).
Every path received, on planned_path or as a service answer, goes through the
independent checker of ``feasibility.py``, which re-reads the scenario file and
re-checks terrain, threats and bounds densely; the planner's own
``feasible`` flag is not trusted. A pair whose best path is infeasible must end 'failed'
with nothing published.

    .venv/bin/python -m stress.random_soak [--pairs 500] [--seed 0]
"""

import argparse
import sys
import time

from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.ros.client import pose
import numpy as np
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

TERMINAL = ('succeeded', 'failed', 'preempted')
PAIR_TIMEOUT = 30.0


def _close(a, b) -> bool:
    return a is not None and np.allclose(np.asarray(a, dtype=float), b, atol=1e-9)


def _outcome(observer, since, start, goal, timeout: float):
    """Wait for the terminal (or rejected) ~/status of start -> goal; None on timeout."""

    def mine(s):
        if s['state'] == 'rejected':
            return _close(s.get('position'), goal) or _close(s.get('position'), start)
        return (
            s['state'] in TERMINAL
            and _close(s.get('goal'), goal)
            and _close(s.get('start'), start)
        )

    return observer.wait_status(mine, since, timeout)


def run(
    pairs: int = 500,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    overrides=None,
) -> Report:
    overrides = dict(overrides or {})
    report = Report(
        'random_soak',
        f'{pairs} random valid start/goal pairs, one after '
        'another, every path checked independently',
    )
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        add_budget_figure(report, overrides, session.world)
        world = session.world
        rng = np.random.default_rng(seed)
        planner = session.start_planner(overrides)
        observer = session.observer()
        ready = warm_up(session, planner, observer)
        report.figure(
            'node at start (after one warm-up plan)',
            f'RSS {ready["rss_mb"]:.1f} MB, {ready["threads"]} threads',
        )
        since_all = observer.mark()
        outcomes = {'succeeded': 0, 'failed': 0, 'preempted': 0, 'rejected': 0, 'no answer': 0}
        bad, latencies, clearances, gaps, mismatch = [], [], [], [], 0
        for i in range(pairs):
            start, goal = world.random_pair(rng)
            via = 'topics' if i % 2 == 0 else 'get_plan'
            since = observer.mark()
            t0 = time.time()
            answer = None
            if via == 'topics':
                observer.publish_start(start)
                if planner.wait_line('start set to', 5.0) is None:
                    outcomes['no answer'] += 1
                    bad.append([f'pair {i}: start_pose not acknowledged'])
                    continue
                t0 = time.time()
                observer.publish_goal(goal)
            else:
                try:
                    answer = observer.get_plan(pose(start), pose(goal), PAIR_TIMEOUT)
                    answered = time.time()
                except TimeoutError:
                    outcomes['no answer'] += 1
                    continue
            status = _outcome(observer, since, start, goal, PAIR_TIMEOUT)
            if status is None:
                outcomes['no answer'] += 1
                continue
            outcomes[status['state']] += 1
            msg = None
            if status['state'] == 'succeeded':
                if via == 'topics':
                    msg = observer.wait_path(lambda m: ends_at(m, goal), since, 10.0)
                    if msg is None:
                        bad.append([f'pair {i}: succeeded but no path on planned_path'])
                        continue
                    t = next(t for t, m in observer.paths_since(since) if m is msg)
                else:  # a query: judged by its answer, never on planned_path
                    msg, t = answer, answered
                latencies.append(t - t0)
                problems = path_problems(world, msg, start=start, goal=goal)
                if via == 'get_plan' and any(
                    ends_at(m, goal) for _, m in observer.paths_since(since)
                ):
                    problems.append('a ~/get_plan answer was published on planned_path')
                if problems:
                    bad.append([f'pair {i} {start.tolist()} -> {goal.tolist()}'] + problems)
                v = world.check(msg_to_path(msg))
                clearances.append(v.min_clearance)
                gaps.append(v.min_threat_gap)
            else:
                if answer is not None and answer.poses:
                    bad.append([f'pair {i}: {status["state"]} but ~/get_plan answered a path'])
                if any(ends_at(m, goal) for _, m in observer.paths_since(since)):
                    bad.append([f'pair {i}: {status["state"]} but a path was published'])
            if status['state'] == 'failed' and status.get('feasible') is not False:
                mismatch += 1
        time.sleep(0.5)
        end = planner.probe()
        peak = planner.peak()
        alive = planner.alive()
        statuses = observer.statuses_since(since_all)
        paths = observer.paths_since(since_all)
        # Every path that went out, not only the ones matched to a pair above.
        stray = [path_problems(world, m) for _, m in paths]
        stray = [p for p in stray if p]
        code, logged = stop_and_count(planner)

    counts = tally(statuses)
    report.figure(
        'pairs',
        f'{pairs} ({(pairs + 1) // 2} via start_pose + goal_pose, {pairs // 2} via ~/get_plan)',
    )
    report.figure(
        'requests received, goal_pose + ~/get_plan (~/status | node log)',
        f'{counts["received"]} | {logged["accepted"] + logged["goal_refused"]}',
    )
    report.figure('outcomes', outcomes)
    report.figure(
        'paths published (succeeded on ~/status | log)',
        f'{counts["states"].get("succeeded", 0)} | {logged["succeeded"]}',
    )
    report.figure('paths received on planned_path', len(paths))
    report.figure('pre-empted plans', counts['states'].get('preempted', 0))
    report.figure('refusals by reason', counts['refusals'])
    report.figure('infeasible or malformed paths published', len(bad) + len(stray))
    if clearances:
        report.figure(
            'closest approach over all paths',
            f'{min(clearances):.3f} above the terrain (clearance '
            f'{world.clearance:g}), {min(gaps):.3f} beyond a threat reach',
        )
    report.figure('latency, goal -> its path', percentiles(latencies))
    report.resources(ready, end, peak)
    report.attach('node log', logged['log'])
    report.figure('exit codes', f'node {code} (SIGINT at the end, {planner.exit_seconds:.2f} s)')
    detail = '; '.join((bad or stray)[0]) if bad or stray else ''
    report.check('infeasible paths published = 0', not bad and not stray, detail)
    report.check(
        'every pair answered',
        outcomes['no answer'] == 0,
        f'{outcomes["no answer"]} without an answer',
    )
    report.check('no valid pair refused', outcomes['rejected'] == 0, str(counts['refusals']))
    report.check('no pair pre-empted (one at a time)', outcomes['preempted'] == 0)
    report.check("a 'failed' status carries feasible=false", mismatch == 0)
    report.node_health(alive, logged, code, ended_once=True)
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--pairs', type=int, default=500)
    parser.add_argument('--seed', type=int, default=0)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
