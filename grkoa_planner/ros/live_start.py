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
Where the start came from, and when: the live start from ``~/odom``, quiet streams.

The start of the next plan is the last accepted of the ``start`` parameter,
``start_pose``, ``/initialpose`` and ``~/odom``. While it is the last odometry's position it
is *live*: a goal (or a ``~/get_plan`` call without a start) is refused with code
``START_STALE`` when that odometry is older than ``planner.start_timeout`` seconds (0: never
stale). The age is the time since the message arrived, on a monotonic clock: the vehicle's
and the planner's clocks need not agree. A start set any other way afterwards is not live,
and does not go stale.

Streams are quiet: the first start of a source (after another source, or at first) is
logged at INFO, every further one at DEBUG; ``/initialpose`` is a click in RViz, so each of
its starts is at INFO. Refusals of odometry (a wrong frame at 50 Hz ...) are reported once
per code and then at most once per ``REPORT_PERIOD``.

ROS-free and without a clock of its own (``now`` is passed in), so it is tested without a
graph.
"""

import threading
from typing import Dict, Optional, Tuple

import numpy as np

from ..errors import PlanInputError, START_STALE

ODOM = 'odom'
INITIAL_POSE = 'initialpose'
REPORT_PERIOD = 5.0  # seconds between two reports of the same odometry refusal


class LiveStart:
    """The source and age of the start; thread-safe."""

    def __init__(self):
        self._lock = threading.Lock()
        self._source: Optional[str] = None
        self._odom: Optional[Tuple[np.ndarray, float]] = None  # (point, arrival)
        self._reported: Dict[str, Tuple[str, float]] = {}  # source -> (code, when)

    def started(self, point: np.ndarray, source: str, now: float) -> bool:
        """Record an accepted start; return whether to log it at INFO (else DEBUG)."""
        with self._lock:
            first = source != self._source
            self._source = source
            if source == ODOM:
                self._odom = (point, float(now))
            return first or source == INITIAL_POSE

    def age(self, start: np.ndarray, now: float) -> Optional[float]:
        """Seconds since the odometry that gave ``start``; None when it is not live."""
        with self._lock:
            odom = self._odom
        if odom is None or odom[0] is not start:
            return None
        return float(now) - odom[1]

    def check(self, name: str, start: np.ndarray, now: float, timeout: float) -> None:
        """Raise PlanInputError (START_STALE) when ``start`` is live and older than timeout."""
        age = self.age(start, now)
        if age is None or not timeout > 0 or age <= timeout:
            return
        raise PlanInputError(
            f'{name} refused: the start from ~/odom is {age:.2f} s old, older than '
            f'planner.start_timeout={timeout:g} s (has the odometry stopped?); send a '
            'fresh ~/odom or a start_pose',
            field='planner.start_timeout',
            code=START_STALE,
        )

    def should_report(self, source: str, code: str, now: float) -> bool:
        """Whether to report a refusal from ``source`` (odometry: throttled per code)."""
        if source != ODOM:
            return True
        with self._lock:
            last = self._reported.get(source)
            if last is not None and last[0] == code and now - last[1] < REPORT_PERIOD:
                return False
            self._reported[source] = (code, float(now))
            return True
