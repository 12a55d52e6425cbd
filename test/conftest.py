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
Fixtures shared by every test module.

The ROS tests start the node with ``grkoa_planner.ros.launching.NodeProcess`` and talk to
it through ``grkoa_planner.ros.client.PlannerClient``, as users do.
"""

import functools
import os
import signal
import time

import pytest

# The suite runs many processes at once on a few cores (xdist workers, node processes):
# OpenBLAS's threads spin while they wait for work, which doubled the CPU time of a plan
# (test_pipeline's narrow-gap test: 19.9 s of CPU with 2 threads, 9.6 s with 1, on this
# 2-core machine under load). Set before numpy is imported; inherited by every process the
# tests start. A caller's own setting is kept.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
# The suite starts about a hundred nodes: each is forked from a server that has imported
# the node once (``launching.NodeProcess``, fork mode), not a new interpreter that imports
# numpy, scipy and rclpy again (0.3 s of CPU a node instead of 2 s). The node's code, its
# arguments, environment, log, process group, signals and exit code are the same. The
# tests of the start-up itself start real interpreters (``fork=False``). A caller's own
# setting is kept: GRKOA_NODE_FORKSERVER=0 starts every node as its own interpreter.
os.environ.setdefault('GRKOA_NODE_FORKSERVER', '1')
# A suite started as a background job of a script (``bash run.sh test &``) inherits
# SIGINT and SIGQUIT ignored, as POSIX shells do for such jobs, and so would every process
# its tests start: a plain interpreter then never raises KeyboardInterrupt, and the tests
# that stop a program with SIGINT, as Ctrl-C does, failed (the stop tests of
# test_launching, test_batch and test_node_lifetime, every time). Here, in pytest's own
# process and in each worker before it starts anything, the defaults are taken back.
for _sig, _handler in (
    (signal.SIGINT, signal.default_int_handler),
    (signal.SIGQUIT, signal.SIG_DFL),
):
    if signal.getsignal(_sig) == signal.SIG_IGN:
        signal.signal(_sig, _handler)


def time_factor() -> float:
    """
    Return how much slower than an idle machine this one is now (at least 1).

    ``GRKOA_TEST_TIME_FACTOR`` when it is set; otherwise the machine's own measure, the
    1-minute load average per core, so that a busy laptop loosens the bounds by itself.
    The one knob for a slow or busy machine: every test's time limit and every bound of
    ``budget()`` is scaled by it. Assertions never time the code; the limits only stop a
    test that hangs.
    """
    value = os.environ.get('GRKOA_TEST_TIME_FACTOR', '').strip()
    if not value:
        return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))
    try:
        factor = float(value)
    except ValueError:
        raise pytest.UsageError(
            f'GRKOA_TEST_TIME_FACTOR must be a number, not {value!r}'
        ) from None
    if not factor > 0:
        raise pytest.UsageError(f'GRKOA_TEST_TIME_FACTOR must be > 0, not {factor}')
    return factor


# The node's arguments for plans that run all of planner.iterations: without them the global
# search ends at its stall (planner.stall_iterations), so a large planner.iterations no
# longer makes a long plan. For the tests of the node's mechanics (pre-emption, stops,
# signals during a plan, one ~/cost message per iteration).
EVERY_ITERATION = ('-p', 'planner.stall_iterations:=0')


def budget(seconds: float) -> float:
    """
    Return a time bound of the contract (``seconds`` on an idle machine) for this machine.

    For the few assertions on elapsed time that the node promises (an exit within 2 s of
    SIGINT, a refusal within 1 s): ``seconds * time_factor()``.
    """
    return seconds * time_factor()


def _worker() -> tuple:
    """Return (index, count) of this pytest-xdist worker; (0, 1) without xdist."""
    name = os.environ.get('PYTEST_XDIST_WORKER', '')
    count = os.environ.get('PYTEST_XDIST_WORKER_COUNT', '')
    if name.startswith('gw') and name[2:].isdigit() and count.isdigit():
        return int(name[2:]), max(1, int(count))
    return 0, 1


@pytest.fixture(scope='session')
def ros_domain():
    """
    Run the whole session in a ROS domain of its own; yield its ROS_DOMAIN_ID.

    A free id other than the caller's is set, with LOCALHOST discovery, in os.environ for
    every process the tests start, so parallel runs and other ROS users never see each
    other. Under pytest-xdist each worker is a session: worker k of n takes its id among
    those equal to k modulo n, so no two workers can choose the same one. Imported lazily:
    the ROS-free tests run without rclpy.
    """
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import domain_environment, DOMAIN_IDS, pick_domain_id

    index, count = _worker()
    others = [d for d in DOMAIN_IDS if d % count != index]
    ambient = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if ambient.isdigit():
        others.append(int(ambient))
    domain = pick_domain_id(others)
    with pytest.MonkeyPatch.context() as mp:
        for key, value in domain_environment(domain).items():
            mp.setenv(key, value)
        # DDS discovery is a time limit too: a busy machine (load average 9 here) took
        # longer than the client's 20 s to match a ready node's endpoints. The waits for
        # a node are scaled by time_factor() at the moment they start.
        for name in ('wait_for_planner', 'wait_for_lifecycle'):
            mp.setattr(PlannerClient, name, _scaled_wait(getattr(PlannerClient, name)))
        yield domain


def _scaled_wait(wait):
    """Return ``wait(self, timeout)`` with its timeout (given or default) times time_factor()."""
    from grkoa_planner.ros.client import READY_TIMEOUT  # both waits' default

    @functools.wraps(wait)
    def scaled(self, timeout: float = READY_TIMEOUT) -> bool:
        t0, ok = time.monotonic(), wait(self, timeout * time_factor())
        if not ok:  # printed: pytest shows it with the failure
            why = getattr(self, 'not_ready', '') or 'no reason recorded'
            print(f'{wait.__name__} gave up after {time.monotonic() - t0:.1f} s: {why}')
        return ok

    return scaled


def pytest_collection_modifyitems(config, items):
    """Scale every test's time limit (pytest-timeout) by ``time_factor()``."""
    factor = time_factor()
    if factor == 1.0:
        return
    default = float(config.getini('timeout') or 0)
    for item in items:
        marker = item.get_closest_marker('timeout')
        limit = float(marker.args[0]) if marker and marker.args else default
        if limit:
            item.add_marker(pytest.mark.timeout(limit * factor))
