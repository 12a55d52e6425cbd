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
The node's process, from ``rclpy.init`` to ``rclpy.try_shutdown``: ``run`` is ``main``.

rclpy's own SIGINT/SIGTERM handler shuts the context down at once, from under the
executor and the worker: it raced the executor's wait set (RCLError, exit 1) and the
worker's last log lines ("Failed to publish log message to rosout") in about one busy run
in thirty. So the signal only asks to stop; ``run`` then stops the worker, destroys the
node and shuts rclpy down, in that order. A process started as the node holds its signals
from before the imports to its exit (``lifetime``); ``run`` called in another process (a
test) installs its own handlers and restores them.

Threads. One SingleThreadedExecutor, on the main thread, runs every callback of the node.
SIGINT and SIGTERM reach the planning threads at once through ``signal_watch.SignalWatch``
(``node.interrupt``); the main thread then shuts the node down in order (``node.shutdown``),
from whatever lifecycle state it is in, and serves the backlog (``lifetime.drain``).

Exit codes: 0 after a stop signal, 1 on a refused params file or invalid parameters, 2 when
rcl refuses the arguments.
"""

import signal
import sys
import threading

from grkoa_msgs_py import contract
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from . import lifetime
from .signal_watch import SignalWatch
from ..errors import INVALID_PARAMETER

# The longest the executor waits without work. A stop signal wakes it at once through a
# guard condition that the signal watch triggers; without a watch (``run`` called from a
# thread other than the main one) the main thread only sees a stop when a wait ends, so it
# waits SPIN_PERIOD. Every wait of the loop costs the node about 1.3 ms of CPU (rclpy
# builds its wait set anew), so SPIN_PERIOD waits kept an idle node at 3 % of a core.
IDLE_SPIN_PERIOD = 5.0  # seconds
SPIN_PERIOD = 0.05  # seconds
DRAIN_SECONDS = 2.0  # at shutdown, the longest the executor serves a backlog
DRAIN_GAP_SECONDS = 0.05  # ... which is over when nothing comes for this long
DRAIN_LINGER_SECONDS = 0.25  # ... then the answers get this long to leave
STOP_SIGNALS = lifetime.STOP_SIGNALS


def run(make_node, args=None) -> int:
    """Spin ``make_node()`` until Ctrl-C, SIGTERM or SIGHUP; return the exit code."""
    logger = rclpy.logging.get_logger(contract.NODE_NAME)
    stop = lifetime.held()
    previous = {}
    if stop is None:
        stop = threading.Event()
        handler = lifetime.stop_handler(stop)
        previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    watch = None
    try:
        refusal = lifetime.check_params_files(sys.argv if args is None else args)
        if refusal:
            logger.fatal(f'cannot start: {refusal}')
            return 1
        if stop.is_set():
            return 0  # stopped before it started: nothing to shut down
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - rcl reports bad --ros-args as RCLError
            logger.fatal(f'cannot start: {exc}')
            return 2
        try:
            node = make_node()
        except (ValueError, ParameterException, MemoryError) as exc:
            code = getattr(exc, 'code', '') or INVALID_PARAMETER
            logger.fatal(f'invalid parameters: [{code}] {exc}')
            return 1
        # The plans in progress are told to stop the moment a signal arrives (a watcher
        # thread), and the executor's wait ends then (a guard condition with no work of
        # its own); the rest of the shutdown is the main thread's.
        stopping = node.create_guard_condition(lambda: None)
        try:
            watch = SignalWatch(
                STOP_SIGNALS,
                lambda _: (stop.set(), node.interrupt(), stopping.trigger()),
                name='grkoa_planner_signals',
            )
        except ValueError:  # not the main thread (main() called by a test): no watch
            watch = None
        period = SPIN_PERIOD if watch is None else IDLE_SPIN_PERIOD
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set() and node.context.ok():
                executor.spin_once(timeout_sec=period)
        finally:
            node.shutdown()  # stops the plans in progress and joins the workers
            # Serve the backlog, then linger: the waiting ~/get_plan and set requests
            # resume and are answered, requests still in DDS are taken and refused ('the
            # node is shutting down'), and the answers have time to leave (rclpy cannot
            # say when a client has one).
            if node.context.ok():
                lifetime.drain(
                    lambda t: executor.spin_once(timeout_sec=t),
                    DRAIN_GAP_SECONDS,
                    DRAIN_LINGER_SECONDS,
                    DRAIN_SECONDS,
                )
            executor.shutdown()
            node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if watch is not None:
            watch.close()
        rclpy.try_shutdown()
        if previous:
            for s, handler in previous.items():
                signal.signal(s, handler)
        else:
            lifetime.release()  # the process ends now: a late signal changes nothing
    return 0
