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
The node process from its first moment to its last: stop signals, params files, drain.

Standard library only (and ``grkoa_planner.limits``, which is too), so that it runs before
the heavy imports (numpy, scipy, rclpy take a second or more to import on a busy machine):

- ``hold_stop_signals``: from now until the process exits, SIGINT, SIGTERM and SIGHUP
  only set an Event; the node's ``main`` stops when it sees it. Before, a SIGINT during
  the imports printed a KeyboardInterrupt traceback, a SIGTERM before ``main`` killed
  the process (exit -15), a second SIGINT after ``main`` had restored the default
  handlers killed it (-2), and SIGHUP (the terminal closing) killed it with no shutdown
  at all. ``release`` ignores them for the last steps of the exit. The handler
  (``stop_handler``) stays safe when a signal lands while it runs.
  ``grkoa_planner.ros`` calls ``hold_stop_signals`` on import when the process was
  started as the node (``python -m grkoa_planner.node`` or ``-m grkoa_planner.ros.node``);
  the ``planner`` console script starts in ``main`` here.
- ``check_params_files``: refuse a ``--params-file`` larger than ``PARAMS_FILE_LIMIT``
  bytes or with more than ``PARAMS_ITEMS_LIMIT`` list items before rcl reads it. rcl's
  YAML parser takes time quadratic in a list's length (a 1 MB file of short numbers takes
  tens of seconds) and cannot be interrupted meanwhile.
- ``drain``: at shutdown, serve every request already queued, then linger briefly, so
  that every request that reached the node is answered and the answers can leave.
