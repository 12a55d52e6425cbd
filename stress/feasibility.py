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
An independent judge of published paths: the scenario re-read, the checks re-written.

Nothing here imports the planner. ``World`` reads the scenario's ROS parameters file with
plain YAML, and ``World.check`` decides whether a polyline is flyable by its own code:

- every segment is sampled every ``spacing`` units (0.02 by default, ~8,500 points on a
  170-unit path) and each sample must lie inside the box and at least ``uav.clearance``
  above the terrain, evaluated hill by hill from the Gaussian formula (docs/ALGORITHMS.md §5.2),
  or, for ``terrain.source: grid``, bilinearly between the raster's cell centres as this
  module reads them itself (numpy for .npy; rasterio for a GeoTIFF in a metric CRS, in the
  local frame of its lower-left corner), and at most ``uav.max_height_agl`` above it;
- each segment's closest approach to each threat axis is found by projecting the axis onto
  the segment (exact for a straight segment) and must exceed ``radius + uav.diameter``.

The planner's own verdict (``grkoa_planner.path.cost.check_path``) is deliberately not used: if
both shared a bug, a path into a hill would pass both.
"""

from dataclasses import dataclass
import math
import os
from typing import Any, List, Mapping, Optional, Sequence

import numpy as np
import yaml

# Rounding slack of the comparisons, far below any physical size of the scenario.
TOLERANCE = 1e-9


def _parameters(data: Mapping[str, Any]) -> dict:
    """Flatten the ``ros__parameters`` mapping of a parameters file (any node key)."""
    for value in data.values():
        if isinstance(value, Mapping) and 'ros__parameters' in value:
            data = value['ros__parameters']
            break
    flat = {}

    def walk(prefix, node):
        for key, value in node.items():
            name = f'{prefix}.{key}' if prefix else str(key)
            if isinstance(value, Mapping):
                walk(name, value)
            else:
                flat[name] = value

    walk('', data)
    return flat


@dataclass(frozen=True)
class Verdict:
    """What ``World.check`` found on one path."""

    ok: bool
    problems: List[str]
    min_clearance: float  # smallest z - terrain over the samples
    min_threat_gap: float  # smallest distance to a threat axis minus (radius + D)
    samples: int  # points checked


class World:
    """Terrain, threats, bounds and UAV size, as written in the parameters file."""

    def __init__(self, params: Mapping[str, Any], base_dir: str = '.'):
        p = dict(params)
        self.params = p
        self.grid = None
        self.hills = []
        self.ceiling = float(p.get('uav.max_height_agl', 0.0))
        if p.get('terrain.source', 'hills') == 'grid':
            self.grid = _Raster(p, base_dir)
            x0, x1, y0, y1 = self.grid.extent
            top = self.grid.Z.max() + (self.ceiling if self.ceiling > 0 else 120.0)
            default_lo, default_hi = (x0, y0, self.grid.Z.min()), (x1, y1, top)
        else:
            self.hills = [
                tuple(float(v) for v in h)
                for h in zip(
                    p['terrain.hills.x'],
                    p['terrain.hills.y'],
                    p['terrain.hills.height'],
                    p['terrain.hills.spread_x'],
                    p['terrain.hills.spread_y'],
                )
            ]
            default_lo, default_hi = (0.0, 0.0, 0.0), (100.0, 100.0, 250.0)
        self.lo = np.array(p.get('bounds.min', default_lo), dtype=float)
        self.hi = np.array(p.get('bounds.max', default_hi), dtype=float)
        self.threats = [
            tuple(float(v) for v in t)
            for t in zip(
                p.get('threats.x', ()), p.get('threats.y', ()), p.get('threats.radius', ())
            )
        ]
        if p.get('threats.from_hills', False) is True:
            # The paper's threat model: a cylinder over every hill, of radius scale times
            # the hill's larger spread.
            scale = float(p.get('threats.hill_radius_scale', 1.0))
            self.threats += [(x0, y0, scale * max(sx, sy)) for x0, y0, _, sx, sy in self.hills]
        self.diameter = float(p['uav.diameter'])
        self.clearance = float(p['uav.clearance'])
        self.start = np.array(p['start'], dtype=float)
        self.frame_id = str(p.get('frame_id', 'map'))
        self.samples = int(p.get('planner.samples', 100))

    @classmethod
    def from_file(cls, path) -> 'World':
        with open(path, 'r', encoding='utf-8') as fh:
            return cls(
                _parameters(yaml.safe_load(fh)), os.path.dirname(os.path.abspath(str(path)))
            )

    # ---- geometry ------------------------------------------------------------------------
    def terrain(self, x, y) -> np.ndarray:
        """Terrain z = sum h exp(-((x - x0) / sx)^2 - ((y - y0) / sy)^2), hill by hill."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if self.grid is not None:
            return self.grid.height(x, y)
        z = np.zeros(np.broadcast(x, y).shape)
        for x0, y0, h, sx, sy in self.hills:
            z += h * np.exp(-(((x - x0) / sx) ** 2) - ((y - y0) / sy) ** 2)
        return z

    def point_problem(self, p: Sequence[float], margin: float = 0.0) -> Optional[str]:
        """Why a start or goal would be refused (None when it is valid), with a margin."""
        p = np.asarray(p, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            return 'not three finite numbers'
        if np.any(p < self.lo + margin) or np.any(p > self.hi - margin):
            return 'outside the bounds'
        if p[2] < float(self.terrain(p[0], p[1])) + self.clearance + margin:
            return 'under the terrain'
        if self.ceiling > 0 and p[2] > float(self.terrain(p[0], p[1])) + self.ceiling - margin:
            return 'above the ceiling'
        for k, (tx, ty, r) in enumerate(self.threats):
            if math.hypot(p[0] - tx, p[1] - ty) <= r + self.diameter + margin:
                return f'inside threat {k}'
        return None

    def random_point(
        self, rng: np.random.Generator, margin: float = 2.0, max_height: float = 120.0
    ) -> np.ndarray:
        """Draw a valid start or goal: uniform in x, y; up to max_height above the clearance."""
        for _ in range(10000):
            x, y = rng.uniform(self.lo[:2] + margin, self.hi[:2] - margin)
            ground = float(self.terrain(x, y)) + self.clearance
            top = min(ground + max_height, self.hi[2] - margin)
            if self.ceiling > 0:
                top = min(top, ground - self.clearance + self.ceiling - margin)
            if top <= ground + margin:
                continue
            p = np.array([x, y, rng.uniform(ground + margin, top)])
            if self.point_problem(p, margin) is None:
                return p
        raise RuntimeError('no valid point found in 10000 draws')

    def random_pair(self, rng: np.random.Generator, min_distance: float = 20.0):
        while True:
            a, b = self.random_point(rng), self.random_point(rng)
            if np.linalg.norm(a - b) >= min_distance:
                return a, b

    # ---- the verdict ---------------------------------------------------------------------
    def check(self, path: np.ndarray, spacing: float = 0.02) -> Verdict:
        """Judge a polyline (M, 3): bounds, terrain clearance, threat cylinders."""
        P = np.asarray(path, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 2:
            return Verdict(False, [f'shape {P.shape} is not (M >= 2, 3)'], -math.inf, -math.inf, 0)
        if not np.all(np.isfinite(P)):
            return Verdict(False, ['non-finite coordinates'], -math.inf, -math.inf, 0)
        pieces = []
        for a, b in zip(P[:-1], P[1:]):
            n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing)))
            t = np.arange(n)[:, None] / n
            pieces.append(a + t * (b - a))
        pieces.append(P[-1:])
        Q = np.concatenate(pieces)  # (q, 3)
        problems = []
        outside = np.any((Q < self.lo - TOLERANCE) | (Q > self.hi + TOLERANCE), axis=1)
        if outside.any():
            problems.append(
                f'{int(outside.sum())} samples outside the bounds, first at '
                f'{_xyz(Q[np.argmax(outside)])}'
            )
        height = Q[:, 2] - self.terrain(Q[:, 0], Q[:, 1])
        low = height < self.clearance - TOLERANCE
        if low.any():
            problems.append(
                f'{int(low.sum())} samples lower than {self.clearance:g} above '
                f'the terrain, first at {_xyz(Q[np.argmax(low)])} '
                f'({height[np.argmax(low)]:.3f} above)'
            )
        high = (height > self.ceiling + TOLERANCE) if self.ceiling > 0 else np.zeros(0, bool)
        if high.any():
            problems.append(
                f'{int(high.sum())} samples higher than {self.ceiling:g} above '
                f'the terrain, first at {_xyz(Q[np.argmax(high)])}'
            )
        gap = math.inf
        for k, (tx, ty, r) in enumerate(self.threats):
            d = _axis_distance(P[:, :2], np.array([tx, ty]))
            reach = r + self.diameter
            gap = min(gap, float(d.min()) - reach)
            if np.any(d <= reach + TOLERANCE):
                i = int(np.argmax(d <= reach + TOLERANCE))
                problems.append(
                    f'segment {i} passes {d[i]:.3f} from threat {k} axis '
                    f'(radius {r:g} + D {self.diameter:g})'
                )
        return Verdict(not problems, problems, float(height.min()), gap, len(Q))


