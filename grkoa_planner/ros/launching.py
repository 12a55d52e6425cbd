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
The planner node as a process of its own, in a ROS domain of its own.

- ``select_domain`` / ``domain_environment`` / ``use_private_domain``: a ROS_DOMAIN_ID
  whose discovery ports are free, with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so that
  parallel runs and other ROS users on the machine never see each other.
- ``NodeProcess``: ``python -m grkoa_planner.node --ros-args ...`` with its output in a log
  file; wait for a log line, send a signal to its process group (as Ctrl-C in a terminal
  does), stop it (SIGINT, then SIGKILL; always reaped). A context manager; killed by the
  kernel if the process that started it dies.
- ``wait_until``: poll a predicate until it holds or a timeout passes.

Used by the demo, the tests and the stress suite; ``client.PlannerClient`` talks to it.
"""

import contextlib
import ctypes
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import Callable, Dict, List, Mapping, Optional, Sequence

NODE_MODULE = 'grkoa_planner.node'
STOP_TIMEOUT = 5.0  # SIGINT -> exit, before SIGKILL
DOMAIN_IDS = range(1, 101)  # the ids tried; 0 (everyone's default) is left alone
_PR_SET_PDEATHSIG = 1


class LaunchError(RuntimeError):
    """The node process could not be started, did not start, or ended early."""


# ---- a domain of our own ------------------------------------------------------------------
def _port_free(port: int) -> bool:
    for host in ('127.0.0.1', '0.0.0.0'):
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind((host, port))
            except OSError:
                return False
    return True


def _ambient_domain() -> Optional[int]:
    value = os.environ.get('ROS_DOMAIN_ID', '').strip()
    return int(value) if value.isdigit() else None


def pick_domain_id(exclude: Sequence[int] = ()) -> int:
    """
    Return a ROS_DOMAIN_ID in 1..100, starting from one derived from the pid.

    Skipped: ``exclude`` and any id whose multicast discovery port (7400 + 250 id) or first
    unicast discovery port (7410 + 250 id) is already bound (the RTPS port mapping), i.e.
    a domain some participant on this machine is using.
    """
    start = os.getpid() % len(DOMAIN_IDS)
    for k in range(len(DOMAIN_IDS)):
        domain = DOMAIN_IDS[(start + k) % len(DOMAIN_IDS)]
        if (
            domain not in exclude
            and _port_free(7400 + 250 * domain)
            and _port_free(7410 + 250 * domain)
        ):
            return domain
    raise LaunchError(
        f'no free ROS domain id in {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1}; set ROS_DOMAIN_ID'
    )


def select_domain(domain: Optional[int] = None, reuse_ambient: bool = False) -> int:
    """
    Choose the domain to run in.

    ``domain`` if given, else the caller's ROS_DOMAIN_ID when ``reuse_ambient`` and one is
    set, else a free one (``pick_domain_id``) other than the caller's.
    """
    if domain is not None:
        return int(domain)
    ambient = _ambient_domain()
    if reuse_ambient and ambient is not None:
        return ambient
    return pick_domain_id([] if ambient is None else [ambient])


def domain_environment(domain: int) -> Dict[str, str]:
    """Return the variables a process in ``domain`` needs: id, localhost discovery, logs."""
    return {
        'ROS_DOMAIN_ID': str(int(domain)),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONUNBUFFERED': '1',
        'RCUTILS_COLORIZED_OUTPUT': '0',
    }


def use_private_domain(domain: Optional[int] = None, reuse_ambient: bool = False) -> int:
    """``select_domain``, then set ``domain_environment`` in os.environ; return the id."""
    chosen = select_domain(domain, reuse_ambient)
    os.environ.update(domain_environment(chosen))
    return chosen


# ---- the node process -----------------------------------------------------------------------
def die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Ask Linux to SIGKILL this (child) process when the thread that started it dies."""
    with contextlib.suppress(Exception):
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def wait_until(predicate: Callable[[], bool], timeout: float, period: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true (True) or ``timeout`` seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() > deadline:
            return False
        time.sleep(period)


class NodeProcess:
    """
    ``python -m MODULE --ros-args ROS_ARGS`` in a session of its own, output in a log file.

    ``log_path``: where the output goes; None makes a temporary file that ``close`` (and
    the context manager) removes. ``env``: the environment (default: os.environ) with
    unbuffered, uncoloured output added.
    """

    def __init__(
        self,
        ros_args: Sequence[str] = (),
        log_path: Optional[str] = None,
        module: str = NODE_MODULE,
        env: Optional[Mapping[str, str]] = None,
        command: Optional[Sequence[str]] = None,
    ):
        self.owns_log = log_path is None
        if log_path is None:
            fd, log_path = tempfile.mkstemp(prefix='grkoa_node_', suffix='.log')
            os.close(fd)
        self.log_path = str(log_path)
        self.cmd = list(command or [sys.executable, '-m', module]) + ['--ros-args', *ros_args]
        self.killed = False
        self._offset = 0
        self._partial = ''
        environ = dict(
            os.environ if env is None else env, PYTHONUNBUFFERED='1', RCUTILS_COLORIZED_OUTPUT='0'
        )
        self._log = open(self.log_path, 'w', encoding='utf-8')
        try:
            self.proc = subprocess.Popen(
                self.cmd,
                stdout=self._log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=environ,
                start_new_session=True,
                preexec_fn=die_with_parent,
            )
        except BaseException:
            self._log.close()
            raise

    # ---- state --------------------------------------------------------------------------
    @property
    def pid(self) -> int:
        return self.proc.pid

    @property
    def returncode(self) -> Optional[int]:
        return self.proc.poll()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def check_alive(self) -> None:
        """Raise LaunchError (with the end of the log) if the process has exited."""
        if not self.alive():
            raise LaunchError(
                f'the planner node exited with code {self.proc.returncode}; '
                f'its log ({self.log_path}) ends:\n{self.log_tail()}'
            )

    # ---- the log --------------------------------------------------------------------------
    def log(self) -> str:
        """Everything the process has written so far."""
        with contextlib.suppress(OSError):
            with open(self.log_path, encoding='utf-8', errors='replace') as fh:
                return fh.read()
        return ''

    def log_tail(self, lines: int = 15) -> str:
        return '\n'.join(self.log().rstrip('\n').split('\n')[-lines:])

    def wait_log(self, text: str, timeout: float = 10.0) -> bool:
        """
        Wait until ``text`` appears anywhere in the log (True).

        False when ``timeout`` passes first, or the process ends without writing it.
        """
        wait_until(lambda: text in self.log() or not self.alive(), timeout)
        return text in self.log()

    def new_lines(self) -> List[str]:
        """Complete log lines written since the last call."""
        with open(self.log_path, encoding='utf-8', errors='replace') as fh:
            fh.seek(self._offset)
            chunk = fh.read()
            self._offset = fh.tell()
        lines = (self._partial + chunk).split('\n')
        self._partial = lines.pop()
        return lines

    def wait_line(self, text: str, timeout: float) -> Optional[str]:
        """Wait for a new log line (see ``new_lines``) containing ``text``; None on timeout."""
        found: List[str] = []

        def check():
            found.extend(line for line in self.new_lines() if text in line)
            return bool(found)

        return found[0] if wait_until(check, timeout, period=0.005) else None

    # ---- signals and the end ----------------------------------------------------------------
    def signal(self, sig: int) -> None:
        """Send ``sig`` to the node's process group, as a terminal's Ctrl-C does."""
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, sig)

    def wait(self, timeout: float) -> Optional[int]:
        """Wait for the exit; return the code, or None if still running after ``timeout``."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """
        End the node: SIGINT, then SIGKILL if it is still running ``timeout`` s later.

        ``killed`` tells whether SIGKILL was needed. Always reaps the process and closes the
        log; returns the exit code.
        """
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            if self.wait(timeout) is None:
                self.killed = True
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode

    def close(self) -> int:
        """``stop``, then remove the log if it is a temporary file of ours."""
        code = self.stop()
        if self.owns_log:
            with contextlib.suppress(OSError):
                os.unlink(self.log_path)
        return code

    def __enter__(self) -> 'NodeProcess':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def node_in_process(domain: int, namespace: str, overrides: Sequence = ()):
    """
    Run a PlannerNode in this process, its executor on a thread of its own; yield the node.

    Real rclpy over real DDS, for tests that must look inside the node while clients talk
    to it (which thread did what). ``overrides``: ``rclpy.parameter.Parameter`` values, as
    ``-p`` would give. Everything is shut down when the block ends.
    """
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from .node import PlannerNode

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = PlannerNode(context=context, namespace=namespace, parameter_overrides=list(overrides))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    done = threading.Event()

    def spin():
        while not done.is_set():
            executor.spin_once(timeout_sec=0.02)

    spinner = threading.Thread(target=spin, name='test_executor')
    spinner.start()
    try:
        yield node
    finally:
        node.shutdown()
        done.set()
        spinner.join(10.0)
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
