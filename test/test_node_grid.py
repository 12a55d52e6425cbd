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
The node on a real site: an elevation raster from a params file, over real Fast DDS.

- the bundled GeoTIFF site starts the node from any working folder (the raster's name is
  relative to the params file), with the box taken from the raster;
- a goal's path is feasible by the stress suite's independent checker, which reads the
  raster with its own code and samples every segment densely on the bilinear surface;
- a raster file that cannot be loaded is refused with the file and the reason, and the
  node keeps its world;
- at run time, one SetParameters request switches a hills node to the raster without
  naming ``bounds.*``: the box comes from the raster (as at start-up), and the parameters
  hold it; the raster is loaded and prepared on the set-up thread, never on the executor;
  ``/diagnostics`` names it and ``~/markers`` draws it, decimated to the triangle budget;
  a change made in the node's own process follows the same rule; a box given with the
  raster must lie inside it, or the change is refused naming the field and its value;
- the real ``ros2 param set ... terrain.grid.file`` reloads another raster with the box
  from it: the latched path, now under the new ground, is withdrawn and re-planned
  (``planner.replan_on_change: if_blocked``), and the new path is feasible by the
  independent checker on the new raster.
"""

import os
import shutil
import subprocess
import sys
import threading

from benchmarks.make_site import write_geotiff
from diagnostic_msgs.msg import DiagnosticArray
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import msg_to_path
from grkoa_msgs_py.markers import NS_TERRAIN, TERRAIN_GRID
from grkoa_planner import errors
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient
from grkoa_planner.ros.launching import node_in_process, NodeProcess, wait_until
from grkoa_planner.world import grid as grid_module
from grkoa_planner.world.scenario import flatten_parameters, Scenario
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from stress.feasibility import World
from visualization_msgs.msg import MarkerArray
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

SITE = config_path('site_grid.yaml')
TIF = config_path('site_grid.tif')
BOX = ('bounds.min', 'bounds.max')
# The ros2 command line on PATH, or in the venv that runs the tests.
ROS2 = shutil.which('ros2') or shutil.which(os.path.join(os.path.dirname(sys.executable), 'ros2'))
NO_ROS2 = (
    'the ros2 command line (ros2cli, ros2param) is not installed: it has no PyPI '
    'wheel; on a ROS 2 Jazzy install it is there'
)


def site_parameters() -> dict:
    """Return the site's scenario parameters, the raster by its absolute path, no box."""
    with open(SITE, encoding='utf-8') as fh:
        data = yaml.safe_load(fh)
    (params,) = [v['ros__parameters'] for v in data.values()]
    flat = flatten_parameters(params)
    flat['terrain.grid.file'] = TIF
    return {k: v for k, v in flat.items() if not k.startswith('planner.')}


def as_parameters(values: dict) -> list:
    return [
        Parameter(k, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v])
        if isinstance(v, list)
        else Parameter(k, value=v)
        for k, v in values.items()
    ]


def raster_box(path, ceiling: float = 120.0):
    """Return the box a raster gives, as the independent checker reads it: (lo, hi)."""
    world = World(
        {**site_parameters(), 'terrain.grid.file': str(path), 'uav.max_height_agl': ceiling}
    )
    return world.lo, world.hi


def read_tif(path):
    """Heights (rows = y, south first) of a north-up GeoTIFF."""
    import rasterio

    with rasterio.open(path) as ds:
        return ds.read(1).astype(np.float32)[::-1].copy()


