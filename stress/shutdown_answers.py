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
Shutdown answers: every service request that reached the node is answered before it exits.

Each run starts a fresh node on an endless plan, then fires a burst of ``--callers``
``~/get_plan`` calls, each from a service client of its own with rclpy's default QoS (as
``ros2 service call`` makes one), and ``--sets`` SetParameters requests, and sends SIGINT
``--delay`` seconds after the burst left. Each client has had one call answered before
(a refused goal, an empty set), so the node knows it. Requests are then in every state: in DDS not
yet taken, taken and queued, planning, answered BUSY. A call counts as answered when its
response reaches the caller within ``--wait`` seconds of the node's exit.

    .venv/bin/python -m stress.shutdown_answers [--runs 5] [--callers 136] [--sets 8]
        [--delay 0.0] [--wait 10]
"""

import argparse
import sys
import time

from geometry_msgs.msg import PoseStamped
from grkoa_planner.ros.client import pose
from grkoa_planner.ros.launching import wait_until
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_services_default, QoSProfile
from stress.common import CONFIG, Session
from stress.figures import environment_figure, log_counts, Report, script_main

ENDLESS = 10_000_000


def _introduce(plan_clients, set_clients, timeout: float) -> bool:
    """
    Have every client answered once (a refused goal, an empty set), so the node knows it.

    A client's own side matches first: the node's side may learn of its response reader
    later, and rmw drops a response to a reader it has not matched within 100 ms. A
    request without an answer after 2 s is sent again.
    """
    deadline = time.monotonic() + timeout
    pending = dict.fromkeys(plan_clients + set_clients)
    while pending and time.monotonic() < deadline:
        for c in list(pending):
            f = pending[c]
            if f is not None and f.done():
                del pending[c]
            elif f is None or time.monotonic() - f.sent > 2.0:
                if f is not None:
                    c.remove_pending_request(f)
                f = c.call_async(
                    GetPlan.Request(goal=pose((0.0, 0.0, 0.0), 'introduce'))
                    if c.srv_type is GetPlan
                    else SetParameters.Request()
                )
                f.sent = time.monotonic()
                pending[c] = f
        time.sleep(0.05)
    return not pending


def _one_run(
    session,
    k: int,
    callers: int,
    sets: int,
    delay: float,
    wait: float,
    sig: int = 2,
    depth: int = 0,
) -> dict:
    ns = f'{session.namespace or "answers"}_{k}'
    planner = session.start_planner({'planner.iterations': ENDLESS}, namespace=ns)
    observer = session.observer(namespace=ns, name=f'grkoa_stress_answers_{k}')
    row = {'error': ''}
    try:
        if not planner.wait_ready(30.0) or not observer.wait_for_planner(30.0):
            row['error'] = 'the node did not come up'
            return row
        node = observer.node
        qos = QoSProfile(depth=depth) if depth else qos_profile_services_default
        plan_clients = [
            node.create_client(GetPlan, observer.name('~/get_plan'), qos_profile=qos)
            for _ in range(callers)
        ]
        set_clients = [
            node.create_client(SetParameters, observer.name('~/set_parameters'))
            for _ in range(sets)
        ]
        if not wait_until(
            lambda: all(c.service_is_ready() for c in plan_clients + set_clients), 30.0
        ) or not _introduce(plan_clients, set_clients, 60.0):
            row['error'] = 'the service clients did not match'
            return row
        since = observer.mark()
        observer.publish_goal(np.array(session.world.params['goal'], dtype=float))
        if observer.wait_status(lambda s: s['state'] == 'planning', since, 10.0) is None:
            row['error'] = 'no plan started'
            return row
        futures = [
            c.call_async(
                GetPlan.Request(start=PoseStamped(), goal=pose(session.world.params['goal']))
            )
            for c in plan_clients
        ]
        set_futures = [
            c.call_async(
                SetParameters.Request(
                    parameters=[
                        Parameter('planner.iterations', value=ENDLESS - 1 - j).to_parameter_msg()
                    ]
                )
            )
            for j, c in enumerate(set_clients)
        ]
        time.sleep(delay)
        row['answered_before'] = sum(f.done() for f in futures + set_futures)
        t0 = time.monotonic()
        if sig:
            planner.signal(sig)
            row['code'] = planner.wait_exit(30.0)
            row['exit_seconds'] = time.monotonic() - t0
        wait_until(lambda: all(f.done() for f in futures + set_futures), wait)
        if not sig:  # the control: the same burst, no signal
            planner.signal(2)
            row['code'] = planner.wait_exit(30.0)
            row['exit_seconds'] = time.monotonic() - t0
        row['get_plan'] = sum(f.done() for f in futures)
        row['sets'] = sum(f.done() for f in set_futures)
        row['sets_refused'] = sum(
            f.done() and not f.result().results[0].successful for f in set_futures
        )
    finally:
        observer.close()
        session.observers.remove(observer)
        planner.stop()
    counts = log_counts(planner.log())
    row['tracebacks'], row['errors'] = counts['tracebacks'], counts['errors']
    if row.get('code') != 0 or row['tracebacks']:
        row['log'] = planner.log()
    planner.close()
    session.planners.remove(planner)
    return row


def run(
    runs: int = 5,
    callers: int = 136,
    sets: int = 8,
    delay: float = 0.0,
    wait: float = 10.0,
    sig: int = 2,
    depth: int = 0,
    domain=None,
    namespace: str = '',
    config: str = CONFIG,
) -> Report:
    report = Report(
        'shutdown_answers',
        f'{callers} get_plan callers and {sets} set requests pending at SIGINT, {runs} runs',
    )
    rows = []
    with Session(domain, namespace, config) as session:
        environment_figure(report, session)
        report.figure('burst -> SIGINT', f'{delay:g} s; answers awaited {wait:g} s after exit')
        for k in range(runs):
            rows.append(_one_run(session, k, callers, sets, delay, wait, sig, depth))
    done = [r for r in rows if not r['error']]
    plan_answered = sum(r['get_plan'] for r in done)
    set_answered = sum(r['sets'] for r in done)
    report.figure('get_plan answered', f'{plan_answered} of {callers * len(done)}')
    report.figure(
        'set requests answered',
        f'{set_answered} of {sets * len(done)} ({sum(r["sets_refused"] for r in done)} refused)',
    )
    report.figure('answered before the signal', sum(r['answered_before'] for r in done))
    secs = [r['exit_seconds'] for r in done if r.get('code') is not None]
    report.figure(
        'signal -> exit',
        f'median {np.median(secs):.2f} s, max {max(secs):.2f} s' if secs else 'n/a',
    )
    report.figure('exit codes', sorted({str(r.get('code')) for r in done}))
    for k, r in enumerate(rows):
        if 'log' in r:
            report.attach(f'node log of run {k}', r['log'])
    report.check(
        'every run reached a plan',
        len(done) == len(rows),
        '; '.join(r['error'] for r in rows if r['error']),
    )
    report.check(
        'every get_plan call answered',
        plan_answered == callers * len(done),
        f'{callers * len(done) - plan_answered} never answered',
    )
    report.check(
        'every set request answered',
        set_answered == sets * len(done),
        f'{sets * len(done) - set_answered} never answered',
    )
    report.check('exit code 0 every time', all(r.get('code') == 0 for r in done))
    report.check('no traceback', all(r['tracebacks'] == 0 for r in done))
    return report


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--callers', type=int, default=136)
    parser.add_argument('--sets', type=int, default=8)
    parser.add_argument(
        '--delay', type=float, default=0.0, help='seconds between the burst and SIGINT'
    )
    parser.add_argument(
        '--wait', type=float, default=10.0, help='seconds to wait for answers after the exit'
    )
    parser.add_argument(
        '--signal',
        dest='sig',
        type=int,
        default=2,
        help='the signal; 0: none (the control: answers of a live node)',
    )
    parser.add_argument(
        '--depth',
        type=int,
        default=0,
        help="the get_plan clients' history depth; 0: rclpy's default (10)",
    )
    parser.add_argument(
        '--domain', type=int, default=None, help='ROS_DOMAIN_ID (default: a free one)'
    )
    return script_main(run, parser, argv)


if __name__ == '__main__':
    sys.exit(main())
