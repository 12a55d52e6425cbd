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
What the node says: ``~/status`` (mirrored on ``/diagnostics``) and its log lines.

States on ``~/status``: planning, then succeeded | failed | preempted; rejected for
refused input or parameters; blocked when the world puts the start or the default goal
out of reach; withdrawn when the latched path was replaced by an empty one. Every status
carries ``code`` (``grkoa_planner.errors``, empty when all is well) beside the sentence in
``reason``, and the terrain in force. Echoed text is cut (``requests.clip``): a goal's
frame_id is the caller's, of any size; so is every log line (``ClippedLogger``).
"""

from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import status_msg
from rclpy.duration import Duration

from . import requests
from ..limits import ECHO_LIMIT, TEXT_LIMIT

ACK_SECONDS = 1.0  # at cleanup, the longest the last status waits for its readers


class StatusTopic:
    """
    The publisher of ``~/status`` (latched); every message goes to ``/diagnostics`` too.

    ``world_topics``: the node's ``WorldTopics``, which mirrors each message;
    ``stopping``: true once the node shuts down (nothing is published then).
    """

    def __init__(self, node, world_topics, stopping: Callable[[], bool]):
        self._node = node
        self._world_topics = world_topics
        self._stopping = stopping
        self._pub = node.create_publisher(
            DiagnosticStatus, contract.STATUS_TOPIC, contract.STATUS_LATCHED_QOS
        )

    def destroy(self) -> None:
        """Destroy the publisher once its readers have the last status (at most 1 s)."""
        if self._node.context.ok():  # a cleanup's 'withdrawn' must not die with it
            self._pub.wait_for_all_acked(Duration(seconds=ACK_SECONDS))
        self._node.destroy_publisher(self._pub)

    def publish(self, state: str, reason: str, request=None, source: str = '', **values) -> None:
        """Publish one status: of ``request`` (a ``plans.Request``), or from ``source``."""
        node = self._node
        if self._stopping() or not node.context.ok():
            return
        base = {
            'source': request.source if request else source,
            'request_id': request.number if request else -1,
            'code': '',
            'iteration': 0,
            'best_cost': float('nan'),
            'length': float('nan'),
            'feasible': False,
            'seconds': 0.0,
            # The ground in force: '12 hills', or a raster's file, size, cells and hash.
            'terrain': node.settings.scenario.terrain.describe(),
        }
        if request is not None:
            base.update(start=request.start, goal=request.goal, request_stamp=request.stamp)
        base.update(values)
        # Echoed text is cut (requests.clip): a goal's frame_id is the caller's, of any size.
        for key, value in base.items():
            if isinstance(value, str):
                base[key] = requests.clip(value, ECHO_LIMIT if key == 'frame_id' else TEXT_LIMIT)
        try:
            msg = status_msg(
                state, requests.clip(reason, TEXT_LIMIT), name=node.get_name(), **base
            )
            self._pub.publish(msg)
            self._world_topics.status_published(msg)
        except Exception:  # noqa: BLE001 - the context went down between check and publish
            if node.context.ok():
                raise


class ClippedLogger:
    """
    A node logger whose lines are cut to ``limits.TEXT_LIMIT`` characters.

    One method per level: rclpy ties a call site to one severity.
    """

    def __init__(self, logger):
        self._logger = logger

    def debug(self, text: str) -> None:
        self._logger.debug(requests.clip(text, TEXT_LIMIT))

    def info(self, text: str) -> None:
        self._logger.info(requests.clip(text, TEXT_LIMIT))

    def warn(self, text: str) -> None:
        self._logger.warn(requests.clip(text, TEXT_LIMIT))

    def error(self, text: str) -> None:
        self._logger.error(requests.clip(text, TEXT_LIMIT))

    def fatal(self, text: str) -> None:
        self._logger.fatal(requests.clip(text, TEXT_LIMIT))