def test_a_geotiff_site_plans_and_a_bad_raster_is_refused_keeping_the_world(ros_domain, tmp_path):
    world = World.from_file(SITE)
    with NodeProcess(
        ['-r', '__ns:=/site', '--params-file', SITE, '-p', 'planner.seed:=3']
    ) as proc:
        c = PlannerClient(ros_domain, namespace='site')
        try:
            assert c.wait_for_planner(60.0), proc.log()
            lo, hi, source = c.get_parameters('bounds.min', 'bounds.max', 'terrain.source')
            assert source == 'grid'
            np.testing.assert_allclose(lo[:2], world.lo[:2])  # the raster's extent
            np.testing.assert_allclose(hi[:2], world.hi[:2])
            since = c.mark()
            c.publish_goal(world.params['goal'])
            done = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] in ('succeeded', 'failed'),
                since,
                180.0,
            )
            assert done is not None and done['state'] == 'succeeded', c.statuses_since(since)
            # ~/status names the raster in force: file, size, cells and a short hash.
            assert 'site_grid.tif' in done['terrain'] and 'sha256' in done['terrain']
            msg = c.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
            verdict = World(
                {**world.params, 'bounds.min': list(lo), 'bounds.max': list(hi)},
                os.path.dirname(SITE),
            ).check(msg_to_path(msg))
            assert verdict.ok, verdict.problems[:3]
            # A raster that is not one: refused, naming the file; the world stays.
            bad = tmp_path / 'broken.tif'
            bad.write_bytes(b'not a GeoTIFF')
            since = c.mark()
            (result,) = c.set_parameters(Parameter('terrain.grid.file', value=str(bad)))
            assert not result.successful and 'broken.tif' in result.reason, result.reason
            refused = c.wait_status(
                lambda s: s['state'] == 'rejected' and s['source'] == 'parameters', since
            )
            assert refused and 'broken.tif' in refused['reason']
            assert refused['code'] != errors.INTERNAL_ERROR
            assert c.get_parameters('terrain.grid.file')[0].endswith('site_grid.tif')
            since = c.mark()
            c.publish_goal(world.params['goal'])
            again = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] in ('succeeded', 'failed'),
                since,
                180.0,
            )
            assert again is not None and again['state'] == 'succeeded'
        finally:
            c.close()


