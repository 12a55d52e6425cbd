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

"""``ros/lifetime.py`` and ``ros/dropped.py`` without ROS: arguments, limits, the drain."""

import os
import signal
import subprocess
import sys

from conftest import budget
from grkoa_planner.ros import lifetime
from grkoa_planner.ros.dropped import DroppedGoals
import pytest


def test_params_files_are_those_inside_ros_args():
    argv = [
        'planner',
        '--params-file',
        'not_ros.yaml',
        '--ros-args',
        '-p',
        'a:=1',
        '--params-file',
        'one.yaml',
        '--',
        'x',
        '--ros-args',
        '--params-file',
        'two.yaml',
    ]
    assert lifetime.params_files(argv) == ['one.yaml', 'two.yaml']


def test_a_file_over_the_byte_limit_is_named_with_its_size_and_the_limit(tmp_path):
    path = tmp_path / 'big.yaml'
    path.write_text('/**:\n  ros__parameters:\n    note: "' + 'x' * 2000 + '"\n')
    size = os.path.getsize(path)
    text = lifetime.check_params_files(['n', '--ros-args', '--params-file', str(path)], limit=1000)
    assert str(path) in text and f'{size} bytes' in text and 'limit of 1000 bytes' in text
    assert (
        lifetime.check_params_files(['n', '--ros-args', '--params-file', str(path)], limit=size)
        == ''
    )


def test_a_file_with_too_many_list_items_is_refused_though_small(tmp_path):
    path = tmp_path / 'long.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    a: [' + ', '.join(['1'] * 300) + ']\n'
        '    b:\n' + '    - 1\n' * 300
    )
    assert lifetime.count_items(path.read_text()) == 600
    text = lifetime.check_params_files(['n', '--ros-args', '--params-file', str(path)], items=599)
    assert '600 list items' in text and 'limit of 599' in text and str(path) in text
    assert (
        lifetime.check_params_files(['n', '--ros-args', '--params-file', str(path)], items=600)
        == ''
    )


def test_a_missing_file_is_left_to_rcl():
    assert lifetime.check_params_files(['n', '--ros-args', '--params-file', '/no/such']) == ''


def test_the_largest_world_of_the_budget_passes_the_limits():
    from grkoa_planner.limits import NODE_HILLS, NODE_THREATS
    import yaml

    n = NODE_HILLS
    params = {
        name: [123.45678901234567] * n
        for name in (
            'terrain.hills.x',
            'terrain.hills.y',
            'terrain.hills.height',
            'terrain.hills.spread_x',
            'terrain.hills.spread_y',
        )
    }
    params.update(
        {
            name: [12.345678901234567] * NODE_THREATS
            for name in ('threats.x', 'threats.y', 'threats.radius')
        }
    )
    for flow in (True, False):  # as written by hand, and as ros2 param dump writes it
        text = yaml.safe_dump({'/**': {'ros__parameters': params}}, default_flow_style=flow)
        assert len(text) <= lifetime.PARAMS_FILE_LIMIT
        assert lifetime.count_items(text) <= lifetime.PARAMS_ITEMS_LIMIT


@pytest.mark.parametrize(
    'argv, expected',
    [
        (['python', '-m', 'grkoa_planner.node', '--ros-args'], True),
        (['python', '-m', 'grkoa_planner.ros.node'], True),
        (['python', '-mgrkoa_planner.node'], True),
        (['python', '-m', 'pytest', 'grkoa_planner.node'], False),
        (['python', 'script.py', '-m', 'grkoa_planner.node'], False),
        (['python', '-X', 'importtime', '-u', '-m', 'grkoa_planner.node'], True),
        (['python', '-c', 'pass'], False),
    ],
)
def test_started_as_node_reads_the_interpreter_command_line(argv, expected):
    assert lifetime.started_as_node(argv) is expected


