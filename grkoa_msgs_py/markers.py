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
The planning world as a ``visualization_msgs/MarkerArray`` for RViz and bag viewers.

``scenario_markers(scenario, ...)`` draws, in the scenario's frame (the node sends it in
two parts: ``world_markers``, terrain to labels, on ``~/markers`` when the world changes,
and ``plan_markers``, start to path, on ``~/plan_markers`` when the start or the plan
does):

============================  ==================  ==========================================
namespace                     type                what
============================  ==================  ==========================================
(none)                        DELETEALL           first: markers of an older world vanish
``terrain``                   TRIANGLE_LIST       the hills as a mesh, coloured by height
``bounds``                    LINE_LIST           the 12 edges of the planning box
``threats``                   CYLINDER, id k      threat k: radius R_k, the box's height
``threats/collision``         CYLINDER, id k      R_k + D: a path closer than this is refused
``threats/safety``            CYLINDER, id k      R_k + D + S: the threat cost's outer edge
``threats/labels``            TEXT_VIEW_FACING    "threat k" above each cylinder
``start``, ``goal``           SPHERE              the start and the goal
``waypoints``                 SPHERE_LIST         the optimised waypoints of the last plan
``path``                      LINE_STRIP          the sampled path of the last plan
============================  ==================  ==========================================

