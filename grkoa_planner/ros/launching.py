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
  kernel if the process that started it dies. With ``fork=True`` (or
  ``GRKOA_NODE_FORKSERVER=1`` in the environment) the process is forked from a server that
  has imported the node once, instead of a new
  interpreter importing numpy, scipy and rclpy again (about 1.5 s of CPU each time). What
  runs in it is the same ``python -m`` module with the same arguments, environment, log,
  process group and signals; only the imports are shared. The test suite starts about a
  hundred nodes this way.
- ``wait_until``: poll a predicate until it holds or a timeout passes.

Used by the demo, the tests and the stress suite; ``client.PlannerClient`` talks to it.
"""

import atexit
import contextlib
import ctypes
import gc
import os
import runpy
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from typing import Callable, Dict, List, Mapping, Optional, Sequence

from .. import blas

NODE_MODULE = 'grkoa_planner.node'
FORK_ENV = 'GRKOA_NODE_FORKSERVER'  # '1': NodeProcess forks the node by default
PRELOAD = ('grkoa_planner.ros.node',)  # what the fork server imports once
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


# ---- a node forked from a server that has imported it --------------------------------------
# One server per process that starts nodes: ``python -c`` that imports PRELOAD, then forks a
# child per request on a Unix socket. Single-threaded (fork and threads do not mix): one
# loop over the listening socket, SIGCHLD (through a wake-up pipe) and its stdin, whose end
# (the process that started it has gone) ends it and, by PDEATHSIG, its children. Each
# request is a connection of its own: the server answers the child's pid, then its exit
# code when it ends, as ``os.waitstatus_to_exitcode`` gives it (negative: a signal).
_INT = struct.Struct('!i')
_server_lock = threading.Lock()
_server: Optional[subprocess.Popen] = None
_server_path = ''
_server_start: Dict[str, str] = {}  # the server's start_variables


def _recv_exact(conn: socket.socket, size: int) -> bytes:
    data = b''
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            break
        data += chunk
    return data


def _start_server() -> str:
    """Start this process's fork server if it is not running; return its socket's path."""
    global _server, _server_path
    with _server_lock:
        if _server is not None and _server.poll() is None:
            return _server_path
        folder = tempfile.mkdtemp(prefix='grkoa_fork_')
        path = os.path.join(folder, 'socket')
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        listener.bind(path)
        listener.listen(64)
        env = dict(os.environ)
        try:
            server = subprocess.Popen(
                [
                    sys.executable,
                    '-c',
                    f'from grkoa_planner.ros.launching import _serve; _serve({listener.fileno()})',
                ],
                stdin=subprocess.PIPE,
                pass_fds=(listener.fileno(),),
                env=env,
            )
        finally:
            listener.close()

        def stop(server=server, folder=folder):
            with contextlib.suppress(OSError):
                server.stdin.close()
            with contextlib.suppress(subprocess.TimeoutExpired):
                server.wait(5.0)
            shutil.rmtree(folder, ignore_errors=True)

        atexit.register(stop)
        _server, _server_path = server, path
        _server_start.clear()
        _server_start.update(start_variables(env))
        return path


def start_variables(env: Mapping[str, str]) -> Dict[str, str]:
    """
    Return what in ``env`` only an interpreter's start reads: PYTHON* and the BLAS threads.

    A node forked from the server has the server's (PYTHONPATH decided what it imported);
    NodeProcess starts an interpreter instead when a node's environment asks for others.
    PYTHONUNBUFFERED is left out: the fork does what it says.
    """
    return {
        k: v
        for k, v in env.items()
        if (k.startswith('PYTHON') and k != 'PYTHONUNBUFFERED') or k in blas.VARIABLES
    }


def _forkable(env: Mapping[str, str]) -> bool:
    """Whether a node with ``env`` may be forked from the server (``start_variables``)."""
    with _server_lock:
        running = _server is not None and _server.poll() is None
        server = dict(_server_start) if running else start_variables(os.environ)
    return start_variables(env) == server


def _serve(listen_fd: int) -> None:  # pragma: no cover - the fork server's process
    """Import PRELOAD, then fork a node per request until stdin ends (see above)."""
    import importlib
    import pickle
    import selectors

    for name in PRELOAD:
        importlib.import_module(name)
    _warm()
    listener = socket.socket(fileno=listen_fd)
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C is for the test run, not us
    children: Dict[int, socket.socket] = {}
    selector = selectors.DefaultSelector()
    selector.register(listener, selectors.EVENT_READ, 'request')
    selector.register(wake_r, selectors.EVENT_READ, 'child')
    selector.register(sys.stdin.fileno(), selectors.EVENT_READ, 'parent')
    while True:
        for key, _ in selector.select():
            if key.data == 'parent' and not os.read(sys.stdin.fileno(), 4096):
                for pid in children:
                    with contextlib.suppress(ProcessLookupError):
                        os.killpg(pid, signal.SIGKILL)
                return
            if key.data == 'child':
                with contextlib.suppress(BlockingIOError):
                    os.read(wake_r, 4096)
                while children:
                    try:
                        pid, status = os.waitpid(-1, os.WNOHANG)
                    except ChildProcessError:
                        break
                    if pid == 0:
                        break
                    conn = children.pop(pid, None)
                    if conn is not None:
                        with contextlib.suppress(OSError):
                            conn.sendall(_INT.pack(os.waitstatus_to_exitcode(status)))
                        conn.close()
            if key.data == 'request':
                conn, _ = listener.accept()
                size = _recv_exact(conn, _INT.size)
                body = _recv_exact(conn, _INT.unpack(size)[0]) if len(size) == _INT.size else b''
                if not body:
                    conn.close()
                    continue
                module, args, env, log_path, cwd = pickle.loads(body)
                pid = os.fork()
                if pid == 0:
                    selector.close()
                    listener.close()
                    signal.set_wakeup_fd(-1)
                    os.close(wake_r)
                    os.close(wake_w)
                    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
                    signal.signal(signal.SIGINT, signal.default_int_handler)
                    conn.close()
                    _run_forked(module, args, env, log_path, cwd)
                children[pid] = conn
                with contextlib.suppress(OSError):
                    conn.sendall(_INT.pack(pid))


def _warm() -> None:  # pragma: no cover - the fork server's process
    """
    Do once, before any fork, the first-time work that every node repeats at start-up.

    rclpy loads a message type's C support when a node first uses the type; the Jazzy
    wheels' loader imports rosidl's IDL parser (lark) on the way. rclpy's logger finds its
    caller's module with ``inspect``, whose first look scans every loaded module (a
    quarter of a second with the node's 1100). The pipeline's compiled kernels load
    (numba, about a second of CPU). None of it needs a ROS context.
    """
    import inspect

    from rclpy.type_support import check_for_type_support

    for name, module in list(sys.modules.items()):
        if module is None or name.rsplit('.', 1)[-1] not in ('msg', 'srv', 'action'):
            continue
        for value in list(vars(module).values()):
            if isinstance(value, type) and hasattr(value, '__import_type_support__'):
                with contextlib.suppress(Exception):
                    check_for_type_support(value)
    inspect.getframeinfo(sys._getframe())
    from ..planning import kernels

    kernels.warm()  # numba's import and the kernels' load, once for every node


def _run_forked(
    module: str, args: List[str], env: Dict[str, str], log_path: str, cwd: str
) -> None:
    """Be ``python -m module *args`` in this forked child; never return."""
    code = 1
    try:
        os.setsid()  # a process group of its own, as start_new_session gives
        die_with_parent()  # the server's end is this process's end
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        fd = os.open(log_path, os.O_WRONLY | os.O_APPEND)
        for target in (1, 2):
            os.dup2(fd, target)
        os.close(fd)
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(AttributeError, ValueError):
                stream.reconfigure(line_buffering=True, write_through=True)  # unbuffered
        os.chdir(cwd)  # the caller's, as a new interpreter would have it
        os.environ.clear()
        os.environ.update(env)
        sys.argv = [module, *args]
        sys.orig_argv = [sys.executable, '-m', module, *args]
        from . import lifetime  # what importing grkoa_planner.ros does in a node's process

        if lifetime.started_as_node():
            lifetime.hold_stop_signals()
        try:
            runpy.run_module(module, run_name='__main__', alter_sys=True)
            code = 0
        except SystemExit as exc:
            if exc.code is None:
                code = 0
            elif isinstance(exc.code, int):
                code = exc.code
            else:
                print(exc.code, file=sys.stderr)
        finally:
            atexit._run_exitfuncs()  # an interpreter's exit runs them; os._exit does not
            # and it frees the objects: here those of the node, which are cycles. The
            # last of them frees the node's DDS participant, and Fast DDS then removes the
            # participant's shared-memory segment from /dev/shm.
            gc.collect()
    except BaseException:  # noqa: BLE001 - as the interpreter would: a traceback, exit 1
        import traceback

        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        # Not libc's exit: the C++ static destructors it runs (Fast DDS's among them) are
        # those of the server's libraries, copied into this child, and they crashed it
        # now and then (SIGSEGV, 2 exits in 405 in a storm of stop signals).
        os._exit(code)


class _Forked:
    """The part of ``subprocess.Popen`` that NodeProcess uses, for a node forked by the server."""

    def __init__(self, module: str, args: List[str], env: Dict[str, str], log_path: str):
        import pickle

        self.args = [sys.executable, '-m', module, *args]
        self.returncode: Optional[int] = None
        self._conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._conn.connect(_start_server())
            body = pickle.dumps((module, list(args), dict(env), log_path, os.getcwd()))
            self._conn.sendall(_INT.pack(len(body)) + body)
            answer = _recv_exact(self._conn, _INT.size)
        except OSError as exc:
            self._conn.close()
            raise LaunchError(f'the fork server did not answer: {exc}') from exc
        if len(answer) != _INT.size:
            self._conn.close()
            raise LaunchError('the fork server could not start the node')
        self.pid = _INT.unpack(answer)[0]

    def _read_code(self) -> None:
        answer = _recv_exact(self._conn, _INT.size)
        # No answer: the server itself has gone, and the node with it (PDEATHSIG).
        self.returncode = _INT.unpack(answer)[0] if len(answer) == _INT.size else -9
        self._conn.close()

    def poll(self) -> Optional[int]:
        if self.returncode is None and select.select([self._conn], [], [], 0)[0]:
            self._read_code()
        return self.returncode

    def wait(self, timeout: Optional[float] = None) -> int:
        if self.returncode is None:
            if not select.select([self._conn], [], [], timeout)[0]:
                raise subprocess.TimeoutExpired(self.args, timeout or 0.0)
            self._read_code()
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(self.pid, sig)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class NodeProcess:
    """
    ``python -m MODULE --ros-args ROS_ARGS`` in a session of its own, output in a log file.

    ``log_path``: where the output goes; None makes a temporary file that ``close`` (and
    the context manager) removes. ``env``: the environment (default: os.environ) with
    unbuffered, uncoloured output added. ``fork``: fork ``module`` from the fork server
    (see the module's docstring) instead of starting an interpreter; None: as
    ``GRKOA_NODE_FORKSERVER`` says. A ``command``, and an environment whose interpreter
    variables differ from the server's (``start_variables``), always get an interpreter;
    ``forked`` tells which it was.
    """

    def __init__(
        self,
        ros_args: Sequence[str] = (),
        log_path: Optional[str] = None,
        module: str = NODE_MODULE,
        env: Optional[Mapping[str, str]] = None,
        command: Optional[Sequence[str]] = None,
        fork: Optional[bool] = None,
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
        if fork is None:
            fork = os.environ.get(FORK_ENV, '').strip() == '1'
        self.forked = bool(fork) and command is None and _forkable(environ)
        self._log = open(self.log_path, 'w', encoding='utf-8')
        try:
            if self.forked:
                self.proc = _Forked(module, self.cmd[3:], environ, self.log_path)
            else:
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
                self.proc.wait()  # no timeout: SIGKILL cannot be refused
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
