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
grkoa_planner.ros.launching and the names of grkoa_planner.ros.client, without the planner.

The process tests run small Python programs in place of the node, so that each behaviour
(a signal to the group, SIGKILL after an ignored SIGINT, an early exit) is certain.
"""

import os
import re
import signal
import socket
import sys

from conftest import budget
from grkoa_planner.ros import launching
from grkoa_planner.ros.launching import (
    domain_environment,
    LaunchError,
    NodeProcess,
    pick_domain_id,
    select_domain,
    use_private_domain,
)
import pytest

PY = [sys.executable, '-c']


def _program(source):
    """Return a NodeProcess command that runs ``source`` (given --ros-args as argv[1])."""
    return PY + [source]


# ---- domains --------------------------------------------------------------------------------
def test_pick_domain_id_skips_excluded_ids_and_ids_whose_ports_are_bound():
    first = pick_domain_id()
    assert first in launching.DOMAIN_IDS
    assert pick_domain_id([first]) != first
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(('0.0.0.0', 7400 + 250 * first))  # as a participant in that domain does
        assert pick_domain_id() != first


def test_pick_domain_id_fails_when_every_id_is_taken():
    with pytest.raises(LaunchError):
        pick_domain_id(list(launching.DOMAIN_IDS))


def test_select_domain_prefers_the_given_id_then_maybe_the_callers(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    assert select_domain(12) == 12
    assert select_domain(reuse_ambient=True) == 7
    chosen = select_domain()
    assert chosen != 7 and chosen in launching.DOMAIN_IDS
    monkeypatch.delenv('ROS_DOMAIN_ID')
    assert select_domain(reuse_ambient=True) in launching.DOMAIN_IDS


def test_use_private_domain_sets_localhost_discovery(monkeypatch):
    for key in domain_environment(0):
        monkeypatch.delenv(key, raising=False)
    domain = use_private_domain(33)
    assert domain == 33
    assert os.environ['ROS_DOMAIN_ID'] == '33'
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


# ---- the process ----------------------------------------------------------------------------
def test_log_lines_are_waited_for_and_read_incrementally():
    with NodeProcess(
        command=_program(
            'import time\nprint("one", flush=True)\ntime.sleep(0.3)\nprint("ready: two")\n'
            'time.sleep(30)'
        )
    ) as proc:
        assert proc.wait_log('ready:', 10.0)
        assert proc.new_lines() == ['one', 'ready: two']
        assert proc.new_lines() == []
        assert proc.wait_line('never', 0.1) is None
        log = proc.log_path
    assert not os.path.exists(log)  # a temporary log goes with the process


def test_wait_log_gives_up_when_the_process_ends_without_the_text():
    with NodeProcess(command=_program('import sys\nprint("bye")\nsys.exit(3)')) as proc:
        assert not proc.wait_log('ready:', 30.0)
        assert proc.wait(5.0) == 3 and not proc.alive()
        with pytest.raises(LaunchError, match='exited with code 3'):
            proc.check_alive()


def test_signal_goes_to_the_whole_process_group(tmp_path):
    # The program starts a child of its own; Ctrl-C in a terminal would reach both.
    marker = tmp_path / 'child_got_sigterm'
    child = (
        'import signal, sys, time\n'
        f'signal.signal(signal.SIGTERM, lambda *a: (open({str(marker)!r}, "w").close(), '
        'sys.exit(0)))\nprint("child up", flush=True)\ntime.sleep(30)'
    )
    parent = (
        'import subprocess, sys, time\n'
        f'c = subprocess.Popen([sys.executable, "-c", {child!r}])\n'
        'time.sleep(30)'
    )
    with NodeProcess(command=_program(parent)) as proc:
        assert proc.wait_log('child up', 20.0), proc.log()
        proc.signal(signal.SIGTERM)
        assert proc.wait(10.0) == -signal.SIGTERM
        assert launching.wait_until(marker.exists, 10.0)


def test_stop_interrupts_and_reports_the_exit_code(tmp_path):
    log = tmp_path / 'node.log'
    proc = NodeProcess(
        log_path=str(log),
        command=_program(
            'import sys, time\ntry:\n    print("up", flush=True)\n    time.sleep(30)\n'
            'except KeyboardInterrupt:\n    sys.exit(0)'
        ),
    )  # "up": SIGINT is handled
    assert proc.wait_log('up', 20.0)
    assert proc.stop() == 0 and not proc.killed
    assert proc.close() == 0
    assert log.read_text() == 'up\n'  # a log the caller named is kept


def test_stop_kills_a_process_that_ignores_sigint():
    with NodeProcess(
        command=_program(
            'import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n'
            'print("up", flush=True)\ntime.sleep(30)'
        )
    ) as proc:
        assert proc.wait_log('up', 20.0)
        assert proc.stop(timeout=0.5) == -signal.SIGKILL
        assert proc.killed and not proc.alive()


# ---- the client's names ---------------------------------------------------------------------
@pytest.mark.ros
def test_the_client_expands_the_planners_private_names_by_rclpys_rules(ros_domain):
    from grkoa_planner.ros.client import PlannerClient

    with PlannerClient(ros_domain, namespace='uav1/') as client:
        assert client.name('~/status') == '/uav1/grkoa_planner/status'
        assert client.name('planned_path') == '/uav1/planned_path'
        assert client.name('/map') == '/map'
    with PlannerClient(ros_domain, node_name='other') as client:
        assert client.name('~/get_plan') == '/other/get_plan'
        assert client.name('goal_pose') == '/goal_pose'


def test_a_client_that_finds_no_planner_says_what_it_missed(ros_domain):
    from grkoa_planner.ros.client import PlannerClient

    with PlannerClient(ros_domain, namespace='nobody_here') as client:
        assert client.not_ready == ''
        ready = client.readiness()
        assert 'goal subscriber' in ready and not any(ready.values())
        assert not client.wait_for_planner(0.2)
        assert re.match(r'not matched within [0-9.]+ s: goal subscriber, ', client.not_ready)
        assert 'service /nobody_here/grkoa_planner/get_plan' in client.not_ready


# ---- a node forked from the server that has imported it -----------------------------------
@pytest.mark.ros
def test_a_forked_node_runs_as_its_own_process_with_the_given_environment(ros_domain, monkeypatch):
    from grkoa_planner.ros.client import PlannerClient

    # The node's logger reads this variable when rclpy starts, in the child.
    env = dict(os.environ, RCUTILS_CONSOLE_OUTPUT_FORMAT='forked: {message}')
    config = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'config')
    monkeypatch.chdir(config)  # a relative params file is the caller's, as for Popen
    args = ['-r', '__ns:=/forked', '--params-file', 'simple_forest.yaml']
    with NodeProcess(args, env=env, fork=True) as proc:
        assert proc.forked
        assert proc.wait_log('forked: ready:', 60.0), proc.log()
        assert 'ready: 5 hills, 0 threats' in proc.log(), proc.log()  # the simple forest
        assert os.getpgid(proc.pid) == proc.pid  # a process group of its own
        with open(f'/proc/{proc.pid}/status', encoding='ascii') as fh:
            parent = int(next(line for line in fh if line.startswith('PPid:')).split()[1])
        assert parent == launching._server.pid  # forked by the server, not by us
        with PlannerClient(ros_domain, namespace='forked') as client:  # in our domain
            assert client.wait_for_planner(), proc.log()
        assert proc.stop() == 0 and not proc.killed
        assert 'Traceback' not in proc.log(), proc.log()


@pytest.mark.ros
@pytest.mark.parametrize(
    'args, code',
    [(['-p', 'planner.algorithm:=nope'], 1), (['--no-such-ros-option'], 2)],
    ids=['invalid parameter', 'bad ros args'],
)
def test_a_forked_node_exits_with_the_code_an_interpreter_gives(ros_domain, args, code):
    with NodeProcess(args, fork=False) as started, NodeProcess(args, fork=True) as forked:
        assert started.wait(60.0) == code, started.log()
        assert forked.wait(60.0) == code, forked.log()
        # the same refusal, word for word, after the time stamps
        assert started.log().split(']: ')[-1] == forked.log().split(']: ')[-1]


def _gone(pid: int) -> bool:
    """Whether ``pid`` has ended (no such process, or a zombie left for init to reap)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as fh:
            return fh.read().rsplit(')', 1)[1].split()[0] in ('Z', 'X')
    except OSError:
        return True