"""

import os
import signal
import sys
import threading
import time
from typing import Callable, List, Optional, Sequence

from ..blas import prefer_one_thread
from ..limits import PARAMS_FILE_LIMIT, PARAMS_ITEMS_LIMIT

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
NODE_MODULES = ('grkoa_planner.node', 'grkoa_planner.ros.node')

# The largest params file the node reads (limits.py). rcl's parse time grows with the
# square of a list's length: on a busy 2-core machine, 16,000 numbers in one list take
# ~0.2 s, 32,000 ~0.7 s and 64,000 ~4 s, and nothing (not even SIGINT) interrupts it. A file
# may hold at most PARAMS_ITEMS_LIMIT list items in all, counted by a linear scan before
# rcl sees the file, and at most PARAMS_FILE_LIMIT bytes. The largest world the budget
# allows (1000 hills and 1000 threats: 8000 numbers) fits with room to spare, written as
# ``ros2 param dump`` writes it. docs/RELIABILITY.md, "Params files", has the figures.

_held: Optional[threading.Event] = None


def stop_handler(event: threading.Event) -> Callable[[int, object], None]:
    """
    Return a signal handler that sets ``event``, safe when a signal interrupts it.

    Python runs a handler in the main thread between two bytecodes, and so between two
    bytecodes of a handler already running. ``Event.set`` holds a lock that is not
    reentrant: a second ``set`` nested in the first waited, in the same thread, for the
    lock its own caller held. The main thread hung there for good, and in a burst of
    signals each one nested one more handler, up to a RecursionError. This handler calls
    ``set`` at most once and marks it before the call, so a nested run returns at once.
    """
    called: List[int] = []

    def handler(signum: int, _frame: object) -> None:
        if called:
            return
        called.append(signum)
        event.set()

    return handler


def hold_stop_signals() -> threading.Event:
    """
    Make the stop signals set one Event from now until the process exits; return it.

    Idempotent: the second call returns the same Event. Must run in the main thread.
    """
    global _held
    if _held is None:
        event = threading.Event()
        handler = stop_handler(event)
        for sig in STOP_SIGNALS:
            signal.signal(sig, handler)
        _held = event
    return _held


def held() -> Optional[threading.Event]:
    """Return the Event of ``hold_stop_signals`` if it was called in this process, or None."""
    return _held


def release() -> None:
    """
    Ignore the stop signals for the rest of the process (its last steps: the exit).

    A Python handler is reset to the default one while the interpreter finalises, so a
    signal landing then would still kill the process; an ignored signal stays ignored.
    """
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def started_as_node(argv: Optional[Sequence[str]] = None) -> bool:
    """
    Whether the interpreter's command line (``sys.orig_argv``) runs ``-m`` the node.

    Only the interpreter's own options count, the ones before a script, ``-c`` or ``-m``.
    """
    argv = list(getattr(sys, 'orig_argv', []) if argv is None else argv)
    k = 1
    while k < len(argv):
        arg = argv[k]
        if arg == '-m':
            return k + 1 < len(argv) and argv[k + 1] in NODE_MODULES
        if arg.startswith('-m'):
            return arg[2:] in NODE_MODULES
        if arg in ('-X', '-W'):  # options that take the next argument
            k += 2
            continue
        if arg.startswith('-c') or not arg.startswith('-'):
            return False  # a command or a script
        k += 1
    return False


def params_files(argv: Sequence[str]) -> List[str]:
    """Return the files given with ``--params-file`` in the ``--ros-args`` parts of argv."""
    files, in_ros, k = [], False, 0
    argv = list(argv)
    while k < len(argv):
        arg = argv[k]
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg == '--params-file' and k + 1 < len(argv):
            files.append(argv[k + 1])
            k += 1
        k += 1
    return files


def count_items(text: str) -> int:
    """
    Count the list items in YAML ``text`` by a linear scan, an upper bound.

    A flow list ``[a, b, c]`` has one comma fewer than items, a block list one ``- ``
    line per item; commas elsewhere (inside a string) are counted too.
    """
    block = sum(1 for line in text.splitlines() if line.lstrip().startswith('- '))
    return text.count(',') + text.count('[') + block


def check_params_files(
    argv: Sequence[str], limit: int = PARAMS_FILE_LIMIT, items: int = PARAMS_ITEMS_LIMIT
) -> str:
    """
    Say why a params file in ``argv`` is refused; '' if none is.

    Refused: larger than ``limit`` bytes, or holding more than ``items`` list items.
    A file that cannot be read is left to rcl, which names it.
    """
    for path in params_files(argv):
        try:
            size = os.path.getsize(path)
            if size > limit:
                return (
                    f"params file '{path}' is {size} bytes, more than the limit of "
                    f'{limit} bytes' + _WHY
                )
            with open(path, encoding='utf-8', errors='replace') as fh:
                count = count_items(fh.read())
        except OSError:
            continue
        if count > items:
            return (
                f"params file '{path}' ({size} bytes) holds {count} list items, more "
                f'than the limit of {items}' + _WHY
            )
    return ''


_WHY = (
    " (rcl's parse time grows with the square of a list's length; see the README, "
    '"Parameters files")'
)


def drain(
    spin_once: Callable[[float], None],
    gap: float,
    linger: float,
    bound: float,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """
    Serve what is pending, then linger ``linger`` s serving whatever comes; return calls.

    ``spin_once(timeout)`` is an executor's: it returns as soon as it has run one
    callback, or after ``timeout`` with none. First the backlog: requests already queued
    (in DDS or in the node) are ready at once, so serving goes on until one wait of
    ``gap`` s finds nothing, or for ``bound`` s at most. Then, if anything was served, the
    answers get ``linger`` s to leave (rclpy cannot say when a client holds one); requests
    that come meanwhile are served too, but do not make it longer. Return how many calls
    did some work.
    """
    deadline = clock() + bound
    worked = 0
    while clock() < deadline:
        timeout = min(gap, deadline - clock())
        t0 = clock()
        spin_once(timeout)
        if clock() - t0 < 0.9 * timeout:
            worked += 1
        elif timeout >= gap:
            break  # nothing came for a whole gap: no backlog
    end = clock() + (linger if worked else 0.0)
    while clock() < end:
        timeout = end - clock()
        t0 = clock()
        spin_once(timeout)
        worked += clock() - t0 < 0.9 * timeout
    return worked


def main() -> int:
    """Run the node (the ``planner`` console script): the stop signals first, then rclpy."""
    hold_stop_signals()
    prefer_one_thread()
    from . import node  # the heavy imports: numpy, scipy, rclpy

    return node.main()
