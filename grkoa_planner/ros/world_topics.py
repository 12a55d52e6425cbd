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
The node's topics for tools: ``~/markers`` (the world for RViz and bags) and ``/diagnostics``.

- ``~/markers`` (``visualization_msgs/MarkerArray``, latched): the world, terrain mesh,
  bounds, threats with their collision and safety bands (some 840 KB for the complex
  forest). Republished only when the scenario changes (a parameter change).
- ``~/plan_markers`` (the same type and QoS): start, goal, and the waypoints and path of
  the latched plan (under 4 KB). Republished when the start changes, a path is published
  or withdrawn, and with the world. A start streamed at the vehicle's rate sends these
  small arrays only, at most one per ``MARKERS_MIN_PERIOD``.
- Each array starts with a DELETEALL, so the newest one of a topic replaces whatever an
  older one of that topic drew. Building the world takes about 0.1 s (the terrain mesh is
  some 20 000 points), so a thread of its own builds and sends both, at most once per
  ``MARKERS_MIN_PERIOD``, always for the newest state: neither the executor nor the
  planning thread waits for it, and a burst of changes costs one array.
- ``/diagnostics`` (``diagnostic_msgs/DiagnosticArray``): the node's health (``health.py``:
  level and message from the conditions that persist), as one status named after the
  node's full name (namespace included, e.g. ``/uav1/grkoa_planner``), with the values of
  the last ``~/status`` message beside it; on every ``~/status`` message and once a
  second, so that the diagnostic aggregator and rqt_robot_monitor neither miss the node
  nor mark it stale.
