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


"""Loading elevation rasters (world/raster.py): GeoTIFF with its CRS, .npy, nodata."""

import os

from grkoa_planner import plan
from grkoa_planner.errors import PlanInputError, RESOURCE_LIMIT
from grkoa_planner.resources import config_path
from grkoa_planner.world import load_grid, raster as raster_module
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest

rasterio = pytest.importorskip('rasterio')
from rasterio.transform import from_origin  # noqa: E402, I100 - after the importorskip


def write_tif(path, Z, transform, crs='EPSG:32633', nodata=None, dtype='float32'):
    """Write Z (rows north first, as a GeoTIFF stores them)."""
    profile = {
        'driver': 'GTiff',
        'height': Z.shape[0],
        'width': Z.shape[1],
        'count': 1,
        'dtype': dtype,
        'crs': crs,
        'transform': transform,
    }
    if nodata is not None:
        profile['nodata'] = nodata
    with rasterio.open(path, 'w', **profile) as ds:
        ds.write(Z.astype(dtype), 1)
    return str(path)


def test_a_projected_geotiff_is_used_as_it_is_in_a_local_frame(tmp_path):
    Z = np.arange(12, dtype=float).reshape(3, 4)  # row 0 = north
    f = write_tif(tmp_path / 'a.tif', Z, from_origin(400000.0, 5100030.0, 10.0, 10.0))
    g = load_grid(f)
    assert (g.nx, g.ny, g.dx, g.dy) == (4, 3, 10.0, 10.0)
    assert g.extent == (0.0, 40.0, 0.0, 30.0)
    # Local frame: the south-west cell's centre is (5, 5), and rows now run south to north.
    assert g.height(5.0, 5.0) == Z[2, 0]
    assert g.height(35.0, 25.0) == Z[0, 3]
    assert 'EPSG:32633' in g.describe()


def test_a_geographic_geotiff_is_reprojected_to_its_utm_zone(tmp_path):
    # 0.02 x 0.01 degrees near 15.1 E, 46.1 N: UTM zone 33 north. A plane tilted east.
    nx, ny = 40, 20
    lon = 15.1 + (np.arange(nx) + 0.5) * 0.0005
    Z = np.tile(100.0 + 1000.0 * (lon - 15.1), (ny, 1))
    f = write_tif(
        tmp_path / 'geo.tif', Z, from_origin(15.1, 46.11, 0.0005, 0.0005), crs='EPSG:4326'
    )
    g = load_grid(f)
    assert 'EPSG:32633' in g.describe() and 'EPSG:4326' in g.describe()
    x0, x1, y0, y1 = g.extent
    # 0.02 degrees of longitude at 46.1 N are about 1540 m, 0.01 of latitude about 1110 m.
    assert 1400 < x1 - x0 < 1600 and 1000 < y1 - y0 < 1200
    assert np.all(np.isfinite(g.Z))  # the uncovered border trimmed
    assert 100.0 <= g.Z.min() and g.Z.max() <= 120.0
    assert g.height(x1 - 20, (y0 + y1) / 2) > g.height(x0 + 20, (y0 + y1) / 2) + 15


def test_a_raster_in_feet_or_without_a_crs_is_refused_with_the_fix(tmp_path):
    Z = np.ones((3, 3))
    feet = write_tif(tmp_path / 'ft.tif', Z, from_origin(1e6, 2e5, 10.0, 10.0), crs='EPSG:2263')
    with pytest.raises(PlanInputError) as err:
        load_grid(feet)
    assert err.value.field == 'terrain.grid.file' and 'not metres' in str(err.value)
    assert 'EPSG:2263' in str(err.value)
    bare = write_tif(tmp_path / 'bare.tif', Z, from_origin(0.0, 30.0, 10.0, 10.0), crs=None)
    with pytest.raises(PlanInputError, match='has no CRS'):
        load_grid(bare)


def test_nodata_is_refused_naming_where_or_filled(tmp_path):
    Z = np.arange(16, dtype=float).reshape(4, 4)
    Z[1, 2] = -9999.0  # 2nd row from the north, 3rd column
    f = write_tif(tmp_path / 'hole.tif', Z, from_origin(0.0, 40.0, 10.0, 10.0), nodata=-9999.0)
    with pytest.raises(PlanInputError) as err:
        load_grid(f)
    msg = str(err.value)
    assert err.value.field == 'terrain.grid.file'
    assert '1 nodata cells' in msg and '(25, 25)' in msg and 'nodata: fill' in msg
    g = load_grid(f, nodata='fill')
    assert np.all(np.isfinite(g.Z))
    assert g.height(25.0, 25.0) in (Z[0, 2], Z[1, 1], Z[1, 3], Z[2, 2])  # a neighbour's
    with pytest.raises(PlanInputError) as err:
        load_grid(f, nodata='guess')
    assert err.value.field == 'terrain.grid.nodata'


