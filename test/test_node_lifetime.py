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
The node process from start to exit, over real Fast DDS, each test with a node of its own.

- a stop signal (SIGINT, SIGTERM, SIGHUP) at any moment of the start-up, or a second one
  during the shutdown, ends the node with exit 0 and no traceback;
- every get_plan and set request that reached the node is answered before it exits;
- a params file beyond the limit is refused before rcl parses it;
- an echoed string (a goal's frame_id) is cut in the log and on ~/status;
- goals that DDS dropped before the node took them are counted.
"""

import contextlib
import os
import re
import signal
import time

from conftest import budget, EVERY_ITERATION
from geometry_msgs.msg import PoseStamped
from grkoa_msgs_py import contract
from grkoa_planner.limits import ECHO_LIMIT
from grkoa_planner.resources import config_path
from grkoa_planner.ros import lifetime
from grkoa_planner.ros.client import PlannerClient, pose
from grkoa_planner.ros.launching import NodeProcess, wait_until
from nav_msgs.srv import GetPlan
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

GOAL = (94.0, 89.0, 150.0)
ENDLESS = '10000000'


@contextlib.contextmanager
def own_node(ros_domain, ns, *args):
    """Run a planner process in namespace ``ns``; yield it and a client of it."""
    with NodeProcess(
        ['-r', f'__ns:=/{ns}', '-p', 'planner.seed:=7', *EVERY_ITERATION, *args]
    ) as proc:
        c = PlannerClient(ros_domain, namespace=ns)
        try:
            assert c.wait_for_planner(), proc.log()
            yield proc, c
        finally:
            c.close()


def _caught(pid: int):
    """Return the signals among SIGHUP, SIGINT, SIGTERM that the process handles (SigCgt)."""
    try:
        with open(f'/proc/{pid}/status', encoding='ascii') as fh:
            for line in fh:
                if line.startswith('SigCgt:'):
                    mask = int(line.split()[1], 16)
                    return {s for s in lifetime.STOP_SIGNALS if mask >> (int(s) - 1) & 1}
    except OSError:
        return None
    return set()


def _no_traceback(log: str) -> bool:
    return 'Traceback' not in log and 'KeyboardInterrupt' not in log


# ---- signals at any moment ------------------------------------------------------------------
@pytest.mark.parametrize(
    'sig, moment',
    [
        (signal.SIGINT, 0.15),
        (signal.SIGINT, 0.4),
        (signal.SIGTERM, 0.3),
        (signal.SIGTERM, 0.6),
        (signal.SIGHUP, 0.3),
    ],
)
def test_a_stop_signal_during_the_start_up_exits_0_without_a_traceback(ros_domain, sig, moment):
    # The moment counts from the interpreter's own SIGINT handler (Python is up and runs
    # its site hooks); the node's first line takes hold of the stop signals a few tens of
    # ms later, and its imports, rclpy.init and set-up take a second or more after that.
    # The signal waits for that hold, so that a slow machine does not send it while the
    # interpreter is still starting, which no Python code can guard. (A node that never
    # takes hold still fails, when the wait ends. It was 1 s, and a fresh clone's CI beside
    # three more workers once sent SIGTERM before the hold: -15.)
    with NodeProcess(['-r', '__ns:=/early'], fork=False) as proc:  # the real start-up
        assert wait_until(
            lambda: signal.SIGINT in (_caught(proc.pid) or {signal.SIGINT}), 30.0, period=0.002
        )
        t0 = time.monotonic()
        wait_until(lambda: time.monotonic() - t0 >= moment, moment + 1.0, period=0.002)
        wait_until(
            lambda: (
                (_caught(proc.pid) or set(lifetime.STOP_SIGNALS)) >= set(lifetime.STOP_SIGNALS)
            ),
            budget(10.0),
            period=0.002,
        )
        proc.signal(sig)
        code = proc.wait(60.0)
        log = proc.log()
    assert code == 0, log
    assert _no_traceback(log), log


def test_sighup_shuts_the_node_down_in_order_and_answers_a_waiting_caller(ros_domain):
    with own_node(ros_domain, 'hup', '-p', f'planner.iterations:={ENDLESS}') as (proc, c):
        since = c.mark()
        future = c.get_plan_client.call_async(GetPlan.Request(goal=pose(GOAL)))
        assert c.wait_status(lambda s: s['state'] == 'planning', since, 30.0)
        proc.signal(signal.SIGHUP)
        assert wait_until(future.done, 30.0), proc.log()
        assert len(future.result().plan.poses) == 0
        code = proc.wait(30.0)
        log = proc.log()
    assert code == 0, log
    assert 'abandoned: shutting down' in log and _no_traceback(log), log


def test_more_signals_during_the_shutdown_change_nothing(ros_domain):
    with own_node(ros_domain, 'again', '-p', f'planner.iterations:={ENDLESS}') as (proc, c):
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(lambda s: s['state'] == 'planning', since, 30.0)
        c.close()
        # A SIGINT, then SIGINTs and SIGTERMs: six at once (the shutdown takes a quarter
        # of a second at least, so these land in it however slow this process is), then
        # one every 10 ms until the process is gone: some land in the last steps of the exit.
        sent = 0
        while proc.alive() and sent < 3000:
            proc.signal(signal.SIGINT if sent % 2 == 0 else signal.SIGTERM)
            sent += 1
            if sent > 5:
                time.sleep(0.01)
        code = proc.wait(30.0)
        log = proc.log()
    assert sent > 5, 'the node exited before a second signal could be sent'
    assert code == 0, log
    assert _no_traceback(log), log


# ---- every request that reached the node is answered --------------------------------------
def _introduce(clients, request_of, timeout=60.0):
    """Have each client answered once, so that the node has matched its response reader."""
    pending = {}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for cl in clients:
            f = pending.get(cl)
            if f is not None and f.done():
                continue
            if f is None or time.monotonic() - f.sent > 2.0:
                if f is not None:
                    cl.remove_pending_request(f)
                pending[cl] = cl.call_async(request_of(cl))
                pending[cl].sent = time.monotonic()
        if all(f.done() for f in pending.values()) and len(pending) == len(clients):
            return True
        time.sleep(0.05)
    return False


def test_get_plan_and_set_requests_pending_at_sigint_are_all_answered(ros_domain):
    n_plans, n_sets = 40, 6
    with own_node(ros_domain, 'drain', '-p', f'planner.iterations:={ENDLESS}') as (proc, c):
        # Each caller a client of its own (as separate programs would be), with the
        # service's depth: rclpy's default of 10 loses answers to a crowd of callers even
        # while the node lives, since every client sees every answer of the service.
        plans = [
            c.node.create_client(
                GetPlan, c.name(contract.GET_PLAN_SERVICE), qos_profile=contract.GET_PLAN_QOS
            )
            for _ in range(n_plans)
        ]
        sets = [
            c.node.create_client(SetParameters, c.name('~/set_parameters')) for _ in range(n_sets)
        ]
        assert wait_until(lambda: all(x.service_is_ready() for x in plans + sets), 30.0)
        assert _introduce(
            plans + sets,
            lambda x: (
                GetPlan.Request(goal=pose((0.0, 0.0, 0.0), 'introduce'))
                if x.srv_type is GetPlan
                else SetParameters.Request()
            ),
        )
        since = c.mark()
        c.publish_goal(GOAL)
        assert c.wait_status(lambda s: s['state'] == 'planning', since, 30.0)
        futures = [
            x.call_async(GetPlan.Request(start=PoseStamped(), goal=pose(GOAL))) for x in plans
        ]
        set_futures = [
            x.call_async(
                SetParameters.Request(
                    parameters=[
                        Parameter(
                            'planner.iterations', value=int(ENDLESS) - 1 - k
                        ).to_parameter_msg()
                    ]
                )
            )
            for k, x in enumerate(sets)
        ]
        proc.signal(signal.SIGINT)  # at once: requests are in every state
        code = proc.wait(30.0)
        wait_until(lambda: all(f.done() for f in futures + set_futures), 30.0)
        log = proc.log()
        answered = sum(f.done() for f in futures)
        set_answered = [f.result().results[0] for f in set_futures if f.done()]
    assert code == 0, log
    assert answered == n_plans, f'{answered} of {n_plans} get_plan calls answered\n{log}'
    assert len(set_answered) == n_sets, f'{len(set_answered)} of {n_sets} sets answered'
    for result in set_answered:
        assert result.successful or 'the node is shutting down' in result.reason, result


# ---- params files ---------------------------------------------------------------------------
def test_a_params_file_beyond_the_limit_is_refused_before_rcl_reads_it(ros_domain, tmp_path):
    with open(config_path('complex_forest.yaml'), encoding='utf-8') as fh:
        forest = fh.read()
    # The forest plus a long list of an unknown key: small in bytes, long for rcl.
    n = lifetime.PARAMS_ITEMS_LIMIT + 1000
    path = tmp_path / 'long.yaml'
    path.write_text(forest + '    padding: [' + ', '.join(['1.5'] * n) + ']\n')
    assert os.path.getsize(path) < lifetime.PARAMS_FILE_LIMIT
    items = lifetime.count_items(path.read_text())
    with NodeProcess(['-r', '__ns:=/longfile', '--params-file', str(path)]) as proc:
        code = proc.wait(60.0)
        log = proc.log()
    assert code == 1, log
    fatal = [line for line in log.splitlines() if line.startswith('[FATAL]')]
    assert len(fatal) == 1, log
    assert f"'{path}'" in fatal[0] and f'holds {items} list items' in fatal[0], fatal[0]
    assert f'limit of {lifetime.PARAMS_ITEMS_LIMIT}' in fatal[0], fatal[0]
    assert _no_traceback(log) and 'ready:' not in log


def test_a_params_file_over_the_byte_limit_is_refused_naming_its_size(ros_domain, tmp_path):
    path = tmp_path / 'big.yaml'
    with open(config_path('complex_forest.yaml'), encoding='utf-8') as fh:
        path.write_text(fh.read() + '    note: "' + 'x' * lifetime.PARAMS_FILE_LIMIT + '"\n')
    size = os.path.getsize(path)
    with NodeProcess(['-r', '__ns:=/bigfile2', '--params-file', str(path)]) as proc:
        code = proc.wait(60.0)
        log = proc.log()
    assert code == 1, log
    assert f"'{path}' is {size} bytes" in log, log
    assert f'limit of {lifetime.PARAMS_FILE_LIMIT} bytes' in log and _no_traceback(log)


# ---- echoed strings are cut ---------------------------------------------------------------
def test_a_huge_frame_id_is_cut_in_the_log_and_on_status(ros_domain):
    with own_node(ros_domain, 'echo') as (proc, c):
        size0 = os.path.getsize(proc.log_path)
        since = c.mark()
        for _ in range(5):
            c.publish_goal(GOAL, frame_id='f' * 10**6)
        assert wait_until(
            lambda: (
                sum(
                    s['state'] == 'rejected' and s['code'] == 'BAD_FRAME'
                    for s in c.statuses_since(since)
                )
                >= 1
            ),
            30.0,
        )
        refused = [s for s in c.statuses_since(since) if s['state'] == 'rejected']
        assert proc.wait_log('goal_pose refused', 10.0)
        time.sleep(0.5)  # the other refusals, if they came
        grown = os.path.getsize(proc.log_path) - size0
    for s in refused:
        reason = s['reason']
        assert '(1000000 characters)' in reason and len(reason) < 400, reason[:300]
        assert len(s['frame_id']) <= ECHO_LIMIT + 40, len(s['frame_id'])
    assert grown < 20000, f'the log grew by {grown} bytes for 5 refusals'


# ---- goals dropped before the node took them ----------------------------------------------
def test_every_goal_of_a_flood_is_logged_or_counted_as_dropped(ros_domain):
    n = 3000
    with own_node(ros_domain, 'flood') as (proc, c):
        since = c.mark()
        for _ in range(n):  # as fast as rclpy publishes
            c.publish_goal(GOAL)
        counts = {}

        def settled() -> bool:
            # Every goal taken or counted, and the last one taken has succeeded.
            log = proc.log()
            taken = re.findall(r'\]: request (\d+) \(goal_pose\):', log)
            counts['taken'] = len(taken)
            counts['dropped'] = sum(
                int(k) for k in re.findall(r'\]: (\d+) goals dropped unplanned', log)
            )
            counts['last'] = int(taken[-1]) if taken else -1
            return (
                counts['taken'] + counts['dropped'] >= n - contract.POSE_QOS.depth
                and f'request {counts["last"]} succeeded' in log
            )

        assert wait_until(settled, 120.0, period=0.2), (counts, proc.log_tail())
        last = c.wait_status(
            lambda s: s['request_id'] == counts['last'] and s['state'] == 'succeeded', since, 30.0
        )
    # The first goals pushed out before the node took one have no number to compare with.
    assert counts['taken'] + counts['dropped'] <= n, counts
    assert last is not None and last['goals_dropped'] == counts['dropped'], (last, counts)
