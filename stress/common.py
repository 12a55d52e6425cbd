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
What every stress scenario shares: a private domain, the node, clients, the verdict.

- ``Session``: picks a private ROS_DOMAIN_ID (LOCALHOST discovery) unless given one,
  starts the node (``Planner``) and client processes (``ClientProcess``), and ends every
  one of them on ``close()``, on error, and (through PR_SET_PDEATHSIG) if the script dies.
- ``Planner``: the node process (launching.NodeProcess) with RSS and thread count from
  /proc/<pid>/status and a background sampler of both.
- ``warm_up`` (discovery and a first plan) and ``path_problems`` (the independent verdict
  of feasibility.py plus the Path message's own promises).

Counting and printing live in figures.py.
"""

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Dict, List, Optional, Sequence

from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner.ros.client import ends_at as path_ends_at, PlannerClient
from grkoa_planner.ros.launching import (
    die_with_parent,
    NodeProcess,
    STOP_TIMEOUT,
    use_private_domain,
    wait_until,
)
import numpy as np
from stress.feasibility import World
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPO, 'config', 'complex_forest.yaml')
CLIENT_MODULE = 'stress.client_proc'
_LIVE: List[subprocess.Popen] = []  # every process started, for the watchdog


# ---- the node -----------------------------------------------------------------------------
def proc_status(pid: int) -> Optional[Dict[str, float]]:
    """{'rss_mb', 'threads'} of a live process from /proc/<pid>/status (None if gone)."""
    try:
        with open(f'/proc/{pid}/status', 'r', encoding='ascii') as fh:
            text = fh.read()
    except OSError:
        return None
    rss = re.search(r'^VmRSS:\s+(\d+) kB', text, re.M)
    threads = re.search(r'^Threads:\s+(\d+)', text, re.M)
    if not rss or not threads:
        return None  # a zombie has no VmRSS
    return {'rss_mb': int(rss.group(1)) / 1024.0, 'threads': int(threads.group(1))}


class Planner(NodeProcess):
    """The planner node process, with RSS and thread samples from /proc while it runs."""

    def __init__(self, ros_args: Sequence[str]):
        super().__init__(ros_args)
        _LIVE.append(self.proc)
        self.samples: List[Dict[str, float]] = []
        self._stop_sampling = threading.Event()
        self._sampler = threading.Thread(target=self._sample, daemon=True)
        self._sampler.start()
        self._log_mark = 0
        self.exit_code: Optional[int] = None
        self.exit_seconds: Optional[float] = None

    def probe(self) -> Optional[Dict[str, float]]:
        return proc_status(self.pid)

    def _sample(self, period: float = 0.25) -> None:
        while not self._stop_sampling.wait(period):
            s = self.probe()
            if s is not None:
                self.samples.append(s)

    def mark(self) -> None:
        """From now on: peak figures and ``log_since_mark`` start here."""
        self.samples.clear()
        self._log_mark = len(self.log())

    def log_since_mark(self) -> str:
        mark = self._log_mark
        return self.log()[mark:]

    def peak(self) -> Dict[str, float]:
        """Min and max of RSS and threads over the samples taken so far."""
        rows = list(self.samples) or [{'rss_mb': float('nan'), 'threads': -1}]
        return {
            'rss_max': max(r['rss_mb'] for r in rows),
            'threads_min': min(r['threads'] for r in rows),
            'threads_max': max(r['threads'] for r in rows),
        }

    def wait_ready(self, timeout: float = 30.0) -> bool:
        return self.wait_log('ready:', timeout)

    def wait_exit(self, timeout: float) -> Optional[int]:
        t0 = time.monotonic()
        code = self.wait(timeout)
        if code is not None:
            self.exit_code, self.exit_seconds = code, time.monotonic() - t0
        return code

    def stop(self, timeout: float = STOP_TIMEOUT) -> int:
        """NodeProcess.stop; the first exit code and its seconds are kept."""
        self._stop_sampling.set()
        t0 = time.monotonic()
        running = self.alive()
        code = super().stop(timeout)
        if self.exit_code is None:
            self.exit_code = code
            self.exit_seconds = time.monotonic() - t0 if running else 0.0
        return self.exit_code


# ---- clients in processes of their own ----------------------------------------------------
class ClientProcess:
    """``python -m stress.client_proc COMMAND ...`` in a process of its own; JSON lines kept."""

    def __init__(self, args: Sequence[str], namespace: str = ''):
        cmd = [sys.executable, '-m', CLIENT_MODULE]
        cmd += (['--namespace', namespace] if namespace else []) + list(args)
        self.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
            cwd=REPO,
            env=dict(os.environ),
            preexec_fn=die_with_parent,
        )
        _LIVE.append(self.proc)
        self.events: List[dict] = []
        self.stderr = ''
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self._err = threading.Thread(target=self._read_err, daemon=True)
        self._err.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with contextlib.suppress(ValueError):
                with self._lock:
                    self.events.append(json.loads(line))

    def _read_err(self) -> None:
        for line in self.proc.stderr:
            self.stderr += line

    def event(self, name: str, timeout: float) -> Optional[dict]:
        found = []

        def check():
            with self._lock:
                found[:] = [e for e in self.events if e.get('event') == name]
            return bool(found) or self.proc.poll() is not None and not self._reader.is_alive()

        wait_until(check, timeout)
        return found[0] if found else None

    def events_named(self, name: str) -> List[dict]:
        with self._lock:
            return [e for e in self.events if e.get('event') == name]

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(5.0)

    def wait(self, timeout: float) -> Optional[int]:
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            return None
        self._reader.join(2.0)
        self._err.join(2.0)
        return code

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(5.0)


# ---- the session ----------------------------------------------------------------------------
class Session:
    """
    A private domain, the node, the observer client and every process; all ended on close.

    ``domain``: use this ROS_DOMAIN_ID (pytest's fixture has set it already); None picks a
    free one and sets it, with LOCALHOST discovery, for this process and its children.
    """

    def __init__(self, domain: Optional[int] = None, namespace: str = '', config: str = CONFIG):
        self.domain = use_private_domain(domain)
        self.namespace = namespace.strip('/')
        self.config = config
        self.world = World.from_file(config)
        self.planners: List[Planner] = []
        self.clients: List[ClientProcess] = []
        self.observers: List[PlannerClient] = []
        self._files: List[str] = []

    def __enter__(self) -> 'Session':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def params_file(self, overrides: Optional[dict] = None) -> str:
        """Write the scenario file under the wildcard node key, with overrides; return its path."""
        # Every plan runs all of planner.iterations (no stall end of the global search), so
        # that the checks' "endless" plans (planner.iterations 10^7) stay endless.
        params = {**self.world.params, 'planner.stall_iterations': 0}
        params.update(overrides or {})
        fh = tempfile.NamedTemporaryFile('w', prefix='grkoa_stress_', suffix='.yaml', delete=False)
        with fh:
            yaml.safe_dump({'/**': {'ros__parameters': params}}, fh)
        self._files.append(fh.name)
        return fh.name

    def start_planner(
        self, overrides: Optional[dict] = None, namespace: Optional[str] = None
    ) -> Planner:
        ns = self.namespace if namespace is None else namespace.strip('/')
        args = ['--params-file', self.params_file(overrides)]
        if ns:
            args += ['-r', f'__ns:=/{ns}']
        # The node logs each start of a stream at DEBUG after the first: the checks that
        # wait for "start set to" read the node's own logger at DEBUG.
        logger = '.'.join(part for part in (ns.replace('/', '.'), 'grkoa_planner') if part)
        args += ['--log-level', f'{logger}:=debug']
        planner = Planner(args)
        self.planners.append(planner)
        return planner

    def observer(
        self, namespace: Optional[str] = None, name: str = 'grkoa_stress_observer'
    ) -> PlannerClient:
        ns = self.namespace if namespace is None else namespace
        client = PlannerClient(self.domain, namespace=ns, name=name)
        self.observers.append(client)
        return client

    def client(self, *args: str, namespace: Optional[str] = None) -> ClientProcess:
        ns = self.namespace if namespace is None else namespace
        proc = ClientProcess(args, ns)
        self.clients.append(proc)
        return proc

    def close(self) -> None:
        for client in self.clients:
            client.close()
        for observer in self.observers:
            with contextlib.suppress(Exception):
                observer.close()
        self.observers.clear()
        for planner in self.planners:
            planner.close()
        for path in self._files:
            with contextlib.suppress(OSError):
                os.unlink(path)
        self._files.clear()


def warm_up(
    session: Session, planner: Planner, observer: PlannerClient, timeout: float = 30.0
) -> Dict[str, float]:
    """
    Wait for discovery and one plan to the default goal; return the node's probe then.

    The first plan loads the rest of the planner (lazily imported scipy modules, numpy
    buffers), so 'start' figures are taken after it: growth from then on is what a long
    run adds.
    """
    if not planner.wait_ready(timeout):
        raise RuntimeError('the node did not start; its log:\n' + planner.log())
    if not observer.wait_for_planner(timeout):
        raise RuntimeError('the node was not discovered; its log:\n' + planner.log())
    goal = np.array(session.world.params['goal'], dtype=float)
    since = observer.mark()
    observer.publish_goal(goal)
    if observer.wait_path(lambda m: ends_at(m, goal), since, timeout) is None:
        raise RuntimeError('no path for the warm-up goal; its log:\n' + planner.log())
    time.sleep(0.5)
    planner.mark()
    return planner.probe()


def ends_at(msg, goal, atol: float = 1e-9) -> bool:
    """Tell whether the Path ``msg`` ends at ``goal``."""
    return path_ends_at(goal, atol)(msg)


def path_problems(world: World, msg, start=None, goal=None) -> List[str]:
    """Independent verdict on a received Path: geometry plus the message's own promises."""
    P = msg_to_path(msg)
    problems = list(world.check(P).problems) if len(P) else ['empty path']
    if msg.header.frame_id != world.frame_id:
        problems.append(f'frame_id {msg.header.frame_id!r}')
    if msg.header.stamp.sec == 0 and msg.header.stamp.nanosec == 0:
        problems.append('zero stamp')
    # Every pose is in the path's frame, stamped with its time along the trajectory: the
    # first at the path's stamp, then strictly later and later.
    if any(p.header.frame_id != msg.header.frame_id for p in msg.poses):
        problems.append('a pose frame differs from the path frame')
    ns = [p.header.stamp.sec * 1_000_000_000 + p.header.stamp.nanosec for p in msg.poses]
    if ns and ns[0] != msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec:
        problems.append('the first pose is not stamped with the path stamp')
    if any(b <= a for a, b in zip(ns, ns[1:])):
        problems.append('pose stamps do not increase along the path')
    if start is not None and len(P) and not np.allclose(P[0], start, atol=1e-9):
        problems.append(f'first pose {P[0].tolist()} is not the start {list(start)}')
    if goal is not None and len(P) and not np.allclose(P[-1], goal, atol=1e-9):
        problems.append(f'last pose {P[-1].tolist()} is not the goal {list(goal)}')
    q = np.array(
        [
            [
                p.pose.orientation.x,
                p.pose.orientation.y,
                p.pose.orientation.z,
                p.pose.orientation.w,
            ]
            for p in msg.poses
        ]
    ).reshape(-1, 4)
    if len(q) and not np.allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6):
        problems.append('an orientation is not a unit quaternion')
    return problems


def kill_all() -> None:
    """SIGKILL every process started so far that is still running."""
    for proc in _LIVE:
        with contextlib.suppress(Exception):
            if proc.poll() is None:
                proc.kill()
