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
Goal flood: 2,000 valid goals at ~200 Hz from another process, in bursts.

A client process publishes the goals in ``--bursts`` bursts at ``--rate`` Hz with a pause
after each; the script's own observer counts ~/status, checks every path it receives with
the independent checker, and times each burst's last goal to its path. A plan takes longer
than 5 ms, so within a burst nearly every goal pre-empts the one before it (latest wins).

    .venv/bin/python -m stress.goal_flood [--goals 2000] [--rate 200] [--bursts 10]
"""

import argparse
import json
import os
import sys
import tempfile
import time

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


def _goals(world, rng, goals: int, bursts: int):
    """``bursts`` lists of valid goals, ``goals`` in all; distinct last goals."""
    sizes = [goals // bursts + (1 if b < goals % bursts else 0) for b in range(bursts)]
    return [[world.random_point(rng).tolist() for _ in range(n)] for n in sizes if n]


def run(
    goals: int = 2000,
    rate: float = 200.0,
    bursts: int = 10,
    pause: float = 1.0,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    overrides=None,
) -> Report:
    overrides = dict(overrides or {})
    report = Report(
        'goal_flood',
        f'{goals} goals at {rate:g} Hz in {bursts} bursts, '
        f'{pause:g} s apart, from another process',
    )
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        add_budget_figure(report, overrides, session.world)
        world = session.world
        plan = _goals(world, np.random.default_rng(seed), goals, bursts)
        sent_goals = np.array([g for b in plan for g in b])
        planner = session.start_planner(overrides)
        observer = session.observer()
        ready = warm_up(session, planner, observer)
        report.figure(
            'node at start (after one warm-up plan)',
            f'RSS {ready["rss_mb"]:.1f} MB, {ready["threads"]} threads',
        )
        since = observer.mark()
        with tempfile.NamedTemporaryFile('w', suffix='.json', delete=False) as fh:
            json.dump(plan, fh)
        try:
            flooder = session.client(
                'flood', '--goals-file', fh.name, '--rate', str(rate), '--pause', str(pause)
            )
            budget = goals / rate + len(plan) * pause + 60.0
            done = flooder.event('done', budget)
            flooder_code = flooder.wait(10.0)
        finally:
            os.unlink(fh.name)
        burst_events = flooder.events_named('burst')
        latencies, answered = [], 0
        for b in burst_events:
            goal = np.array(b['last_goal'])
            msg = observer.wait_path(lambda m, g=goal: ends_at(m, g), since, 10.0)
            if msg is not None:
                answered += 1
                t = next(t for t, m in observer.paths_since(since) if m is msg)
                latencies.append(t - b['t'])
        time.sleep(1.0)  # let the last statuses arrive
        end = planner.probe()
        peak = planner.peak()
        alive = planner.alive()
        statuses = observer.statuses_since(since)
        counts = tally(statuses, source='goal_pose')
        paths = observer.paths_since(since)
        bad = []
        for _, msg in paths:
            problems = path_problems(world, msg, start=world.start)
            last = (
                np.array(
                    [
                        msg.poses[-1].pose.position.x,
                        msg.poses[-1].pose.position.y,
                        msg.poses[-1].pose.position.z,
                    ]
                )
                if msg.poses
                else None
            )
            if last is None or not np.any(np.all(np.abs(sent_goals - last) < 1e-9, axis=1)):
                problems.append('the path ends at no goal that was sent')
            if problems:
                bad.append(problems)
        code, logged = stop_and_count(planner)

    sent = done.get('sent', 0) if done else sum(b['goals'] for b in burst_events)
    rates = [b['goals'] / b['seconds'] for b in burst_events if b['seconds'] > 0]
    report.figure(
        'goals sent',
        f'{sent} (burst rates {min(rates, default=0):.0f}..'
        f'{max(rates, default=0):.0f} Hz, max lateness '
        f'{(done or {}).get("max_lateness", float("nan")) * 1e3:.1f} ms)',
    )
    report.figure(
        'goals received (~/status | node log)',
        f'{counts["received"]} | {logged["goal_accepted"] + logged["goal_refused"]}',
    )
    report.figure('goals dropped before the node took them (node log)', logged['dropped'])
    report.figure(
        'paths published (succeeded on ~/status | log)',
        f'{counts["states"].get("succeeded", 0)} | {logged["succeeded"]}',
    )
    report.figure('paths received by the observer', len(paths))
    report.figure(
        'pre-empted plans (~/status | log)',
        f'{counts["states"].get("preempted", 0)} | {logged["preempted"]} '
        f'({", ".join(f"{v} {k}" for k, v in counts["preempted"].items())})',
    )
    report.figure('failed plans (no feasible path)', counts['states'].get('failed', 0))
    report.figure('refusals by reason', counts['refusals'])
    report.figure('infeasible or malformed paths published', len(bad))
    report.figure('latency, last goal of a burst -> its path', percentiles(latencies))
    report.resources(ready, end, peak)
    report.attach('node log', logged['log'])
    report.figure(
        'exit codes',
        f'node {code} (SIGINT at the end, {planner.exit_seconds:.2f} s), flooder {flooder_code}',
    )
    report.check('infeasible paths published = 0', not bad, '; '.join(bad[0]) if bad else '')
    report.check(
        "every burst's last goal answered with its path",
        answered == len(plan) == len(burst_events),
        f'{answered}/{len(plan)}',
    )
    report.check(
        'every accepted request ended exactly once (node log)',
        not logged['unfinished'] and not logged['finished_twice'],
        f'unfinished {logged["unfinished"][:5]}, twice {logged["finished_twice"][:5]}',
    )
    # The node counts a gap between two goals of a publisher (ros/dropped.py): goals pushed
    # out of its queue before the first one it took have no number before them to compare.
    accounted = logged['goal_accepted'] + logged['goal_refused'] + logged['dropped']
    report.figure('goals in the node log or its count of dropped goals', f'{accounted} of {sent}')
    report.check(
        'every goal sent is in the node log or its count of dropped goals (but '
        'for at most a queue of 10 before the first it took)',
        sent - 10 <= accounted <= sent,
        f'{accounted} of {sent}',
    )
    report.check(
        'no goal refused (all were valid)', logged['goal_refused'] == 0, str(counts['refusals'])
    )
    report.check('node alive under the flood', alive)
    report.check(
        'no traceback or error in the node log',
        logged['tracebacks'] == 0 and logged['errors'] == 0,
        f'{logged["tracebacks"]} tracebacks, {logged["errors"]} errors',
    )
    report.check(
        'exit codes 0 (node, flooder)',
        code == 0 and flooder_code == 0,
        f'node {code}, flooder {flooder_code}',
    )
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--goals', type=int, default=2000)
    parser.add_argument('--rate', type=float, default=200.0)
    parser.add_argument('--bursts', type=int, default=10)
    parser.add_argument('--pause', type=float, default=1.0)
    parser.add_argument('--seed', type=int, default=0)
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