class _Raster:
    """The grid as this judge reads it: heights at cell centres, bilinear between them."""

    def __init__(self, p: Mapping[str, Any], base_dir: str):
        name = str(p['terrain.grid.file'])
        path = name if os.path.isabs(name) else os.path.join(base_dir, name)
        if name.lower().endswith('.npy'):
            Z = np.load(path, allow_pickle=False).astype(float)
            self.dx, self.dy = (float(v) for v in p['terrain.grid.resolution'])
            self.x0, self.y0 = (float(v) for v in p.get('terrain.grid.origin', (0.0, 0.0)))
        else:
            import rasterio

            with rasterio.open(path) as ds:
                if ds.crs is None or not ds.crs.is_projected:
                    raise NotImplementedError(f'{name}: the judge reads metric CRSs only')
                Z = ds.read(1, masked=True).astype(float).filled(np.nan)
                a, e = ds.transform.a, ds.transform.e
            if e < 0:
                Z, e = Z[::-1], -e
            if a < 0:
                Z, a = Z[:, ::-1], -a
            self.dx, self.dy, self.x0, self.y0 = a, e, a / 2, e / 2
        if np.isnan(Z).any():
            if p.get('terrain.grid.nodata', 'refuse') != 'fill':
                raise ValueError(f'{name} has nodata cells')
            from scipy.ndimage import distance_transform_edt

            Z = Z[
                tuple(
                    distance_transform_edt(
                        np.isnan(Z), return_distances=False, return_indices=True
                    )
                )
            ]
        canopy = p.get('terrain.grid.canopy_file', '')
        if canopy:
            Z = (
                Z
                + _Raster(
                    {**p, 'terrain.grid.file': canopy, 'terrain.grid.canopy_file': ''}, base_dir
                ).Z
            )
        self.Z = Z + float(p.get('terrain.grid.offset', 0.0))
        ny, nx = self.Z.shape
        self.extent = (
            self.x0 - self.dx / 2,
            self.x0 + (nx - 0.5) * self.dx,
            self.y0 - self.dy / 2,
            self.y0 + (ny - 0.5) * self.dy,
        )

    def height(self, x, y) -> np.ndarray:
        ny, nx = self.Z.shape
        fx = np.clip((x - self.x0) / self.dx, 0, nx - 1)
        fy = np.clip((y - self.y0) / self.dy, 0, ny - 1)
        j = np.minimum(np.floor(fx).astype(int), nx - 2)
        i = np.minimum(np.floor(fy).astype(int), ny - 2)
        u, v = fx - j, fy - i
        Z = self.Z
        return (
            (1 - u) * (1 - v) * Z[i, j]
            + u * (1 - v) * Z[i, j + 1]
            + (1 - u) * v * Z[i + 1, j]
            + u * v * Z[i + 1, j + 1]
        )


def _axis_distance(xy: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Horizontal distance from point c to each segment xy[i] -> xy[i + 1]: (M - 1,)."""
    a, b = xy[:-1], xy[1:]
    ab = b - a
    length2 = np.einsum('ij,ij->i', ab, ab)
    safe = np.where(length2 > 0, length2, 1.0)
    t = np.where(length2 > 0, np.einsum('ij,ij->i', c - a, ab) / safe, 0.0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return np.hypot(closest[:, 0] - c[0], closest[:, 1] - c[1])


def _xyz(p) -> str:
    return '(' + ', '.join(f'{v:.2f}' for v in p) + ')'
