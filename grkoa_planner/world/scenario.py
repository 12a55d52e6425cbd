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
The world a plan lives in: Gaussian-hill terrain, threat cylinders and box bounds.

A ``Scenario`` is a frozen value, validated once at construction. It loads from the ROS
ROS parameters file (the same file the node takes with ``--params-file``),
whose keys may be dotted (``terrain.hills.x``) or nested (``terrain: {hills: {x: ...}}``),
under the node name ``grkoa_planner`` or the wildcard ``/**``.

Terrain (docs/ALGORITHMS.md, the seed's form)::

    z(x, y) = sum_i h_i exp(-((x - x_i) / sx_i)^2 - ((y - y_i) / sy_i)^2)

Threats are vertical cylinders ``(x_k, y_k, R_k)`` of unbounded height. With
``threats.from_hills: true`` every hill is a threat too, centred on the hill with radius
``threats.hill_radius_scale * max(sx, sy)`` (the GRKOA paper's reading: its threat term
measures the distance from the path to the hill centres, R_k being the hill radius). The
``effective_threats_*`` arrays hold the explicit threats followed by the hill threats; the
cost and ``check_path`` use them, while ``threats.x/y/radius`` stay the explicit ones.
"""

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
import os
from typing import Any, Mapping, Optional, Tuple

import numpy as np

from .hills import HillTerrain
from .raster import load_grid
from .terrain import Terrain
from ..errors import (
    BAD_CONFIG_FILE,
    INCONSISTENT_PARAMETERS,
    MISSING_PARAMETER,
    NOT_FINITE,
    PlanInputError,
    point_code,
    RESOURCE_LIMIT,
)
from ..limits import MAX_CONFIG_BYTES, MAX_COORDINATE, MAX_HILLS, MAX_THREATS, MIN_SPREAD, show
from ..settings import (
    check_number,
    PARAMETER_NAMES as SETTINGS_NAMES,
    PlannerSettings,
    unknown_keys_error,
)

NODE_KEYS = ('grkoa_planner', '/**/grkoa_planner', '/grkoa_planner', '/**')

TERRAIN_SOURCES = ('hills', 'grid')
# With no ceiling, a grid's default box reaches this far above its highest ground.
GRID_HEADROOM = 120.0


# Physical limits (coordinates, hill spreads, how many hills and threats, the size of a
# parameters file) are in limits.py, the table of every limit.

# Keys a parameters file may hold that neither the Scenario nor the planner settings use:
# the node's own parameters. Anything else is refused by from_dict as unknown.
NODE_ONLY_PARAMETERS = frozenset({'use_sim_time', 'require_scenario', 'strict_parameters'})
_NODE_ONLY_PREFIXES = ('qos_overrides.',)


# ---- UAV dynamics: the limits of the trajectory's time parametrisation (timing.py) ------
# Not part of the world a path is checked against: changing them re-times the path only.
# field -> (parameter name, default, upper limit, description); each must be > 0.
DYNAMICS = {
    'max_speed': (
        'uav.max_speed',
        5.0,
        1e3,
        'Largest speed |v| of the timed trajectory (~/trajectory, the stamps of '
        'planned_path), in frame units per second.',
    ),
    'max_acceleration': (
        'uav.max_acceleration',
        2.0,
        1e3,
        'Largest acceleration |a| of the timed trajectory, along and across '
        'the path together (curvature included), in frame units per '
        'second squared.',
    ),
}


# ---- the scenario's parameters: one declaration ---------------------------------------------
@dataclass(frozen=True)
class ScenarioParameter:
    """
    One scenario parameter: its dotted name, its Scenario field, its kind and its words.

    ``kind``: 'array' (one entry per hill or threat, ``group`` names the parallel arrays),
    'point' (three numbers), 'number', 'flag' or 'text'. ``world``: whether changing it
    changes the world a path is checked against (every parameter but the default start and
    goal). The node's descriptors, the parameters file's key check and the set of world
    parameters are all derived from this table.
    """

    name: str
    field: str
    kind: str
    description: str
    constraints: str = ''
    lo: Optional[float] = None  # numbers: the declared range
    hi: Optional[float] = None
    group: str = ''  # arrays: 'terrain.hills' or 'threats'
    world: bool = True


_HILL_WORDS = (
    'one entry per hill, all terrain.hills.* of equal length; spreads >= '
    f'{show(MIN_SPREAD)}, heights >= 0, |values| <= {show(MAX_COORDINATE)}'
)
_THREAT_WORDS = (
    "Left out: no threats when the terrain is given, the complex forest's threats when nothing is."
)
_HILL = 'Terrain z = sum h exp(-((x-x0)/sx)^2 - ((y-y0)/sy)^2): '
_POINT = 'three numbers x, y, z inside bounds.min..bounds.max, above terrain + clearance'

PARAMETERS: Tuple[ScenarioParameter, ...] = (
    ScenarioParameter(
        'frame_id',
        'frame_id',
        'text',
        'Frame of every pose and path. Poses in another frame are refused (no TF).',
        'non-empty',
    ),
    ScenarioParameter(
        'bounds.min',
        'bounds_min',
        'point',
        'Lower corner x, y, z of the planning box.',
        'three numbers, < max',
    ),
    ScenarioParameter(
        'bounds.max',
        'bounds_max',
        'point',
        'Upper corner x, y, z of the planning box.',
        'three numbers, > min',
    ),
    ScenarioParameter(
        'terrain.hills.x',
        'hills_x',
        'array',
        _HILL + 'x of each hill centre.',
        _HILL_WORDS,
        group='terrain.hills',
    ),
    ScenarioParameter(
        'terrain.hills.y',
        'hills_y',
        'array',
        _HILL + 'y of each hill centre.',
        _HILL_WORDS,
        group='terrain.hills',
    ),
    ScenarioParameter(
        'terrain.hills.height',
        'hills_height',
        'array',
        _HILL + 'height h of each hill.',
        _HILL_WORDS,
        group='terrain.hills',
    ),
    ScenarioParameter(
        'terrain.hills.spread_x',
        'hills_spread_x',
        'array',
        _HILL + 'spread sx of each hill along x.',
        _HILL_WORDS,
        group='terrain.hills',
    ),
    ScenarioParameter(
        'terrain.hills.spread_y',
        'hills_spread_y',
        'array',
        _HILL + 'spread sy of each hill along y.',
        _HILL_WORDS,
        group='terrain.hills',
    ),
    ScenarioParameter(
        'threats.x',
        'threats_x',
        'array',
        'Vertical threat cylinders: x of each threat cylinder axis. ' + _THREAT_WORDS,
        'all threats.* of equal length; radii > 0',
        group='threats',
    ),
    ScenarioParameter(
        'threats.y',
        'threats_y',
        'array',
        'Vertical threat cylinders: y of each threat cylinder axis. ' + _THREAT_WORDS,
        'all threats.* of equal length; radii > 0',
        group='threats',
    ),
    ScenarioParameter(
        'threats.radius',
        'threats_radius',
        'array',
        'Vertical threat cylinders: radius R of each threat cylinder. ' + _THREAT_WORDS,
        'all threats.* of equal length; radii > 0',
        group='threats',
    ),
    ScenarioParameter(
        'threats.from_hills',
        'threats_from_hills',
        'flag',
        "The GRKOA paper's threat model: every hill is also a threat cylinder "
        'around its centre, of radius threats.hill_radius_scale * max(spread_x, '
        'spread_y), beside the threats.* cylinders.',
        'true or false',
    ),
    ScenarioParameter(
        'threats.hill_radius_scale',
        'hill_radius_scale',
        'number',
        'Radius of each hill threat (threats.from_hills) as a multiple of the '
        'larger spread of its hill; the paper does not define the hill radius '
        '(1.0 and 0.5 are compared in docs/RESULTS.md).',
        '> 0',
        0.0,
        MAX_COORDINATE,
    ),
    ScenarioParameter(
        'uav.diameter',
        'uav_diameter',
        'number',
        'UAV diameter D: a path must stay farther than R + D from a threat axis.',
        '> 0',
        0.0,
        MAX_COORDINATE,
    ),
    ScenarioParameter(
        'uav.safety_margin',
        'safety_margin',
        'number',
        'Safety margin S: width of the threat-cost band beyond R + D.',
        '',
        0.0,
        MAX_COORDINATE,
    ),
    ScenarioParameter(
        'uav.clearance',
        'clearance',
        'number',
        'Minimum height of the path above the terrain.',
        '',
        0.0,
        MAX_COORDINATE,
    ),
    ScenarioParameter(
        'start',
        'start',
        'point',
        'Default start, used until a start_pose arrives (setting it replaces '
        'the current start). Accepted wherever it lies: a start inside a threat '
        'or under the terrain is reported, and goals are refused until it '
        'moves.',
        _POINT,
        world=False,
    ),
    ScenarioParameter(
        'goal',
        'goal',
        'point',
        'Default goal: what ~/get_plan plans to when its goal has an empty frame_id.',
        _POINT,
        world=False,
    ),
    *(
        ScenarioParameter(name, f, 'number', doc, f'> 0 and <= {hi:g}', 0.0, hi, world=False)
        for f, (name, _, hi, doc) in DYNAMICS.items()
    ),
    # Terrain kinds (world/): hills (the arrays above) or an elevation raster; the ceiling.
    ScenarioParameter(
        'terrain.source',
        'terrain_source',
        'text',
        'Kind of terrain: hills (terrain.hills.*) or grid (an elevation raster, '
        'terrain.grid.file; terrain.hills.* must then be empty).',
        'hills or grid',
    ),
    ScenarioParameter(
        'terrain.grid.file',
        'grid_file',
        'text',
        'Elevation raster of terrain.source grid: a GeoTIFF (its transform and '
        'CRS; EPSG:4326 is reprojected to the UTM zone of its centre) or a .npy '
        'array (rows = y, columns = x). Relative paths are taken from the '
        "parameters file's folder, then the working directory.",
        "a readable .tif/.tiff or .npy file ('' with hills)",
    ),
    ScenarioParameter(
        'terrain.grid.resolution',
        'grid_resolution',
        'pair',
        '.npy only: cell size [dx, dy] of the raster, in frame units.',
        'two numbers > 0 for a .npy grid',
    ),
    ScenarioParameter(
        'terrain.grid.origin',
        'grid_origin',
        'pair',
        '.npy only: world [x, y] of the centre of cell [0, 0].',
        'two numbers',
    ),
    ScenarioParameter(
        'terrain.grid.nodata',
        'grid_nodata',
        'text',
        'Cells without data: refuse (the raster is refused, naming where they '
        'are) or fill (from their neighbours).',
        'refuse or fill',
    ),
    ScenarioParameter(
        'terrain.grid.offset',
        'grid_offset',
        'number',
        'Added to every height of the raster (a datum change).',
        '',
        -MAX_COORDINATE,
        MAX_COORDINATE,
    ),
    ScenarioParameter(
        'terrain.grid.canopy_file',
        'grid_canopy_file',
        'text',
        'Optional second raster added on top of terrain.grid.file (a canopy '
        'height model over a DTM), on the same grid.',
        "a file, or ''",
    ),
    ScenarioParameter(
        'uav.max_height_agl',
        'max_height_agl',
        'number',
        'Ceiling above ground on every point of every segment (120 m is the '
        'usual regulatory limit); 0: none.',
        '>= 0; 0 or > uav.clearance',
        0.0,
        MAX_COORDINATE,
    ),
)
PARAMETERS_BY_NAME = {p.name: p for p in PARAMETERS}
# Scenario field -> dotted parameter name, for every scenario parameter.
PARAMETER_NAMES = {p.field: p.name for p in PARAMETERS}
SCENARIO_NAMES = frozenset(PARAMETER_NAMES.values())
# The parameters that make up the world a path is checked against.
WORLD_NAMES = frozenset(p.name for p in PARAMETERS if p.world)
HILL_ARRAYS = tuple(p.name for p in PARAMETERS if p.group == 'terrain.hills')
THREAT_ARRAYS = tuple(p.name for p in PARAMETERS if p.group == 'threats')
_ARRAY_KEYS = {p.field: p.name for p in PARAMETERS if p.kind == 'array'}
# What the ground (the terrain and the box it is bounded by) is made of.
GROUND_FIELDS = (
    'hills_x',
    'hills_y',
    'hills_height',
    'hills_spread_x',
    'hills_spread_y',
    'bounds_min',
    'bounds_max',
    'terrain_source',
    'grid_file',
    'grid_resolution',
    'grid_origin',
    'grid_nodata',
    'grid_offset',
    'grid_canopy_file',
)
_POINT_KEYS = {p.field: p.name for p in PARAMETERS if p.kind == 'point'}
_NUMBER_KEYS = {p.field: p.name for p in PARAMETERS if p.kind == 'number'}
_DYNAMICS_KEYS = {f: spec[0] for f, spec in DYNAMICS.items()}
DYNAMICS_NAMES = frozenset(_DYNAMICS_KEYS.values())


def _vec(name: str, value: Any, size: Optional[int] = None, limit: bool = True) -> np.ndarray:
    """Convert to a read-only float vector, or raise PlanInputError naming the field."""
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise PlanInputError(f'{name}={value!r} is not a list of numbers', name) from None
    if size is not None and a.size != size:
        raise PlanInputError(f'{name}={value!r} must have {size} numbers, not {a.size}', name)
    if not np.all(np.isfinite(a)):
        raise PlanInputError(f'{name}={value!r} has a non-finite number', name, NOT_FINITE)
    if limit and np.any(np.abs(a) > MAX_COORDINATE):
        i = int(np.argmax(np.abs(a) > MAX_COORDINATE))
        raise PlanInputError(
            f'{name}[{i}]={a[i]:g} is beyond the limit of +-{MAX_COORDINATE:g}', name
        )
    a.setflags(write=False)
    return a


def _num(name: str, value: Any) -> float:
    return check_number(name, value, -MAX_COORDINATE, MAX_COORDINATE)


@dataclass(frozen=True, eq=False)
class Scenario:
    """Terrain, threats, bounds and UAV geometry; validated at construction."""

    hills_x: Any = ()
    hills_y: Any = ()
    hills_height: Any = ()
    hills_spread_x: Any = ()
    hills_spread_y: Any = ()
    threats_x: Any = ()
    threats_y: Any = ()
    threats_radius: Any = ()
    bounds_min: Any = None  # None: (0, 0, 0), or a grid's own extent
    bounds_max: Any = None  # None: (100, 100, 250), or a grid's own extent
    uav_diameter: float = 1.0  # D: a threat axis must be farther than R_k + D
    safety_margin: float = 5.0  # S: width of the threat-cost band beyond R_k + D
    clearance: float = 2.0  # minimum height above the terrain
    start: Any = (10.0, 10.0, 50.0)
    goal: Any = (94.0, 89.0, 150.0)
    frame_id: str = 'map'
    threats_from_hills: bool = False  # every hill is also a threat cylinder
    hill_radius_scale: float = 1.0  # its radius: scale * max(sx, sy)
    max_speed: float = DYNAMICS['max_speed'][1]  # uav.max_speed
    max_acceleration: float = DYNAMICS['max_acceleration'][1]  # uav.max_acceleration
    extra: Mapping[str, Any] = field(default_factory=dict)  # other params (planner.*)
    terrain_source: str = 'hills'  # hills | grid (terrain.grid.*)
    grid_file: str = ''
    grid_resolution: Any = (0.0, 0.0)
    grid_origin: Any = (0.0, 0.0)
    grid_nodata: str = 'refuse'
    grid_offset: float = 0.0
    grid_canopy_file: str = ''
    max_height_agl: float = 0.0  # ceiling above ground, every point (0: none)

    def __post_init__(self):
        set_ = object.__setattr__
        for f in _ARRAY_KEYS:
            set_(self, f, _vec(PARAMETER_NAMES[f], getattr(self, f)))
        self._set_terrain()  # a grid's raster, and the box it fills in
        for f in _POINT_KEYS:
            set_(self, f, _vec(PARAMETER_NAMES[f], getattr(self, f), 3))
        for f in _NUMBER_KEYS:
            set_(self, f, _num(PARAMETER_NAMES[f], getattr(self, f)))
        self._check_lengths(
            'terrain.hills',
            ('hills_x', 'hills_y', 'hills_height', 'hills_spread_x', 'hills_spread_y'),
        )
        self._check_lengths('threats', ('threats_x', 'threats_y', 'threats_radius'))
        spread = f'> 0, and at least {MIN_SPREAD:g} (a narrower hill is a needle, not terrain)'
        for f, low, words in (
            ('hills_spread_x', MIN_SPREAD, spread),
            ('hills_spread_y', MIN_SPREAD, spread),
            ('threats_radius', 0.0, '> 0'),
            ('hills_height', 0.0, '>= 0'),
        ):
            a = getattr(self, f)
            bad = (
                a < low if f in ('hills_height', 'hills_spread_x', 'hills_spread_y') else a <= low
            )
            if np.any(bad):
                i = int(np.argmax(bad))
                raise PlanInputError(
                    f'{PARAMETER_NAMES[f]}[{i}]={a[i]} must be {words}', PARAMETER_NAMES[f]
                )
        for group, n, limit in (
            ('terrain.hills', self.n_hills, MAX_HILLS),
            ('threats', self.n_threats, MAX_THREATS),
        ):
            if n > limit:
                raise PlanInputError(
                    f'{group}: {n} entries; the limit is {limit}', f'{group}.x', RESOURCE_LIMIT
                )
        lo, hi = self.bounds_min, self.bounds_max
        for j, axis in enumerate('xyz'):
            if not lo[j] < hi[j]:
                raise PlanInputError(
                    f'bounds.min {axis}={lo[j]} must be below bounds.max {axis}={hi[j]}',
                    'bounds.min',
                )
        for f, lo_, lo_open in (
            ('uav_diameter', 0.0, True),
            ('safety_margin', 0.0, False),
            ('clearance', 0.0, False),
        ):
            check_number(PARAMETER_NAMES[f], getattr(self, f), lo_, MAX_COORDINATE, lo_open)
        if not isinstance(self.threats_from_hills, (bool, np.bool_)):
            raise PlanInputError(
                f'threats.from_hills={self.threats_from_hills!r} must be true or false',
                field='threats.from_hills',
            )
        set_(self, 'threats_from_hills', bool(self.threats_from_hills))
        if not self.hill_radius_scale > 0:
            raise PlanInputError(
                f'threats.hill_radius_scale={self.hill_radius_scale:g} must be > 0',
                field='threats.hill_radius_scale',
            )
        self._set_effective_threats()
        for f, (name, _, hi, _) in DYNAMICS.items():
            set_(self, f, check_number(name, getattr(self, f), 0.0, hi, lo_open=True))
        if not isinstance(self.frame_id, str) or not self.frame_id:
            raise PlanInputError(
                f'frame_id={self.frame_id!r} must be a non-empty string', 'frame_id'
            )
        if not isinstance(self.extra, Mapping):
            raise PlanInputError(f'extra={self.extra!r} must be a mapping', 'extra')
        set_(self, 'extra', dict(self.extra))
        self._finish_terrain()
        # The default start and goal need only be points here: where they lie is checked
        # when they are planned from or to (check_point, PathCost). A world is a fact, and
        # one that puts them inside a threat or under the ground is still that world.

    # ---- terrain kinds and the ceiling (world/) -----------------------------------------
    def _set_terrain(self):
        """Validate terrain.source, terrain.grid.* and the ceiling; load a grid; fill bounds."""
        set_ = object.__setattr__
        if self.terrain_source not in TERRAIN_SOURCES:
            raise PlanInputError(
                f'terrain.source={self.terrain_source!r} must be one of '
                f'{", ".join(TERRAIN_SOURCES)}',
                'terrain.source',
            )
        set_(self, 'max_height_agl', _num('uav.max_height_agl', self.max_height_agl))
        set_(self, 'grid_offset', _num('terrain.grid.offset', self.grid_offset))
        for f in ('grid_resolution', 'grid_origin'):
            set_(self, f, _vec(PARAMETER_NAMES[f], getattr(self, f), 2))
        for f in ('grid_file', 'grid_canopy_file', 'grid_nodata'):
            if not isinstance(getattr(self, f), str):
                raise PlanInputError(
                    f'{PARAMETER_NAMES[f]}={getattr(self, f)!r} must be a string',
                    PARAMETER_NAMES[f],
                )
        if self.max_height_agl < 0:
            raise PlanInputError(
                f'uav.max_height_agl={self.max_height_agl:g} must be >= 0 (0: no ceiling)',
                'uav.max_height_agl',
            )
        if self.terrain_source == 'hills':
            terrain = None
            defaults = ((0.0, 0.0, 0.0), (100.0, 100.0, 250.0))
        else:
            if self.hills_x.size:
                raise PlanInputError(
                    f'terrain.hills.x has {self.hills_x.size} hills but '
                    'terrain.source is grid: leave terrain.hills.* out',
                    'terrain.hills.x',
                    INCONSISTENT_PARAMETERS,
                )
            if not self.grid_file:
                raise PlanInputError(
                    "terrain.grid.file='' must name a GeoTIFF or .npy file "
                    'with terrain.source: grid',
                    'terrain.grid.file',
                    MISSING_PARAMETER,
                )
            npy = self.grid_file.lower().endswith('.npy')
            terrain = load_grid(
                self.grid_file,
                self.grid_resolution if npy else None,
                self.grid_origin if npy else None,
                self.grid_nodata,
                self.grid_offset,
                self.grid_canopy_file,
            )
            x0, x1, y0, y1 = terrain.extent
            low, high = terrain.height_range()
            top = high + (self.max_height_agl if self.max_height_agl > 0 else GRID_HEADROOM)
            defaults = ((x0, y0, low), (x1, y1, top))
        for f, d in zip(('bounds_min', 'bounds_max'), defaults):
            if getattr(self, f) is None:
                set_(self, f, d)
        set_(self, '_terrain', terrain)

    def _finish_terrain(self):
        """Build the hill terrain (once the box is known); check the box against a grid."""
        if self.terrain_source == 'hills':
            object.__setattr__(
                self,
                '_terrain',
                HillTerrain(
                    self.hills_x,
                    self.hills_y,
                    self.hills_height,
                    self.hills_spread_x,
                    self.hills_spread_y,
                    self.bounds_min,
                    self.bounds_max,
                ),
            )
        else:
            x0, x1, y0, y1 = self._terrain.extent
            lo, hi = self.bounds_min, self.bounds_max
            slack = 1e-9 * max(1.0, abs(x1), abs(y1))
            if lo[0] < x0 - slack or lo[1] < y0 - slack:
                raise PlanInputError(
                    f'bounds.min={lo.tolist()} is outside the raster, which '
                    f'spans x {x0:g}..{x1:g}, y {y0:g}..{y1:g}',
                    'bounds.min',
                )
            if hi[0] > x1 + slack or hi[1] > y1 + slack:
                raise PlanInputError(
                    f'bounds.max={hi.tolist()} is outside the raster, which '
                    f'spans x {x0:g}..{x1:g}, y {y0:g}..{y1:g}',
                    'bounds.max',
                )
        if 0 < self.max_height_agl <= self.clearance:
            raise PlanInputError(
                f'uav.max_height_agl={self.max_height_agl:g} must be above '
                f'uav.clearance={self.clearance:g} (or 0: no ceiling)',
                'uav.max_height_agl',
            )

    @property
    def terrain(self) -> Terrain:
        """Return the ground: hills or a grid, behind one interface (world/terrain.py)."""
        return self._terrain

    def _check_lengths(self, group: str, fields: Tuple[str, ...]):
        sizes = {PARAMETER_NAMES[f]: getattr(self, f).size for f in fields}
        if len(set(sizes.values())) > 1:
            listed = ', '.join(f'{k} has {v}' for k, v in sizes.items())
            raise PlanInputError(
                f'{group} arrays must have equal lengths: {listed}',
                f'{group}.x',
                INCONSISTENT_PARAMETERS,
            )

    def _set_effective_threats(self):
        """Explicit threats, then one per hill if threats.from_hills: read-only arrays."""
        x, y, r = self.threats_x, self.threats_y, self.threats_radius
        if self.threats_from_hills and self.n_hills:
            x = np.concatenate([x, self.hills_x])
            y = np.concatenate([y, self.hills_y])
            r = np.concatenate(
                [r, self.hill_radius_scale * np.maximum(self.hills_spread_x, self.hills_spread_y)]
            )
            for a in (x, y, r):
                a.setflags(write=False)
        object.__setattr__(self, 'effective_threats_x', x)
        object.__setattr__(self, 'effective_threats_y', y)
        object.__setattr__(self, 'effective_threats_radius', r)

    # ---- geometry -----------------------------------------------------------------------
    @property
    def n_hills(self) -> int:
        return int(self.hills_x.size)

    @property
    def n_threats(self) -> int:
        """Explicit threats (threats.x/y/radius)."""
        return int(self.threats_x.size)

    @property
    def n_effective_threats(self) -> int:
        """Threats the cost and check_path see: explicit ones, then hill threats."""
        return int(self.effective_threats_x.size)

    def describe_threat(self, k: int) -> str:
        """Name effective threat k: 'threat k' or 'hill threat i' (hill i's cylinder)."""
        return f'threat {k}' if k < self.n_threats else f'hill threat {k - self.n_threats}'

    def terrain_height(self, x, y) -> np.ndarray:
        """Terrain z at points (x, y) of any matching shape (``terrain.height``)."""
        return self._terrain.height(x, y)

    @cached_property
    def curvature_bound(self) -> float:
        """
        Return the terrain's bound on |d^2 z / ds^2| over the box (its curvature_bound).

        For hills it is the costly set-up of a world (world/hills.py), cached here so that
        the node can hand it on to a scenario with the same terrain (ros/parameter_handler.py).
        """
        return self._terrain.curvature_bound

    def check_point(self, name: str, point: Any) -> np.ndarray:
        """
        Validate a start or goal; return it as a read-only (3,) array.

        Raises PlanInputError naming ``name`` (code ``point_code(name, ...)``) when a number
        is not finite, the point lies outside the bounds, below the terrain plus clearance,
        or within R_k + D of a threat axis.
        """
        p = _vec(name, point, 3, limit=False)  # the bounds check below limits it
        for j, axis in enumerate('xyz'):
            if not self.bounds_min[j] <= p[j] <= self.bounds_max[j]:
                raise PlanInputError(
                    f'{name} {axis}={p[j]:g} is outside the bounds '
                    f'[{self.bounds_min[j]:g}, {self.bounds_max[j]:g}]',
                    name,
                    point_code(name, 'bounds'),
                )
        ground = float(self.terrain_height(p[0], p[1]))
        if not p[2] >= ground + self.clearance:
            raise PlanInputError(
                f'{name} z={p[2]:g} is below the terrain ({ground:.2f}) plus '
                f'clearance {self.clearance:g}',
                name,
                point_code(name, 'terrain'),
            )
        if self.max_height_agl > 0 and not p[2] <= ground + self.max_height_agl:
            raise PlanInputError(
                f'{name} z={p[2]:g} is above the terrain ({ground:.2f}) plus '
                f'the ceiling uav.max_height_agl {self.max_height_agl:g}',
                name,
                point_code(name, 'ceiling'),
            )
        if self.n_threats:
            d = np.hypot(p[0] - self.threats_x, p[1] - self.threats_y)
            reach = self.threats_radius + self.uav_diameter
            if np.any(d <= reach):
                k = int(np.argmax(d <= reach))
                raise PlanInputError(
                    f'{name} ({p[0]:g}, {p[1]:g}) is inside threat {k} at '
                    f'({self.threats_x[k]:g}, {self.threats_y[k]:g}): distance {d[k]:.2f} '
                    f'<= radius {self.threats_radius[k]:g} + UAV diameter '
                    f'{self.uav_diameter:g}',
                    name,
                    point_code(name, 'threat'),
                )
        if self.n_effective_threats > self.n_threats:
            k0 = self.n_threats
            d = np.hypot(
                p[0] - self.effective_threats_x[k0:], p[1] - self.effective_threats_y[k0:]
            )
            radius = self.effective_threats_radius[k0:]
            inside = d <= radius + self.uav_diameter
            if np.any(inside):
                i = int(np.argmax(inside))
                raise PlanInputError(
                    f'{name} ({p[0]:g}, {p[1]:g}) is inside the threat of hill {i} at '
                    f'({self.hills_x[i]:g}, {self.hills_y[i]:g}) (threats.from_hills): '
                    f'distance {d[i]:.2f} <= radius {radius[i]:g} '
                    f'(threats.hill_radius_scale {self.hill_radius_scale:g} x max spread) '
                    f'+ UAV diameter {self.uav_diameter:g}',
                    field=name,
                    code=point_code(name, 'threat'),
                )
        return p

    # ---- loading ------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, params: Mapping[str, Any], base_dir: Optional[str] = None) -> 'Scenario':
        """
        Build from a parameter mapping (dotted or nested keys, optionally node-wrapped).

        Every key must be a scenario field, a planner setting (settings.py) or one of the
        node's own parameters: an unknown key is refused (UNKNOWN_PARAMETER), naming each
        one with a suggestion for near misses. The planner settings are validated too and
        kept in ``extra``.
        """
        flat = flatten_parameters(params)
        hills = flat.get('terrain.source', 'hills') == 'hills'
        missing = [name for name in HILL_ARRAYS if hills and name not in flat]
        if missing:
            raise PlanInputError(
                f'scenario is missing {", ".join(missing)}', missing[0], MISSING_PARAMETER
            )
        known = set(SCENARIO_NAMES) | set(SETTINGS_NAMES)
        unknown = [
            k
            for k in flat
            if k not in known
            and k not in NODE_ONLY_PARAMETERS
            and not str(k).startswith(_NODE_ONLY_PREFIXES)
        ]
        if unknown:
            raise unknown_keys_error(map(str, unknown), sorted(known))
        kwargs = {}
        for f, key in PARAMETER_NAMES.items():
            if key in flat:
                kwargs[f] = flat.pop(key)
        for f in ('grid_file', 'grid_canopy_file'):  # relative to the parameters file
            v = kwargs.get(f)
            if (
                base_dir
                and isinstance(v, str)
                and v
                and not os.path.isabs(v)
                and os.path.exists(os.path.join(base_dir, v))
            ):
                kwargs[f] = os.path.join(base_dir, v)
        PlannerSettings.from_parameters(flat)  # refuse bad planner values here
        return cls(**kwargs, extra=flat)

    @classmethod
    def from_yaml(cls, path) -> 'Scenario':
        """
        Load a ROS parameters file (the same file the node takes with --params-file).

        Refused with code BAD_CONFIG_FILE, naming the file: an unreadable file, one over
        MAX_CONFIG_BYTES, one that is not UTF-8 text, not YAML, or not a mapping, and YAML
        anchors and aliases (a few aliases can expand into gigabytes).
        """
        name = str(path)

        def bad(why: str) -> PlanInputError:
            return PlanInputError(f'config file {name!r} {why}', 'config', BAD_CONFIG_FILE)

        try:
            with open(path, 'rb') as fh:
                raw = fh.read(MAX_CONFIG_BYTES + 1)
        except OSError as exc:
            raise bad(f'cannot be read: {exc.strerror}') from None
        if len(raw) > MAX_CONFIG_BYTES:
            raise bad(f'is larger than the limit of {MAX_CONFIG_BYTES} bytes')
        try:
            text = raw.decode('utf-8')
        except UnicodeDecodeError as exc:
            raise bad(f'is not UTF-8 text (byte {exc.start})') from None
        data = _load_yaml(text, bad)
        if not isinstance(data, Mapping):
            raise bad('does not hold a mapping')
        try:
            return cls.from_dict(data, base_dir=os.path.dirname(os.path.abspath(name)))
        except PlanInputError as exc:
            raise exc.with_prefix(name) from None
        except ValueError as exc:
            raise PlanInputError(f'{name}: {exc}', 'config') from None

    def to_parameters(self) -> dict:
        """Return the dotted-name parameter mapping of this scenario (inverse of from_dict)."""
        out = {}
        for p in PARAMETERS:
            value = getattr(self, p.field)
            if p.kind in ('array', 'point', 'pair'):
                out[p.name] = [float(v) for v in value]
            elif p.kind == 'number':
                out[p.name] = float(value)
            else:
                out[p.name] = value
        out.update(self.extra)
        return out

    def replace(self, **changes) -> 'Scenario':
        """Return a copy with some fields changed (validated again; set-up kept if it can)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise unknown_keys_error(unknown, [f.name for f in dataclasses.fields(self)])
        new = dataclasses.replace(self, **changes)
        new.adopt_setup(self)
        return new

    def adopt_setup(self, other: 'Scenario') -> None:
        """
        Take ``other``'s costly set-up (the curvature bound) if it stands on the same ground.

        The bound depends on the hills and the box only: a scenario that differs in threats,
        start, goal or UAV reuses it, bit for bit; one on new ground computes its own. A
        raster is the same ground only if its heights are (the same sha256): a file
        rewritten in place and named again is read again, and used.
        """
        if other is self or not all(
            np.array_equal(getattr(self, f), getattr(other, f)) for f in GROUND_FIELDS
        ):
            return
        if getattr(self._terrain, 'digest', None) != getattr(other._terrain, 'digest', None):
            return
        object.__setattr__(self, '_terrain', other._terrain)  # its caches come along
        cached = other.__dict__.get('curvature_bound')
        if cached is not None and 'curvature_bound' not in self.__dict__:
            self.__dict__['curvature_bound'] = cached


def _load_yaml(text: str, bad):
    """safe_load, refusing anchors and aliases; ``bad(why)`` makes the error."""
    import yaml  # deferred: only loading needs it

    class _NoAliasLoader(yaml.SafeLoader):
        def compose_node(self, parent, index):
            event = self.peek_event()
            if isinstance(event, yaml.AliasEvent) or getattr(event, 'anchor', None):
                mark = event.start_mark
                raise bad(
                    f'uses a YAML anchor or alias (line {mark.line + 1}); they are not allowed'
                )
            return super().compose_node(parent, index)

    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        raise bad(f'is not valid YAML: {exc}') from None


def flatten_parameters(params: Mapping[str, Any]) -> dict:
    """Unwrap ``<node>: ros__parameters:`` and flatten nested keys into dotted names."""
    params = dict(params)
    for key in NODE_KEYS:
        if key in params and isinstance(params[key], Mapping):
            params = dict(params[key])
            break
    if 'ros__parameters' in params and isinstance(params['ros__parameters'], Mapping):
        params = dict(params['ros__parameters'])
    flat = {}

    def walk(prefix, node):
        for k, v in node.items():
            name = f'{prefix}.{k}' if prefix else str(k)
            if isinstance(v, Mapping):
                walk(name, v)
            else:
                flat[name] = v

    walk('', params)
    return flat