def test_importing_the_ros_package_elsewhere_leaves_the_signals_alone():
    code = (
        'import signal, grkoa_planner.ros; '
        'print(signal.getsignal(signal.SIGTERM) is signal.SIG_DFL, '
        'grkoa_planner.ros.lifetime.held() is None)'
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == ['True', 'True'], out.stderr


def test_the_package_imports_nothing_heavy_before_the_signals_are_held():
    code = (
        'import sys, grkoa_planner, grkoa_planner.ros; '
        "print(sorted(m for m in ('numpy', 'scipy', 'rclpy', 'yaml') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == '[]', out.stderr


class _FakeExecutor:
    """spin_once(timeout) on a fake clock: work at the given times, else the timeout."""

    def __init__(self, work_at):
        self.now = 0.0
        self.work_at = sorted(work_at)
        self.ran = []

    def clock(self):
        return self.now

    def spin_once(self, timeout):
        due = [t for t in self.work_at if t <= self.now + timeout]
        if due:
            self.now = max(self.now, due[0]) + 0.001
            self.work_at.remove(due[0])
            self.ran.append(due[0])
        else:
            self.now += timeout


def test_drain_serves_the_backlog_then_lingers_once():
    # A backlog of three, then a request at 0.2 s, within the linger: served, but the
    # linger does not start again; the one at 0.5 s comes after the exit.
    ex = _FakeExecutor([0.0, 0.001, 0.002, 0.2, 0.5])
    worked = lifetime.drain(ex.spin_once, gap=0.05, linger=0.25, bound=5.0, clock=ex.clock)
    assert worked == 4 and ex.ran == [0.0, 0.001, 0.002, 0.2]
    assert ex.now == pytest.approx(0.005 + 0.05 + 0.25, abs=0.01)


def test_drain_waits_only_a_gap_when_nothing_is_pending():
    ex = _FakeExecutor([0.2])
    assert lifetime.drain(ex.spin_once, gap=0.05, linger=0.25, bound=5.0, clock=ex.clock) == 0
    assert ex.now == pytest.approx(0.05) and ex.ran == []


def test_drain_is_bounded_however_much_keeps_coming():
    ex = _FakeExecutor([k * 0.01 for k in range(1000)])
    lifetime.drain(ex.spin_once, gap=0.05, linger=0.25, bound=1.5, clock=ex.clock)
    assert 1.5 + 0.25 <= ex.now < 1.5 + 0.25 + 0.05 and len(ex.ran) < 200


def test_dropped_goals_are_the_gaps_of_each_publisher():
    d = DroppedGoals()
    assert [d.received(s, 1) for s in (1, 2, 5, 6, 10)] == [0, 0, 2, 0, 3]
    assert d.total == 5
    # A second publisher, sending from 1: a stream of its own, no false gap.
    assert [d.received(s, 2) for s in (1, 11, 2, 15, 4)] == [0, 0, 0, 3, 1]
    assert d.total == 9
    assert d.received(None, 2) == 0 and d.total == 9


def test_dropped_goals_are_reported_at_most_once_a_period_unless_forced():
    d = DroppedGoals(period=1.0)
    d.received(1, 1)
    assert d.report(0.0) == ''  # nothing dropped yet
    d.received(5, 1)
    first = d.report(10.0)
    assert first.startswith('3 goals dropped unplanned') and '(3 since the start)' in first
    d.received(8, 1)
    assert d.report(10.5) == ''  # within the period
    assert d.report(10.6, force=True).startswith('2 goals dropped unplanned')
    assert d.report(20.0, force=True) == ''  # all said


_HOLDER = """
import sys, time
from grkoa_planner.ros import lifetime
stop = lifetime.hold_stop_signals()
print("held", flush=True)
# Python work between the handlers' runs, until the parent's storm is over (stdin closes).
import select
while not select.select([sys.stdin], [], [], 0)[0]:
    sum(range(200))
sys.stdin.read()
print("set" if stop.is_set() else "not set", flush=True)
"""


def test_a_storm_of_stop_signals_neither_hangs_nor_overflows_the_handler():
    # A stop signal that lands while the handler of the last one runs, runs a handler
    # inside it. Event.set takes a lock that is not reentrant: a nested set waited for its
    # own caller, each further signal nested one more (RecursionError, exit 1), and the
    # last one hung the main thread for good.
    child = subprocess.Popen(
        [sys.executable, '-c', _HOLDER],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == 'held'
        for k in range(60000):
            os.kill(child.pid, signal.SIGINT if k % 2 else signal.SIGTERM)
        out, err = child.communicate(timeout=budget(20.0))  # closes stdin first: the storm is over
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err[-2000:]
    assert out.strip() == 'set', (out, err[-2000:])
