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
React to a stop signal at once, on a thread of its own, not when the main thread is free.

A Python signal handler runs in the main thread, between two bytecodes. The node's main
thread spends its time inside ``executor.spin_once``, a C wait of up to
``spin.IDLE_SPIN_PERIOD``, so a SIGINT would reach the planning worker up to that long
after it arrived. Python's C-level handler also writes the signal's number to the *wakeup
fd* (``signal.set_wakeup_fd``) the moment the signal arrives, from whichever thread the
kernel picked. ``SignalWatch`` makes that fd one end of a socket pair and reads the other
end on a thread, which calls ``on_signal`` at once: the node uses it to tell the plans in
progress to stop and to end the executor's wait (a guard condition), and the main thread
then does the orderly shutdown. No ROS here.
"""

import signal
import socket
import threading
from typing import Callable, Iterable


class SignalWatch:
    """
    Call ``on_signal(signum)`` on a watcher thread as soon as one of ``signals`` arrives.

    The signals must have Python handlers (the wakeup fd is written only for those).
    Must be started from the main thread; ``close`` restores the previous wakeup fd.
    """

    def __init__(
        self, signals: Iterable[int], on_signal: Callable[[int], None], name: str = 'signal_watch'
    ):
        self._signals = frozenset(int(s) for s in signals)
        self._on_signal = on_signal
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)  # the C handler must never block
        try:
            self._previous = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        except BaseException:
            self._reader.close()
            self._writer.close()
            raise
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            try:
                data = self._reader.recv(64)
            except OSError:
                return
            if not data:  # close() shut the pair down
                return
            for signum in data:
                if signum in self._signals:
                    try:
                        self._on_signal(signum)
                    except Exception:  # noqa: BLE001 - the main thread's handler still runs
                        pass

    def close(self, timeout: float = 1.0) -> None:
        """Restore the previous wakeup fd and end the watcher thread."""
        try:
            signal.set_wakeup_fd(self._previous)
        except (ValueError, OSError):
            pass
        try:
            self._writer.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self._thread.join(timeout)
        self._reader.close()
        self._writer.close()