@pytest.mark.ros
def test_the_fork_servers_end_is_its_nodes_end(ros_domain):
    with NodeProcess(['-r', '__ns:=/orphan'], fork=True) as proc:
        assert proc.wait_log('ready:', 60.0), proc.log()
        server = launching._server
        server.kill()
        server.wait(10.0)
        assert proc.wait(10.0) is not None  # PDEATHSIG: the node does not outlive it
        assert not proc.alive()
        # The handle only knows the server has gone; the process itself must be gone too.
        assert launching.wait_until(lambda: _gone(proc.pid), 10.0), f'node {proc.pid} lives'
    with NodeProcess(['-r', '__ns:=/after'], fork=True) as proc:  # a new server
        assert launching._server is not server
        assert proc.wait_log('ready:', 60.0), proc.log()


def _dds_segments(pid):
    """Return the Fast DDS shared-memory segments (not ports) that process ``pid`` maps."""
    with open(f'/proc/{pid}/maps', encoding='utf-8') as fh:
        paths = {line.split()[-1] for line in fh if '/dev/shm/fastrtps_' in line}
    return {p for p in paths if re.fullmatch(r'/dev/shm/fastrtps_[0-9a-f]{16}', p)}


@pytest.mark.ros
def test_a_forked_node_that_exits_leaves_no_shared_memory_behind(ros_domain):
    # A forked child ends without the interpreter's exit; its DDS participant's segment
    # must go all the same, or every forked node leaves one in /dev/shm (RAM).
    # It maps the segments of the participants it hears as well: those that were there
    # before it started are not its own.
    before = {f'/dev/shm/{name}' for name in os.listdir('/dev/shm')}
    with NodeProcess(['-r', '__ns:=/shm'], fork=True) as proc:
        assert proc.wait_log('ready:', 60.0), proc.log()
        own = _dds_segments(proc.pid) - before
        assert own, 'the node owns no Fast DDS segment: is shared memory in use?'
        assert proc.stop(budget(10.0)) == 0, proc.log()
    assert launching.wait_until(lambda: not any(map(os.path.exists, own)), budget(5.0)), own


@pytest.mark.ros
def test_an_environment_that_changes_the_interpreter_gets_an_interpreter(ros_domain, tmp_path):
    launching._start_server()
    same = dict(os.environ, RCUTILS_CONSOLE_OUTPUT_FORMAT='{message}')
    other = dict(os.environ, PYTHONPATH=str(tmp_path))
    threads = dict(os.environ, OPENBLAS_NUM_THREADS='2')
    with NodeProcess(['-p', 'planner.algorithm:=nope'], env=same, fork=True) as proc:
        assert proc.forked
    for env in (other, threads):
        with NodeProcess(['-p', 'planner.algorithm:=nope'], env=env, fork=True) as proc:
            assert not proc.forked
            assert proc.wait(60.0) == 1, proc.log()
