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
Signals: SIGINT and SIGTERM at random moments during planning, 20 times each.

Each run starts a fresh node in a namespace of its own and sends it work in one of two
ways, drawn at random: one endless plan (planner.iterations = 10,000,000), or a stream of
short plans (the file's budget) with goals at ~150 Hz and ~/get_plan calls waiting,
so that the signal lands in any state: mid-iteration, publishing, answering a service,
between plans. Once the first plan is under way the script waits a random 0..0.8 s and
sends the signal. The node must exit 0 within the bound, with no traceback and nothing
but log lines on its output.

    .venv/bin/python -m stress.signals [--runs 20] [--bound 2.0] [--seed 0]
        [--modes 'endless plan,stream of plans'] [--signals SIGINT,SIGTERM,SIGHUP]
"""

import argparse
import signal
import sys
import threading
import time

from geometry_msgs.msg import PoseStamped
from grkoa_planner.ros.client import pose
from nav_msgs.srv import GetPlan
import numpy as np
from rclpy.parameter import Parameter
from stress.common import CONFIG, path_problems, Session
from stress.figures import environment_figure, log_counts, Report, script_main, tally

ENDLESS = 10_000_000
STREAM_HZ = 150.0  # keeps the executor waking up, so a signal can land anywhere in it
LOG_PREFIXES = ('[INFO]', '[WARN]', '[DEBUG]')


def _stream(observer, world, seed: int, stop: threading.Event) -> None:
    """Goals at ~150 Hz, every seventh a ~/get_plan call instead, until ``stop``."""
    rng = np.random.default_rng(seed)
    k = 0
    while not stop.wait(1.0 / STREAM_HZ):
        goal = world.random_point(rng)
        if k % 7 == 6:
            observer.get_plan_client.call_async(
                GetPlan.Request(start=PoseStamped(), goal=pose(goal))
            )
        else:
            observer.publish_goal(goal)
        k += 1


def _warm_up(planner, observer, world, mode) -> bool:
    """
    Run one short plan first, so that 'start' figures include what the first plan loads.

    The first plan touches the rest of the planner (the corridor graph, the refinement's
    buffers, numpy's and OpenBLAS's), which is not growth a long run adds. An endless-plan
    node gets the file's budget for that one plan, then its endless budget back.
    """
    endless = mode == 'endless plan'
    if endless:
        observer.set_parameters(
            Parameter('planner.iterations', value=int(world.params['planner.iterations'])),
            atomic=True,
        )
    goal = np.array(world.params['goal'], dtype=float)
    since = observer.mark()
    observer.publish_goal(goal)
    done = observer.wait_status(lambda s: s['state'] == 'succeeded', since, 30.0)
    if endless:
        observer.set_parameters(Parameter('planner.iterations', value=ENDLESS), atomic=True)
    time.sleep(0.3)
    return done is not None


def _drive(planner, observer, world, sig, mode, rng, bound, row, stop, threads) -> None:
    """Bring the node to a plan, wait a random moment, signal it; fill ``row``."""
    if not planner.wait_ready(30.0) or not observer.wait_for_planner(30.0):
        row['error'] = 'the node did not come up'
        return
    if not _warm_up(planner, observer, world, mode):
        row['error'] = 'the warm-up plan did not succeed'
        return
    row['start'] = planner.probe()
    since = observer.mark()
    observer.publish_goal(world.random_point(rng))
    if observer.wait_status(lambda s: s['state'] == 'planning', since, 10.0) is None:
        row['error'] = 'no plan started'
        return
    if mode == 'stream of plans':
        threads.append(
            threading.Thread(
                target=_stream, daemon=True, args=(observer, world, int(rng.integers(2**31)), stop)
            )
        )
        threads[-1].start()
    time.sleep(rng.uniform(0.0, 0.8))
    row['end'] = planner.probe()
    states = [s['state'] for s in observer.statuses_since(since)]
    row['state'] = states[-1] if states else '?'
    t0 = time.monotonic()
    planner.signal(sig)
    row['code'] = planner.wait_exit(bound + 5.0)
    row['seconds'] = time.monotonic() - t0
    if row['code'] is None:
        row['error'] = f'still running {bound + 5.0:g} s after the signal'


def _one_run(session, k: int, sig: int, mode: str, rng, bound: float) -> dict:
    world = session.world
    ns = f'{session.namespace or "signals"}_{k}'
    budget = ENDLESS if mode == 'endless plan' else int(world.params['planner.iterations'])
    planner = session.start_planner({'planner.iterations': budget}, namespace=ns)
    observer = session.observer(namespace=ns, name=f'grkoa_stress_signals_{k}')
    row = {'signal': signal.Signals(sig).name, 'mode': mode, 'code': None, 'seconds': None}
    stop = threading.Event()
    threads = []
    try:
        _drive(planner, observer, world, sig, mode, rng, bound, row, stop, threads)
    finally:
        stop.set()
        for t in threads:
            t.join(2.0)
        row['statuses'] = observer.statuses_since((0, 0))
        row['paths'] = [m for _, m in observer.paths_since((0, 0))]
        observer.close()
        session.observers.remove(observer)
        planner.stop()
    log = planner.log()
    counts = log_counts(log)
    row['tracebacks'], row['errors'] = counts['tracebacks'], counts['errors']
    row['stray'] = [
        line for line in log.splitlines() if line.strip() and not line.startswith(LOG_PREFIXES)
    ]
    row['abandoned'] = 'abandoned: shutting down' in log
    if row['code'] != 0 or row['tracebacks'] or row['errors'] or row.get('error') or row['stray']:
        row['log'] = log  # kept for the report: the evidence of a failure
    planner.close()
    session.planners.remove(planner)
    return row


def _sum_tallies(tallies) -> dict:
    total = {'received': 0, 'states': {}, 'refusals': {}}
    for t in tallies:
        total['received'] += t['received']
        for key in ('states', 'refusals'):
            for k, v in t[key].items():
                total[key][k] = total[key].get(k, 0) + v
    return total


def run(
    runs: int = 20,
    bound: float = 2.0,
    seed: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
    signals=(signal.SIGINT, signal.SIGTERM),
    modes=('endless plan', 'stream of plans'),
) -> Report:
    report = Report(
        'signals',
        f'{" and ".join(signal.Signals(s).name for s in signals)} at '
        f'random moments during planning, {runs} times each',
    )
    rng = np.random.default_rng(seed)
    order = [s for s in signals for _ in range(runs)]
    rng.shuffle(order)
    rows = []
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        report.figure(
            'planning budget',
            f'planner.iterations={ENDLESS} (endless plan) or '
            f'{session.world.params["planner.iterations"]} (stream of plans)',
        )
        for k, sig in enumerate(order):
            rows.append(_one_run(session, k, int(sig), str(rng.choice(modes)), rng, bound))
    report.figure(
        'runs',
        f'{len(rows)} ('
        + ', '.join(
            f'{sum(r["signal"] == signal.Signals(s).name for r in rows)} {signal.Signals(s).name}'
            for s in signals
        )
        + '; '
        + ', '.join(f'{sum(r["mode"] == m for r in rows)} {m}' for m in modes)
        + ')',
    )
    states = {}
    for r in rows:
        states[r.get('state', '?')] = states.get(r.get('state', '?'), 0) + 1
    report.figure('last ~/status state before the signal', states)
    # Request ids start again at 1 in every node: count each run, then add up.
    per_run = [r.get('statuses', []) for r in rows]
    goals = _sum_tallies([tally(st, source='goal_pose') for st in per_run])
    counts = _sum_tallies([tally(st) for st in per_run])
    bad = [
        p for r in rows for m in r.get('paths', []) for p in [path_problems(session.world, m)] if p
    ]
    report.figure('goals received (~/status, all runs)', goals['received'])
    report.figure('paths published (succeeded on ~/status)', counts['states'].get('succeeded', 0))
    report.figure('pre-empted plans', counts['states'].get('preempted', 0))
    report.figure('refusals by reason', counts['refusals'])
    report.figure('infeasible or malformed paths published', len(bad))
    report.figure('latency, last goal -> its path', 'n/a: each run ends with a signal mid-plan')
    codes = {}
    for r in rows:
        key = f'{r["signal"]}: exit {r["code"]}'
        codes[key] = codes.get(key, 0) + 1
    report.figure('exit codes', dict(sorted(codes.items())))
    secs = [r['seconds'] for r in rows if r['seconds'] is not None and r['code'] is not None]
    report.figure(
        'signal -> exit',
        f'median {np.median(secs):.2f} s, max {max(secs):.2f} s' if secs else 'n/a',
    )
    starts = [r['start'] for r in rows if r.get('start') and r.get('end')]
    ends = [r['end'] for r in rows if r.get('start') and r.get('end')]
    if starts:
        growth = [e['rss_mb'] - s['rss_mb'] for s, e in zip(starts, ends)]
        report.figure(
            'node RSS after a warm-up plan -> before the signal',
            f'{np.median([s["rss_mb"] for s in starts]):.1f} -> '
            f'{np.median([e["rss_mb"] for e in ends]):.1f} MB (medians; largest '
            f'growth in a run {max(growth):+.1f} MB)',
        )
        report.figure(
            'node threads at start -> before the signal',
            f'{sorted({s["threads"] for s in starts})} -> {sorted({e["threads"] for e in ends})}',
        )
        report.check(
            'threads constant', all(s['threads'] == e['threads'] for s, e in zip(starts, ends))
        )
        report.check('RSS growth < 20 MB', max(growth) < 20.0, f'{max(growth):+.1f} MB')
    report.figure('plans abandoned cleanly (log)', sum(r['abandoned'] for r in rows))
    for k, r in enumerate(rows):
        if 'log' in r:
            report.attach(f'node log of run {k} ({r["signal"]}, {r["mode"]})', r['log'])
    errors = [f'run {k} {r["signal"]}: {r["error"]}' for k, r in enumerate(rows) if r.get('error')]
    stray = [f'run {k} {r["signal"]}: {r["stray"][0]}' for k, r in enumerate(rows) if r['stray']]
    report.check('infeasible paths published = 0', not bad, '; '.join(bad[0]) if bad else '')
    report.check('every run reached a plan and got its signal', not errors, '; '.join(errors[:3]))
    report.check(
        'exit code 0 every time',
        all(r['code'] == 0 for r in rows),
        str(dict(sorted(codes.items()))),
    )
    report.check(
        f'exit within {bound:g} s of the signal',
        all(r['seconds'] is not None and r['seconds'] < bound for r in rows),
        f'max {max(secs):.2f} s' if secs else '',
    )
    report.check('no traceback', all(r['tracebacks'] == 0 for r in rows))
    report.check('no error line in the log', all(r['errors'] == 0 for r in rows))
    report.check('nothing but log lines on stdout/stderr', not stray, '; '.join(stray[:3]))
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--runs', type=int, default=20, help='runs per signal')
    parser.add_argument('--bound', type=float, default=2.0, help='seconds to exit')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument(
        '--signals',
        default='SIGINT,SIGTERM',
        type=lambda text: tuple(signal.Signals[n.strip()] for n in text.split(',')),
        help='comma-separated signal names (SIGHUP stops the node too)',
    )
    parser.add_argument(
        '--modes',
        default='endless plan,stream of plans',
        type=lambda text: tuple(m.strip() for m in text.split(',')),
        help="comma-separated: 'endless plan', 'stream of plans'",
    )
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