def test_npy_is_placed_by_resolution_and_origin(tmp_path):
    Z = np.arange(20, dtype=float).reshape(4, 5)  # rows = y
    f = str(tmp_path / 'z.npy')
    np.save(f, Z)
    g = load_grid(f, (2.0, 3.0), (100.0, 200.0))
    assert g.height(100.0, 200.0) == Z[0, 0]
    assert g.height(108.0, 200.0) == Z[0, 4]  # x: columns
    assert g.height(100.0, 209.0) == Z[3, 0]  # y: rows
    with pytest.raises(PlanInputError) as err:
        load_grid(f)
    assert err.value.field == 'terrain.grid.resolution'
    holes = Z.copy()
    holes[2, 3] = np.nan
    np.save(f, holes)
    with pytest.raises(PlanInputError, match='1 nodata cells'):
        load_grid(f, (2.0, 3.0), (100.0, 200.0))
    np.save(f, np.zeros((2, 2, 2)))
    with pytest.raises(PlanInputError, match='2-D array'):
        load_grid(f, (2.0, 3.0), (100.0, 200.0))


def test_a_geotiff_refuses_npy_placement_and_a_canopy_adds_on_top(tmp_path):
    Z = np.ones((3, 4))
    f = write_tif(tmp_path / 'dtm.tif', Z, from_origin(0.0, 30.0, 10.0, 10.0))
    with pytest.raises(PlanInputError) as err:
        load_grid(f, resolution=(5.0, 5.0))
    assert err.value.field == 'terrain.grid.resolution'
    chm = write_tif(
        tmp_path / 'chm.tif', np.full((3, 4), 20.0), from_origin(0.0, 30.0, 10.0, 10.0)
    )
    g = load_grid(f, canopy_file=chm, offset=-3.0)
    assert g.height(15.0, 15.0) == pytest.approx(18.0)
    other = write_tif(tmp_path / 'other.tif', np.ones((3, 3)), from_origin(0.0, 30.0, 10.0, 10.0))
    with pytest.raises(PlanInputError) as err:
        load_grid(f, canopy_file=other)
    assert err.value.field == 'terrain.grid.canopy_file'


def test_a_raster_too_large_is_refused_before_it_is_read(tmp_path, monkeypatch):
    f = str(tmp_path / 'big.npy')
    np.save(f, np.zeros((30, 40)))
    monkeypatch.setattr(raster_module, 'MAX_CELLS', 1000)
    with pytest.raises(PlanInputError) as err:
        load_grid(f, (1.0, 1.0), (0.0, 0.0))
    assert err.value.code == RESOURCE_LIMIT and '1200 cells' in str(err.value)


def test_a_missing_file_names_the_field_and_the_file():
    with pytest.raises(PlanInputError) as err:
        Scenario(terrain_source='grid', grid_file='/no/such/site.tif')
    assert err.value.field == 'terrain.grid.file' and '/no/such/site.tif' in str(err.value)


def test_scenario_bounds_default_to_the_raster_and_must_lie_inside_it(tmp_path):
    Z = np.full((10, 20), 50.0)
    Z[4, 7] = 80.0
    f = str(tmp_path / 'z.npy')
    np.save(f, Z)
    kw = {
        'terrain_source': 'grid',
        'grid_file': f,
        'grid_resolution': (5.0, 5.0),
        'grid_origin': (2.5, 2.5),
        'start': (10.0, 10.0, 60.0),
        'goal': (90.0, 40.0, 60.0),
    }
    sc = Scenario(**kw, max_height_agl=40.0)
    np.testing.assert_allclose(sc.bounds_min, [0.0, 0.0, 50.0])
    np.testing.assert_allclose(sc.bounds_max, [100.0, 50.0, 120.0])  # highest + ceiling
    with pytest.raises(PlanInputError) as err:
        Scenario(**kw, bounds_min=(0.0, 0.0, 0.0), bounds_max=(120.0, 50.0, 200.0))
    assert err.value.field == 'bounds.max' and 'outside the raster' in str(err.value)
    with pytest.raises(PlanInputError) as err:
        Scenario(
            **kw,
            hills_x=[1.0],
            hills_y=[1.0],
            hills_height=[1.0],
            hills_spread_x=[1.0],
            hills_spread_y=[1.0],
        )
    assert err.value.field == 'terrain.hills.x'
    with pytest.raises(PlanInputError) as err:
        Scenario(**{**kw, 'terrain_source': 'lidar'})
    assert err.value.field == 'terrain.source'


def test_the_site_configs_load_relative_to_their_file_and_plan_feasibly(tmp_path):
    for name in ('site_grid.yaml', 'site_grid_npy.yaml'):
        sc = Scenario.from_yaml(config_path(name))
        assert sc.terrain.kind == 'grid' and os.path.isabs(sc.grid_file)
        again = Scenario.from_dict(sc.to_parameters())
        assert again.terrain is sc.terrain  # the cache: loaded once
    r = plan(sc, seed=1)
    assert r.feasible, r.reason
