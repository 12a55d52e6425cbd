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
The node's planning threads: one for goals (the latest wins), one for queries (in turn).

``LatestRequestWorker`` (goals): a lock-protected slot holds the one pending request (a
newer one replaces it), an Event wakes the thread, and a preempt Event tells the job in
progress to stop; the job polls ``should_stop`` (the node passes it to
``plan(should_stop=...)``). ``QueueWorker`` (``~/get_plan``): a bounded FIFO, one job at a
time, refused when full. ``cancel`` (both): the job in progress is told to stop and the
waiting ones are handed back, but the worker goes on taking jobs (the node's deactivation).
No ROS here: the node supplies the callables.
"""

import threading
import time
from typing import Any, Callable, List, Optional


class _Thread:
    """
    What both workers share: one thread, its loop, the stop flags, stopping and joining.

    A subclass sets up its own fields, then calls ``_start``; it says which job comes next
    (``_take_next``, under the lock) and which are left at a stop (``_take_unfinished``).
    """

    def _start(self, run: Callable[[Any], None], name: str) -> None:
        self._run = run
        self._lock = threading.Lock()
        self._current: Optional[Any] = None  # the job being run
        self._wakeup = threading.Event()  # a job waits, or stop
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def stopping(self) -> bool:
        return self._stopping.is_set()

    def stop(self, timeout: float) -> List[Any]:
        """Stop the current job, join the thread; return the jobs left unfinished."""
        unfinished = self.request_stop()
        self.join(timeout)
        return unfinished

    def interrupt(self) -> None:
        """
        Tell the current job to stop and take no more; lock-free (a signal's first step).

        The jobs stay where they are, for ``request_stop`` to collect.
        """
        self._stopping.set()
        self._stop_current()
        self._wakeup.set()

    def request_stop(self) -> List[Any]:
        """Tell the current job to stop and take no more; return the jobs left unfinished."""
        with self._lock:
            self.interrupt()
            return self._take_unfinished()

    def join(self, timeout: float) -> None:
        self._thread.join(timeout)

    def idle(self) -> bool:
        """Whether no job runs and none waits."""
        with self._lock:
            return self._current is None and not self._waiting()

    def _waiting(self) -> bool:
        """Under the lock: whether a job waits."""
        raise NotImplementedError

    def is_alive(self) -> bool:
        return self._thread.is_alive()

    def _stop_current(self) -> None:
        """Make ``should_stop`` true for the job in progress (beyond ``stopping``)."""

    def _take_next(self) -> Optional[Any]:
        """Under the lock: take the next job, make it current; None if there is none."""
        raise NotImplementedError

    def _take_unfinished(self) -> List[Any]:
        raise NotImplementedError

    def _loop(self) -> None:
        while True:
            self._wakeup.wait()
            with self._lock:
                if self._stopping.is_set():
                    return
                job = self._take_next()
            if job is None:
                continue
            try:
                self._run(job)
            except Exception:  # noqa: BLE001 - run() reports its own errors; keep serving
                pass
            finally:
                with self._lock:
                    self._current = None


class LatestRequestWorker(_Thread):
    """
    Run ``run(job)`` on one thread for the latest submitted job, pre-empting older ones.

    ``on_superseded(old, new)`` is called, on the submitting thread, for a job that a newer
    one replaced before it started. ``run`` must handle its own errors; the thread survives
    them anyway.
    """

    def __init__(
        self,
        run: Callable[[Any], None],
        on_superseded: Callable[[Any, Any], None],
        name: str = 'worker',
    ):
        self._on_superseded = on_superseded
        self._pending: Optional[Any] = None  # the next job; a newer one replaces it
        self._preempt = threading.Event()  # the current job must stop
        self._start(run, name)

    def submit(self, job: Any) -> bool:
        """Queue ``job`` as the next one, pre-empting the current; False once stopping."""
        with self._lock:
            if self._stopping.is_set():
                return False
            dropped, self._pending = self._pending, job
            if self._current is not None:
                self._preempt.set()
            self._wakeup.set()
        if dropped is not None:
            self._on_superseded(dropped, job)
        return True

    def should_stop(self) -> bool:
        """Whether the current job should stop: a newer job arrived, or the worker stops."""
        return self._preempt.is_set() or self._stopping.is_set()

    def superseded(self) -> bool:
        """Whether a newer job has arrived since the current one started."""
        with self._lock:
            return self._pending is not None or self._preempt.is_set()

    def _stop_current(self) -> None:
        self._preempt.set()

    def cancel(self) -> List[Any]:
        """Tell the current job to stop; return the job that waited (not to be run)."""
        with self._lock:
            dropped, self._pending = self._pending, None
            if self._current is not None:
                self._preempt.set()
        return [dropped] if dropped is not None else []

    def _waiting(self) -> bool:
        return self._pending is not None

    def _take_unfinished(self) -> List[Any]:
        unfinished = [j for j in (self._pending, self._current) if j is not None]
        self._pending = None
        return unfinished

    def _take_next(self) -> Optional[Any]:
        job, self._pending = self._pending, None
        self._current = job
        self._wakeup.clear()
        self._preempt.clear()
        return job


class QueueWorker(_Thread):
    """
    Run ``run(job)`` on one thread for each submitted job in turn, at most ``depth`` waiting.

    For queries (``~/get_plan``). ``submit`` returns False, and the caller answers at once,
    when ``depth`` jobs already wait or the worker is stopping, so a caller is never left
    without an answer. A job is stopped by ``stop``, or once it has run for ``patience``
    seconds while another job waits: a long job (or one whose caller is gone) cannot hold
    the queue for ever.
    """

    def __init__(
        self,
        run: Callable[[Any], None],
        depth: int,
        name: str = 'queue_worker',
        patience: float = float('inf'),
    ):
        self.depth = int(depth)
        self.patience = float(patience)
        self._started = 0.0
        self._queue: List[Any] = []
        self._cancelled = threading.Event()  # the current job must stop (cancel)
        self._start(run, name)

    def submit(self, job: Any) -> bool:
        """Queue ``job``; False (not queued) when the queue is full or the worker stops."""
        with self._lock:
            if self._stopping.is_set() or len(self._queue) >= self.depth:
                return False
            self._queue.append(job)
            self._wakeup.set()
        return True

    def waiting(self) -> int:
        with self._lock:
            return len(self._queue)

    def should_stop(self) -> bool:
        """Whether the current job should stop: the worker stops, a cancel, or time is up."""
        if self._stopping.is_set() or self._cancelled.is_set():
            return True
        return bool(self._queue) and time.monotonic() - self._started > self.patience

    def cancel(self) -> List[Any]:
        """Tell the current job to stop; return the jobs that waited (not to be run)."""
        with self._lock:
            waiting, self._queue = self._queue, []
            if self._current is not None:
                self._cancelled.set()
        return waiting

    def superseded(self) -> bool:
        """Return False: queries are never superseded."""
        return False

    def _waiting(self) -> bool:
        return bool(self._queue)

    def _take_unfinished(self) -> List[Any]:
        unfinished = ([self._current] if self._current is not None else []) + self._queue
        self._queue = []
        return unfinished

    def _take_next(self) -> Optional[Any]:
        if not self._queue:
            self._wakeup.clear()
            return None
        self._current = self._queue.pop(0)
        self._started = time.monotonic()
        self._cancelled.clear()
        return self._current
