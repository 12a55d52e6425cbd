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
Loading an elevation raster into a ``GridTerrain``: GeoTIFF (rasterio) or .npy.

- **GeoTIFF**: the grid comes from the file's affine transform (north-up or south-up, no
  rotation). A projected CRS in metres is used as it is; a geographic CRS (EPSG:4326, as
  SRTM and Copernicus DEMs ship) is reprojected, bilinearly, to the UTM zone of the
  raster's centre (WGS 84 / UTM, EPSG:326zz north or 327zz south), and the border that
  the reprojection leaves uncovered is trimmed. A projected CRS in other units, or a file
  with no CRS, is refused with the fix. The planning frame is local: x, y are metres from
  the raster's lower-left corner (easting and northing minus that corner's), so the
  raster spans [0, width] x [0, height] and coordinates stay small.
- **.npy**: a 2-D array with no geo-metadata; ``resolution`` [dx, dy] and ``origin``
  [x, y] (the world position of the centre of cell [0, 0]) place it; row index = y,
  column index = x. NaN cells are nodata.

Nodata cells are refused by default, naming how many and where; with ``nodata='fill'``
each takes the value of the nearest valid cell. ``offset`` is added to every height
(a datum change); a ``canopy_file`` on the same grid (a canopy height model over a DTM)
is added on top. A raster of more than MAX_CELLS cells is refused before it is read.
Loaded grids are kept in a small cache keyed by the files' path, size and time stamp.
"""

from collections import OrderedDict
import hashlib
import math
import os
import threading
from typing import Optional, Sequence

import numpy as np

from .grid import GridTerrain
from ..errors import PlanInputError, RESOURCE_LIMIT
from ..limits import MAX_CELLS

FILE = 'terrain.grid.file'
CANOPY = 'terrain.grid.canopy_file'
NODATA_POLICIES = ('refuse', 'fill')
CACHE_SIZE = 2
_cache: 'OrderedDict[tuple, GridTerrain]' = OrderedDict()
_cache_lock = threading.Lock()


def load_grid(
    path: str,
    resolution: Optional[Sequence[float]] = None,
    origin: Optional[Sequence[float]] = None,
    nodata: str = 'refuse',
    offset: float = 0.0,
    canopy_file: str = '',
) -> GridTerrain:
    """Load ``path`` (and ``canopy_file`` on top) as a GridTerrain; PlanInputError if bad."""
    if nodata not in NODATA_POLICIES:
        raise PlanInputError(
            f'terrain.grid.nodata={nodata!r} must be one of {", ".join(NODATA_POLICIES)}',
            'terrain.grid.nodata',
        )
    key = (
        _stamp(FILE, path),
        _stamp(CANOPY, canopy_file) if canopy_file else None,
        None if resolution is None else tuple(map(float, resolution)),
        None if origin is None else tuple(map(float, origin)),
        nodata,
        float(offset),
    )
    with _cache_lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    Z, x0, y0, dx, dy, note = _read(FILE, path, resolution, origin, nodata)
    if canopy_file:
        C, cx0, cy0, cdx, cdy, _ = _read(CANOPY, canopy_file, resolution, origin, nodata)
        if C.shape != Z.shape or not np.allclose([cx0, cy0, cdx, cdy], [x0, y0, dx, dy]):
            raise PlanInputError(
                f'{CANOPY}={canopy_file!r} is on another grid ({C.shape[1]} x {C.shape[0]} '
                f'cells of {cdx:g} x {cdy:g} at ({cx0:g}, {cy0:g})) than {FILE}={path!r} '
                f'({Z.shape[1]} x {Z.shape[0]} of {dx:g} x {dy:g} at ({x0:g}, {y0:g}))',
                CANOPY,
            )
        Z = Z + C
    if offset:
        Z = Z + float(offset)
    digest = hashlib.sha256(np.ascontiguousarray(Z).tobytes()).hexdigest()
    grid = GridTerrain(
        Z, (x0, y0), (dx, dy), source=os.path.basename(str(path)) + note, digest=digest
    )
    with _cache_lock:
        _cache[key] = grid
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return grid


def _stamp(field: str, path) -> tuple:
    try:
        st = os.stat(path)
    except (OSError, TypeError, ValueError) as exc:
        why = getattr(exc, 'strerror', None) or str(exc)
        raise PlanInputError(f'{field}={str(path)!r} cannot be read: {why}', field) from None
    return os.path.realpath(path), st.st_size, st.st_mtime_ns


def _read(field, path, resolution, origin, nodata):
    """(Z rows = y, x0, y0, dx, dy, note) with nodata handled."""
    name = str(path)
    if name.lower().endswith('.npy'):
        Z, x0, y0, dx, dy = _read_npy(field, name, resolution, origin)
        note = ''
    else:
        for key, value in (
            ('terrain.grid.resolution', resolution),
            ('terrain.grid.origin', origin),
        ):
            if value is not None and any(float(v) != 0.0 for v in value):
                raise PlanInputError(
                    f'{key}={list(value)!r} is for .npy only: a GeoTIFF ({name!r}) is placed '
                    'by its own transform; leave it at [0.0, 0.0]',
                    key,
                )
        Z, x0, y0, dx, dy, note = _read_geotiff(field, name)
    bad = ~np.isfinite(Z)
    if bad.any():
        if nodata == 'refuse':
            rows, cols = np.nonzero(bad)
            where = ', '.join(
                f'({x0 + c * dx:.6g}, {y0 + r * dy:.6g})' for r, c in zip(rows[:3], cols[:3])
            )
            raise PlanInputError(
                f'{field}={name!r} has {int(bad.sum())} nodata cells (of {Z.size}), first '
                f'at x, y = {where}; fill them with terrain.grid.nodata: fill, or fix the '
                'raster',
                field,
            )
        if bad.all():
            raise PlanInputError(f'{field}={name!r} has no valid cell', field)
        from scipy.ndimage import distance_transform_edt

        idx = distance_transform_edt(bad, return_distances=False, return_indices=True)
        Z = Z[tuple(idx)]
    if min(Z.shape) < 2:
        raise PlanInputError(
            f'{field}={name!r} has {Z.shape[1]} x {Z.shape[0]} cells; a grid needs at least 2 x 2',
            field,
        )
    return Z, x0, y0, dx, dy, note


def _check_cells(field, name, shape):
    cells = math.prod(int(s) for s in shape)
    if cells > MAX_CELLS:
        raise PlanInputError(
            f'{field}={name!r} has {cells} cells; the limit is {MAX_CELLS} '
            '(crop or resample the raster)',
            field,
            RESOURCE_LIMIT,
        )


def _read_npy(field, name, resolution, origin):
    try:
        raw = np.load(name, mmap_mode='r', allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise PlanInputError(
            f'{field}={name!r} is not a readable .npy array: {exc}', field
        ) from None
    if raw.ndim != 2 or raw.dtype.kind not in 'biuf':
        raise PlanInputError(
            f'{field}={name!r} holds a {raw.ndim}-D {raw.dtype} array; an '
            'elevation grid is a 2-D array of numbers',
            field,
        )
    _check_cells(field, name, raw.shape)
    res = [0.0, 0.0] if resolution is None else [float(v) for v in resolution]
    if len(res) != 2 or not all(math.isfinite(v) and v > 0 for v in res):
        raise PlanInputError(
            f'terrain.grid.resolution={res!r} must be two numbers > 0 '
            f'[dx, dy] for a .npy grid ({name!r})',
            'terrain.grid.resolution',
        )
    org = [0.0, 0.0] if origin is None else [float(v) for v in origin]
    if len(org) != 2 or not all(math.isfinite(v) for v in org):
        raise PlanInputError(
            f'terrain.grid.origin={org!r} must be two finite numbers [x, y]', 'terrain.grid.origin'
        )
    return np.array(raw, dtype=float), org[0], org[1], res[0], res[1]


def _read_geotiff(field, name):
    try:
        import rasterio
        from rasterio.errors import RasterioError
    except ImportError:  # pragma: no cover - a declared dependency
        raise PlanInputError(
            f'{field}={name!r}: reading a GeoTIFF needs rasterio '
            '(pip install rasterio, or apt install python3-rasterio)',
            field,
        ) from None
    try:
        with rasterio.open(name) as ds:
            _check_cells(field, name, (ds.height, ds.width))
            crs, T = ds.crs, ds.transform
            if crs is None:
                raise PlanInputError(
                    f'{field}={name!r} has no CRS: give it one (e.g. gdal_edit.py -a_srs '
                    'EPSG:32633), or save the heights as .npy with terrain.grid.resolution '
                    'and terrain.grid.origin',
                    field,
                )
            if T.b != 0 or T.d != 0:
                raise PlanInputError(
                    f'{field}={name!r} is rotated (transform {tuple(T)[:6]});'
                    ' warp it north-up first (gdalwarp)',
                    field,
                )
            band = ds.read(1, masked=True)
            Z = np.ma.filled(band.astype(float), np.nan)
            if crs.is_geographic:
                Z, T, crs = _to_utm(ds, Z)
                note = f' ({ds.crs.to_string()} reprojected to {crs.to_string()})'
            else:
                unit, factor = crs.linear_units_factor
                if abs(factor - 1.0) > 1e-9:
                    raise PlanInputError(
                        f'{field}={name!r} is in {crs.to_string()}, whose unit is {unit}, not '
                        'metres: reproject it to a metric CRS (gdalwarp -t_srs EPSG:326zz)',
                        field,
                    )
                note = f' ({crs.to_string()})'
    except RasterioError as exc:
        raise PlanInputError(f'{field}={name!r} is not a readable GeoTIFF: {exc}', field) from None
    dx, dy = T.a, T.e
    if dx < 0:
        Z, dx = Z[:, ::-1], -dx
    if dy < 0:
        Z, dy = Z[::-1], -dy
    # The local frame: metres from the raster's lower-left corner.
    return np.ascontiguousarray(Z), dx / 2, dy / 2, dx, dy, note


def _to_utm(ds, Z):
    """Reproject a geographic raster to the UTM zone of its centre; trim the border."""
    from rasterio.crs import CRS
    from rasterio.warp import (
        calculate_default_transform,
        reproject,
        Resampling,
        transform as warp_points,
    )

    left, bottom, right, top = ds.bounds
    lon, lat = warp_points(ds.crs, CRS.from_epsg(4326), [(left + right) / 2], [(bottom + top) / 2])
    zone = int(math.floor((lon[0] + 180.0) / 6.0)) % 60 + 1
    dst_crs = CRS.from_epsg((32600 if lat[0] >= 0 else 32700) + zone)
    T, w, h = calculate_default_transform(
        ds.crs, dst_crs, ds.width, ds.height, left, bottom, right, top
    )
    _check_cells(FILE, ds.name, (h, w))
    out = np.full((h, w), np.nan)
    reproject(
        Z,
        out,
        src_transform=ds.transform,
        src_crs=ds.crs,
        dst_transform=T,
        dst_crs=dst_crs,
        resampling=Resampling.bilinear,
        src_nodata=np.nan,
        dst_nodata=np.nan,
    )
    cover = np.zeros((h, w), dtype=np.uint8)
    reproject(
        np.ones(Z.shape, dtype=np.uint8),
        cover,
        src_transform=ds.transform,
        src_crs=ds.crs,
        dst_transform=T,
        dst_crs=dst_crs,
        resampling=Resampling.nearest,
        src_nodata=0,
        dst_nodata=0,
    )
    r0, r1, c0, c1 = _trim(cover.astype(bool))
    from rasterio.transform import Affine  # the window's own corner (no operator: the

    T = Affine(
        T.a,
        T.b,
        T.c + c0 * T.a + r0 * T.b,  # affine versions disagree on * and @)
        T.d,
        T.e,
        T.f + c0 * T.d + r0 * T.e,
    )
    return out[r0:r1, c0:c1], T, dst_crs


def _trim(cover: np.ndarray):
    """Shrink the window [r0, r1) x [c0, c1) until every cell of it is covered."""
    r0, r1, c0, c1 = 0, cover.shape[0], 0, cover.shape[1]
    while r1 - r0 > 1 and c1 - c0 > 1:
        edges = {
            'r0': (~cover[r0, c0:c1]).mean(),
            'r1': (~cover[r1 - 1, c0:c1]).mean(),
            'c0': (~cover[r0:r1, c0]).mean(),
            'c1': (~cover[r0:r1, c1 - 1]).mean(),
        }
        side = max(edges, key=edges.get)
        if edges[side] == 0:
            break
        if side == 'r0':
            r0 += 1
        elif side == 'r1':
            r1 -= 1
        elif side == 'c0':
            c0 += 1
        else:
            c1 -= 1
    return r0, r1, c0, c1