Ids are stable (0 for single markers, the threat index k for threats), so a viewer that
keeps markers by (namespace, id) updates them in place. Marker stamps are zero ("use the
latest transform"), the usual choice for a latched world that does not move.

Only message construction: the scenario is read through its attributes (bounds, threats,
UAV geometry, ``terrain_height``), and the threats through ``threat_arrays``.
"""

from typing import Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

# Namespaces, in the order their markers appear in the array.
NS_TERRAIN = 'terrain'
NS_BOUNDS = 'bounds'
NS_THREATS = 'threats'
NS_COLLISION = 'threats/collision'
NS_SAFETY = 'threats/safety'
NS_LABELS = 'threats/labels'
NS_START = 'start'
NS_GOAL = 'goal'
NS_WAYPOINTS = 'waypoints'
NS_PATH = 'path'
NAMESPACES = (
    NS_TERRAIN,
    NS_BOUNDS,
    NS_THREATS,
    NS_COLLISION,
    NS_SAFETY,
    NS_LABELS,
    NS_START,
    NS_GOAL,
    NS_WAYPOINTS,
    NS_PATH,
)

# The triangle budget: the mesh samples the terrain (hills or an elevation grid of any
# size) on grid x grid vertices over the box, 2 (grid - 1)^2 triangles, so a raster of
# millions of cells is drawn decimated and the message stays a few MB at most.
TERRAIN_GRID = 60  # the node's: 60 x 60 vertices, 6962 triangles, a 0.84 MB world array
MAX_TERRAIN_GRID = 200  # 200 x 200 vertices: ~240 000 triangle corners, a 9.5 MB message

# RGBA, 0..1.
THREAT_COLOR = (0.80, 0.10, 0.10, 0.85)
COLLISION_COLOR = (1.00, 0.45, 0.00, 0.30)
SAFETY_COLOR = (1.00, 0.85, 0.00, 0.15)
LABEL_COLOR = (1.00, 1.00, 1.00, 0.90)
BOUNDS_COLOR = (0.85, 0.85, 0.85, 0.80)
START_COLOR = (0.10, 0.80, 0.20, 1.00)
GOAL_COLOR = (0.85, 0.20, 0.85, 1.00)
WAYPOINT_COLOR = (0.10, 0.46, 0.82, 1.00)
PATH_COLOR = (0.40, 0.75, 1.00, 1.00)
# Height ramp of the terrain, low to high: lowland green, ochre, brown, snow.
TERRAIN_RAMP = np.array(
    [[0.18, 0.45, 0.20], [0.62, 0.60, 0.28], [0.50, 0.36, 0.22], [0.95, 0.95, 0.95]]
)


def threat_arrays(scenario) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return the threats the markers draw: ``(x, y, radius)``, three (K,) float arrays.

    The one place the marker builder reads threats from a scenario: the effective threats,
    the explicit ``threats.*`` cylinders followed by the hills' own with
    ``threats.from_hills`` (what the cost and the exact check use).
    """
    return (
        np.asarray(scenario.effective_threats_x, dtype=float).reshape(-1),
        np.asarray(scenario.effective_threats_y, dtype=float).reshape(-1),
        np.asarray(scenario.effective_threats_radius, dtype=float).reshape(-1),
    )


def _rgba(color) -> ColorRGBA:
    r, g, b, a = map(float, color)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _point(xyz) -> Point:
    x, y, z = map(float, xyz)
    return Point(x=x, y=y, z=z)


def _marker(
    header: Header, ns: str, marker_id: int, kind: int, color, scale, position=(0.0, 0.0, 0.0)
) -> Marker:
    m = Marker(
        header=header,
        ns=ns,
        id=int(marker_id),
        type=kind,
        action=Marker.ADD,
        color=_rgba(color),
        frame_locked=False,
    )
    m.scale.x, m.scale.y, m.scale.z = map(float, scale)
    m.pose.position = _point(position)
    m.pose.orientation.w = 1.0
    return m


def _points(array) -> list:
    P = np.asarray(array, dtype=float).reshape(-1, 3)
    return [_point(p) for p in P]


def terrain_colors(z: np.ndarray) -> np.ndarray:
    """Colours (..., 3) of heights ``z`` along ``TERRAIN_RAMP``, lowest to highest of ``z``."""
    z = np.asarray(z, dtype=float)
    span = float(z.max() - z.min()) if z.size else 0.0
    t = (z - z.min()) / span if span > 0 else np.zeros_like(z)
    stops = np.linspace(0.0, 1.0, len(TERRAIN_RAMP))
    return np.stack([np.interp(t, stops, TERRAIN_RAMP[:, c]) for c in range(3)], axis=-1)


def terrain_mesh(scenario, grid: int = TERRAIN_GRID) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the terrain mesh over the bounds: (vertices (grid^2, 3), triangles (T, 3) int).

    A regular grid of ``grid`` x ``grid`` vertices from bounds.min to bounds.max in x and
    y, at the terrain's height; two triangles per cell, counter-clockwise seen from above
    (normals up), so T = 2 (grid - 1)^2.
    """
    grid = int(grid)
    if not 2 <= grid <= MAX_TERRAIN_GRID:
        raise ValueError(f'terrain grid={grid} must be in [2, {MAX_TERRAIN_GRID}]')
    lo, hi = np.asarray(scenario.bounds_min, float), np.asarray(scenario.bounds_max, float)
    X, Y = np.meshgrid(np.linspace(lo[0], hi[0], grid), np.linspace(lo[1], hi[1], grid))
    Z = np.asarray(scenario.terrain_height(X, Y), dtype=float)
    vertices = np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)
    idx = np.arange(grid * grid).reshape(grid, grid)  # [row = y, column = x]
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()  # (x, y), (x + 1, y)
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()  # (x, y + 1), (x + 1, y + 1)
    triangles = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return vertices, triangles


# What the terrain mesh depends on, and the last mesh built: a world change that leaves the
# ground alone (threats, start, UAV) reuses it, so a stream of obstacle news costs little.
TERRAIN_FIELDS = (
    'hills_x',
    'hills_y',
    'hills_height',
    'hills_spread_x',
    'hills_spread_y',
    'bounds_min',
    'bounds_max',
)
_last_terrain: list = [None, None]  # [key, Marker]


def _terrain_key(scenario, grid: int) -> tuple:
    # A raster is told apart by its heights' sha256 (another file, offset or canopy).
    terrain = getattr(scenario, 'terrain', None)
    return (
        scenario.frame_id,
        int(grid),
        getattr(terrain, 'kind', ''),
        getattr(terrain, 'digest', ''),
    ) + tuple(np.asarray(getattr(scenario, f), dtype=float).tobytes() for f in TERRAIN_FIELDS)


def _terrain_marker(header: Header, scenario, grid: int) -> Marker:
    key = _terrain_key(scenario, grid)
    if _last_terrain[0] == key and _last_terrain[1].header == header:
        return _last_terrain[1]
    m = _build_terrain_marker(header, scenario, grid)
    _last_terrain[:] = [key, m]
    return m


def _build_terrain_marker(header: Header, scenario, grid: int) -> Marker:
    vertices, triangles = terrain_mesh(scenario, grid)
    colors = terrain_colors(vertices[:, 2])
    m = _marker(
        header, NS_TERRAIN, 0, Marker.TRIANGLE_LIST, (*colors.mean(0), 1.0), (1.0, 1.0, 1.0)
    )
    # One Point / ColorRGBA per vertex, listed once per triangle corner: the message holds
    # 3 T corners, but only grid^2 objects are built (serialisation copies the values).
    pts = _points(vertices)
    cols = [_rgba((*c, 1.0)) for c in colors]
    corners = triangles.ravel()
    m.points = [pts[i] for i in corners]
    m.colors = [cols[i] for i in corners]
    return m


def _bounds_marker(header: Header, lo: np.ndarray, hi: np.ndarray, width: float) -> Marker:
    corners = np.array(
        [
            [hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]]
            for i in range(8)
        ]
    )
    edges = [(i, i | bit) for i in range(8) for bit in (1, 2, 4) if not i & bit]
    m = _marker(header, NS_BOUNDS, 0, Marker.LINE_LIST, BOUNDS_COLOR, (width, 0.0, 0.0))
    m.points = _points(corners[np.array(edges).ravel()])
    return m


def _threat_markers(
    header: Header, scenario, lo: np.ndarray, hi: np.ndarray, text_size: float
) -> list:
    tx, ty, tr = threat_arrays(scenario)
    d, s = float(scenario.uav_diameter), float(scenario.safety_margin)
    height, zc = float(hi[2] - lo[2]), float(lo[2] + hi[2]) / 2.0
    out = []
    for ns, extra, color in (
        (NS_THREATS, 0.0, THREAT_COLOR),
        (NS_COLLISION, d, COLLISION_COLOR),
        (NS_SAFETY, d + s, SAFETY_COLOR),
    ):
        for k, (x, y, r) in enumerate(zip(tx, ty, tr)):
            width = 2.0 * (float(r) + extra)
            out.append(
                _marker(header, ns, k, Marker.CYLINDER, color, (width, width, height), (x, y, zc))
            )
    for k, (x, y) in enumerate(zip(tx, ty)):
        m = _marker(
            header,
            NS_LABELS,
            k,
            Marker.TEXT_VIEW_FACING,
            LABEL_COLOR,
            (0.0, 0.0, text_size),
            (x, y, float(hi[2]) + text_size),
        )
        m.text = f'threat {k}'
        out.append(m)
    return out


def scenario_markers(
    scenario,
    start: Optional[Sequence[float]] = None,
    goal: Optional[Sequence[float]] = None,
    waypoints: Optional[np.ndarray] = None,
    path: Optional[np.ndarray] = None,
    stamp: Optional[Time] = None,
    terrain_grid: int = TERRAIN_GRID,
) -> MarkerArray:
    """
    Build the MarkerArray of a scenario (see the module docstring for what it holds).

    ``start`` and ``goal`` default to the scenario's own; ``waypoints`` (n, 3) and ``path``
    (M, 3) are drawn when given and not empty. ``stamp`` defaults to zero time. Sizes of
    spheres, lines and labels follow the box's horizontal extent. The first marker is a
    DELETEALL, so publishing a new array replaces everything an older one drew. It is
    ``world_markers`` followed by ``plan_markers`` without its DELETEALL.
    """
    world = world_markers(scenario, stamp, terrain_grid)
    plan = plan_markers(scenario, start, goal, waypoints, path, stamp)
    return MarkerArray(markers=world.markers + plan.markers[1:])


def _frame(scenario, stamp: Optional[Time]):
    header = Header(frame_id=scenario.frame_id, stamp=stamp if stamp is not None else Time())
    lo, hi = np.asarray(scenario.bounds_min, float), np.asarray(scenario.bounds_max, float)
    return header, lo, hi, float(max(hi[0] - lo[0], hi[1] - lo[1]))


def world_markers(
    scenario, stamp: Optional[Time] = None, terrain_grid: int = TERRAIN_GRID
) -> MarkerArray:
    """Build the world alone (``~/markers``): DELETEALL, terrain, bounds, threats; large."""
    header, lo, hi, extent = _frame(scenario, stamp)
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    markers.append(_terrain_marker(header, scenario, terrain_grid))
    markers.append(_bounds_marker(header, lo, hi, 0.004 * extent))
    markers += _threat_markers(header, scenario, lo, hi, 0.03 * extent)
    return MarkerArray(markers=markers)


def plan_markers(
    scenario,
    start: Optional[Sequence[float]] = None,
    goal: Optional[Sequence[float]] = None,
    waypoints: Optional[np.ndarray] = None,
    path: Optional[np.ndarray] = None,
    stamp: Optional[Time] = None,
) -> MarkerArray:
    """Build the plan alone (``~/plan_markers``): DELETEALL, start, goal, waypoints, path."""
    header, _, _, extent = _frame(scenario, stamp)
    sphere, line = 0.025 * extent, 0.004 * extent
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for ns, point, color in (
        (NS_START, scenario.start if start is None else start, START_COLOR),
        (NS_GOAL, scenario.goal if goal is None else goal, GOAL_COLOR),
    ):
        markers.append(
            _marker(
                header,
                ns,
                0,
                Marker.SPHERE,
                color,
                (sphere,) * 3,
                np.asarray(point, dtype=float).reshape(3),
            )
        )
    if waypoints is not None and np.asarray(waypoints).size:
        m = _marker(
            header, NS_WAYPOINTS, 0, Marker.SPHERE_LIST, WAYPOINT_COLOR, (0.6 * sphere,) * 3
        )
        m.points = _points(waypoints)
        markers.append(m)
    if path is not None and np.asarray(path).size:
        m = _marker(header, NS_PATH, 0, Marker.LINE_STRIP, PATH_COLOR, (line, 0.0, 0.0))
        m.points = _points(path)
        markers.append(m)
    return MarkerArray(markers=markers)