"""

import threading
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import diagnostics_array
from grkoa_msgs_py.markers import plan_markers, world_markers
import numpy as np
from visualization_msgs.msg import MarkerArray

DIAGNOSTICS_PERIOD = 1.0  # seconds between repeats of the last status on /diagnostics
MARKERS_MIN_PERIOD = 0.25  # seconds between two ~/markers arrays at least


class WorldTopics:
    """Publishers of ``~/markers`` and ``/diagnostics`` for one node; thread-safe."""

    def __init__(self, node, scenario, health=None):
        self._node = node
        self._health = health  # health.Health, or None: mirror ~/status
        self._lock = threading.Lock()
        self._scenario = scenario
        self._start: Optional[np.ndarray] = None
        self._goal: Optional[np.ndarray] = None
        self._waypoints: Optional[np.ndarray] = None
        self._path: Optional[np.ndarray] = None
        self._last_status: Optional[DiagnosticStatus] = None
        self._markers_pub = node.create_publisher(
            MarkerArray, contract.MARKERS_TOPIC, contract.MARKERS_QOS
        )
        self._plan_pub = node.create_publisher(
            MarkerArray, contract.PLAN_MARKERS_TOPIC, contract.PLAN_MARKERS_QOS
        )
        self._world_dirty = True  # the world array is out of date
        self._diagnostics_pub = node.create_publisher(
            DiagnosticArray, contract.DIAGNOSTICS_TOPIC, contract.DIAGNOSTICS_QOS
        )
        self._timer = node.create_timer(DIAGNOSTICS_PERIOD, self._repeat_status)
        self._dirty = threading.Event()  # the markers are out of date
        self._stopping = threading.Event()
        self._thread = threading.Thread(
            target=self._markers_loop, daemon=True, name='grkoa_planner_markers'
        )
        self._thread.start()

    def stop(self, timeout: float) -> None:
        """Stop the markers thread (at shutdown); later changes publish nothing."""
        self._stopping.set()
        self._dirty.set()
        self._thread.join(timeout)

    def destroy(self) -> None:
        """Destroy the publishers and the timer (after ``stop``)."""
        for pub in (self._markers_pub, self._plan_pub, self._diagnostics_pub):
            self._node.destroy_publisher(pub)
        self._node.destroy_timer(self._timer)

    # ---- ~/markers --------------------------------------------------------------------
    def world_changed(self, scenario, start=None) -> None:
        """Republish the world for a new scenario (and the start to show)."""
        with self._lock:
            if not _same_drawing(self._scenario, scenario):
                self._world_dirty = True  # not for a new start, goal or UAV limit
            self._scenario = scenario
            if start is not None:
                self._start = np.asarray(start, dtype=float)
        self._publish_markers()

    def start_changed(self, start) -> None:
        with self._lock:
            self._start = np.asarray(start, dtype=float)
        self._publish_markers()

    def plan_published(self, start, goal, waypoints, path) -> None:
        """Show the start, goal, waypoints and path of a path put on planned_path."""
        with self._lock:
            self._start = np.asarray(start, dtype=float)
            self._goal = np.asarray(goal, dtype=float)
            self._waypoints = np.asarray(waypoints, dtype=float)
            self._path = np.asarray(path, dtype=float)
        self._publish_markers()

    def plan_withdrawn(self) -> None:
        """Drop the waypoints and the path from the world: planned_path was emptied."""
        with self._lock:
            self._waypoints = self._path = None
        self._publish_markers()

    def _publish_markers(self) -> None:
        self._dirty.set()

    def _markers_loop(self) -> None:
        while True:
            self._dirty.wait()
            if self._stopping.is_set():
                return
            self._dirty.clear()
            with self._lock:
                scenario, start, goal = self._scenario, self._start, self._goal
                waypoints, path = self._waypoints, self._path
                world, self._world_dirty = self._world_dirty, False
            try:
                # The world first: a viewer shows the plan over the terrain it belongs to.
                if world and not self._stopping.is_set() and self._node.context.ok():
                    self._markers_pub.publish(world_markers(scenario))
                msg = plan_markers(
                    scenario, start=start, goal=goal, waypoints=waypoints, path=path
                )
                if not self._stopping.is_set() and self._node.context.ok():
                    self._plan_pub.publish(msg)
            except Exception as exc:  # noqa: BLE001 - markers must never stop the node
                if self._node.context.ok() and not self._stopping.is_set():
                    self._node.get_logger().error(f'~/markers not published: {exc}')
            if self._stopping.wait(MARKERS_MIN_PERIOD):
                return

    # ---- /diagnostics -----------------------------------------------------------------
    def status_published(self, status: DiagnosticStatus) -> None:
        """Mirror one ~/status message on /diagnostics."""
        with self._lock:
            self._last_status = status
        self._publish_diagnostics(status)

    def _repeat_status(self) -> None:
        with self._lock:
            status = self._last_status
        if status is not None or self._health is not None:
            self._publish_diagnostics(status)

    def _publish_diagnostics(self, status: Optional[DiagnosticStatus]) -> None:
        if not self._node.context.ok():
            return
        if self._health is not None:
            level, message = self._health.report()
            values = [] if status is None else list(status.values)
            status = DiagnosticStatus(
                level=bytes([level]),
                message=message,
                values=[KeyValue(key='health', value=message)] + values,
            )
        self._diagnostics_pub.publish(
            diagnostics_array(
                status,
                self._node.get_fully_qualified_name(),
                self._node.get_clock().now().to_msg(),
            )
        )


# What world_markers draws: the same values draw the same world array.
_DRAWN = (
    'frame_id',
    'bounds_min',
    'bounds_max',
    'hills_x',
    'hills_y',
    'hills_height',
    'hills_spread_x',
    'hills_spread_y',
    'effective_threats_x',
    'effective_threats_y',
    'effective_threats_radius',
    'uav_diameter',
    'safety_margin',
    'n_threats',
)


def _same_drawing(a, b) -> bool:
    """Whether two scenarios draw the same world markers."""
    if a is b:
        return True
    if getattr(a.terrain, 'digest', None) != getattr(b.terrain, 'digest', None):
        return False  # another raster (its heights' sha256)
    for name in _DRAWN:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, str) or isinstance(y, str):
            if x != y:
                return False
        elif not np.array_equal(np.asarray(x), np.asarray(y)):
            return False
    return True