# ---- at run time ------------------------------------------------------------------------
def test_a_switch_to_a_raster_at_run_time_takes_the_box_from_it_off_the_executor(
    ros_domain, monkeypatch, tmp_path
):
    # In process, with real rclpy over DDS: the node's executor spins on a thread of the
    # test's ('test_executor'); where the raster is loaded and its tables built is recorded.
    import grkoa_planner.world.scenario as scenario_module

    expected = Scenario.from_dict(site_parameters())  # the box at start-up
    loads, tables = [], []
    load = scenario_module.load_grid
    pyramid = grid_module._pyramid

    def recorded_load(*args, **kwargs):
        loads.append(threading.current_thread().name)
        return load(*args, **kwargs)

    def recorded_pyramid(Z):
        tables.append(threading.current_thread().name)
        return pyramid(Z)

    monkeypatch.setattr(scenario_module, 'load_grid', recorded_load)
    monkeypatch.setattr(grid_module, '_pyramid', recorded_pyramid)
    # An earlier test in this process may have loaded the same raster: start with an empty
    # cache of loaded grids, so that the load and the tables happen here.
    import collections

    import grkoa_planner.world.raster as raster_module

    monkeypatch.setattr(raster_module, '_cache', collections.OrderedDict())
    with node_in_process(ros_domain, 'switch', [Parameter('planner.seed', value=3)]) as node:
        c = PlannerClient(ros_domain, namespace='switch')
        try:
            assert c.wait_for_planner(60.0)
            assert c.get_parameters('terrain.source') == ['hills']
            diagnostics, markers = [], []
            c.node.create_subscription(
                DiagnosticArray,
                contract.DIAGNOSTICS_TOPIC,
                diagnostics.append,
                contract.DIAGNOSTICS_QOS,
            )
            c.node.create_subscription(
                MarkerArray, '/switch/grkoa_planner/markers', markers.append, contract.MARKERS_QOS
            )
            # One request: the raster and the site's threats, UAV, start and goal; no box.
            since = c.mark()
            results = c.set_parameters(*as_parameters(site_parameters()))
            assert all(r.successful for r in results), results[0].reason
            lo, hi = c.get_parameters(*BOX)
            np.testing.assert_allclose(lo, expected.bounds_min)
            np.testing.assert_allclose(hi, expected.bounds_max)
            judge_lo, judge_hi = raster_box(TIF)  # read by the checker's own code
            np.testing.assert_allclose(lo, judge_lo, atol=1e-6)
            np.testing.assert_allclose(hi, judge_hi, atol=1e-3)
            assert loads and set(loads) == {'grkoa_planner_setup'}, loads
            assert tables and set(tables) == {'grkoa_planner_setup'}, tables
            # The markers and the status follow: ~/status names the raster.
            c.publish_goal(expected.goal)
            done = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] in ('succeeded', 'failed'),
                since,
                180.0,
            )
            assert done is not None and done['state'] == 'succeeded', c.statuses_since(since)
            assert 'site_grid.tif' in done['terrain']
            msg = c.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
            judge = World({**site_parameters(), 'bounds.min': list(lo), 'bounds.max': list(hi)})
            verdict = judge.check(msg_to_path(msg))
            assert verdict.ok, verdict.problems[:3]
            assert 'test_executor' not in loads + tables, (loads, tables)
            # /diagnostics names the raster too, and ~/markers draws it: a decimated mesh
            # on the raster's ground, within the triangle budget, under 2 MB in all.
            assert wait_until(
                lambda: any(
                    'site_grid.tif' in v.value
                    for d in diagnostics
                    for st in d.status
                    for v in st.values
                    if v.key == 'terrain'
                ),
                10.0,
            )
            assert wait_until(
                lambda: (
                    markers
                    and _mesh(markers[-1]) is not None
                    and _mesh(markers[-1])[:, 0].max() > 1000.0
                ),
                10.0,
            )
            mesh = _mesh(markers[-1])
            assert len(mesh) == 3 * 2 * (TERRAIN_GRID - 1) ** 2
            z = expected.terrain.height(mesh[:, 0], mesh[:, 1])
            np.testing.assert_allclose(mesh[:, 2], z, atol=1e-6)
            assert len(serialize_message(markers[-1])) < 2e6
            # A box given with the raster must lie inside it: refused, naming the field and
            # its value; the box in force stays.
            result = c.set_parameters(
                Parameter('terrain.grid.file', value=TIF),
                Parameter('bounds.max', Parameter.Type.DOUBLE_ARRAY, [2500.0, 1400.0, 400.0]),
                atomic=True,
            )
            assert not result.successful
            assert 'bounds.max' in result.reason and '2500' in result.reason, result.reason
            np.testing.assert_allclose(c.get_parameters('bounds.max')[0], hi)
            # A change made in the node's own process follows the same rule: another
            # raster (the site cropped to its western half) without a box takes its box.
            half = tmp_path / 'west.tif'
            Z = read_tif(TIF)
            write_geotiff(str(half), Z[:, : Z.shape[1] // 2], 10.0, 400000.0, 5100000.0)
            (result,) = node.set_parameters([Parameter('terrain.grid.file', value=str(half))])
            assert result.successful, result.reason
            west_lo, west_hi = raster_box(half)
            np.testing.assert_allclose(c.get_parameters('bounds.min')[0], west_lo, atol=1e-6)
            np.testing.assert_allclose(c.get_parameters('bounds.max')[0], west_hi, atol=1e-3)
            assert west_hi[0] == pytest.approx(hi[0] / 2)
        finally:
            c.close()


def _mesh(array):
    """Return the terrain mesh's triangle corners (3 T, 3) of a world array, or None."""
    meshes = [m for m in array.markers if m.ns == NS_TERRAIN]
    if not meshes:
        return None
    return np.array([[p.x, p.y, p.z] for p in meshes[0].points])


@pytest.mark.skipif(not ROS2, reason=NO_ROS2)
def test_ros2_param_set_reloads_the_raster_rechecks_and_replans(ros_domain, tmp_path):
    env = dict(os.environ)

    def param_set(name, value):
        # No daemon: it would outlive the test. A discovery timeout for a loaded machine.
        return subprocess.run(
            [
                ROS2,
                'param',
                'set',
                '--no-daemon',
                '--timeout',
                '20',
                '/cli_site/grkoa_planner',
                name,
                value,
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            stdin=subprocess.DEVNULL,
        )

    world = World.from_file(SITE)
    with NodeProcess(
        ['-r', '__ns:=/cli_site', '--params-file', SITE, '-p', 'planner.seed:=3']
    ) as proc:
        c = PlannerClient(ros_domain, namespace='cli_site')
        try:
            assert c.wait_for_planner(60.0), proc.log()
            since = c.mark()
            c.publish_goal(world.params['goal'])
            done = c.wait_status(
                lambda s: s['source'] == 'goal_pose' and s['state'] in ('succeeded', 'failed'),
                since,
                180.0,
            )
            assert done is not None and done['state'] == 'succeeded', c.statuses_since(since)
            old = msg_to_path(c.wait_path(lambda m: len(m.poses) > 0, since, 10.0))
            # Another raster: the site grown 200 m east and 100 m north (the frame's corner
            # stays), with a 250 m mound on the middle of the latched path, which the path
            # now runs under.
            Z = np.pad(read_tif(TIF), ((0, 10), (0, 20)), mode='edge')
            middle = old[len(old) // 2]
            x = (np.arange(Z.shape[1]) + 0.5) * 10.0
            y = (np.arange(Z.shape[0]) + 0.5) * 10.0
            X, Y = np.meshgrid(x, y)
            Z += (250.0 * np.exp(-((X - middle[0]) ** 2 + (Y - middle[1]) ** 2) / 40.0**2)).astype(
                np.float32
            )
            grown = tmp_path / 'grown.tif'
            write_geotiff(str(grown), Z, 10.0, 400000.0, 5100000.0)
            new_lo, new_hi = raster_box(grown)
            assert new_hi[0] == pytest.approx(2200.0) and new_hi[1] == pytest.approx(1600.0)
            since = c.mark()
            out = param_set('terrain.grid.file', str(grown))
            assert out.returncode == 0 and 'successful' in out.stdout, out.stdout + out.stderr
            lo, hi = c.get_parameters(*BOX)
            np.testing.assert_allclose(lo, new_lo, atol=1e-6)
            np.testing.assert_allclose(hi, new_hi, atol=1e-3)
            withdrawn = c.wait_status(lambda s: s['state'] == 'withdrawn', since, 30.0)
            assert withdrawn is not None and withdrawn['code'] == errors.WORLD_CHANGED, (
                c.statuses_since(since)
            )
            replanned = c.wait_status(
                lambda s: s['source'] == 'replan' and s['state'] in ('succeeded', 'failed'),
                since,
                180.0,
            )
            assert replanned is not None and replanned['state'] == 'succeeded', c.statuses_since(
                since
            )
            assert 'grown.tif' in replanned['terrain']
            assert wait_until(lambda: any(len(m.poses) for _, m in c.paths_since(since)), 10.0)
            msg = [m for _, m in c.paths_since(since) if len(m.poses)][-1]
            judge = World(
                {
                    **world.params,
                    'terrain.grid.file': str(grown),
                    'bounds.min': list(lo),
                    'bounds.max': list(hi),
                }
            )
            verdict = judge.check(msg_to_path(msg))
            assert verdict.ok, verdict.problems[:3]
            assert not judge.check(old).ok  # the old path is under the mound
            # A file that is not a raster: refused by ros2 param set, naming the file.
            out = param_set('terrain.grid.file', str(tmp_path / 'missing.tif'))
            assert 'missing.tif' in out.stdout + out.stderr and 'successful' not in out.stdout
            assert c.get_parameters('terrain.grid.file')[0] == str(grown)
        finally:
            c.close()
