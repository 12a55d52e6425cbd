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
Count the goals that never reached the node: DDS dropped them from its goal queue.

The goal subscription keeps the last 10 goals (``contract.POSE_QOS``); goals that come
faster than the executor takes them push older ones out, unseen, and DDS says nothing.
Each message carries its publisher's sequence number (rclpy's MessageInfo
``publication_sequence_number``), so a gap between two goals of one publisher is that
many goals dropped. rclpy does not say which publisher sent a message: each goal is
taken to continue the publisher whose last number is the largest below its own (one
stream per matched publisher; a number below all of them starts a new one). That is
exact for one publisher sending (RViz, a mission script, with any number of silent
ones) and for several whose numbers do not cross; it is an estimate otherwise. No ROS
here: the node passes the numbers in.
"""

import threading
from typing import List, Optional

REPORT_PERIOD = 1.0  # seconds: at most one log line a second about dropped goals


class DroppedGoals:
    """The goals dropped before they reached the node, and when to say so."""

    def __init__(self, period: float = REPORT_PERIOD):
        self.period = float(period)
        self.total = 0  # goals dropped since the start
        self._unreported = 0
        self._streams: List[int] = []  # the last sequence number of each publisher seen
        self._last_report = float('-inf')
        self._lock = threading.Lock()

    def received(self, seq: Optional[int], publishers: int) -> int:
        """
        Note a goal with publisher sequence number ``seq``; return how many it shows dropped.

        ``publishers``: how many publishers are matched now (the most streams kept).
        """
        with self._lock:
            if seq is None or seq <= 0:
                return 0
            below = [k for k, last in enumerate(self._streams) if last < seq]
            if below:
                k = max(below, key=lambda j: self._streams[j])
                gap = seq - self._streams[k] - 1
                self._streams[k] = seq
            else:  # a new publisher (or one that started again)
                gap = 0
                if len(self._streams) >= max(1, publishers):
                    self._streams.remove(min(self._streams))
                self._streams.append(seq)
            self.total += gap
            self._unreported += gap
            return gap

    def report(self, now: float, force: bool = False) -> str:
        """
        Return the line to log about goals dropped since the last one, or ''.

        At most one line each ``period`` seconds, unless ``force`` (a goal has just
        finished: its status carries the total, and the log says it too).
        """
        with self._lock:
            if not self._unreported or (not force and now - self._last_report < self.period):
                return ''
            text = (
                f'{self._unreported} goals dropped unplanned before they reached the node '
                f'({self.total} since the start): goals came faster than it takes them '
                'and its goal queue keeps the last 10; the latest goal wins'
            )
            self._unreported = 0
            self._last_report = now
            return text
