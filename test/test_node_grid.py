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
  node keeps its world.
"""

import os

from grkoa_msgs_py.convert import msg_to_path
from grkoa_planner import errors
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient
from grkoa_planner.ros.launching import NodeProcess
import numpy as np
import pytest
from rclpy.parameter import Parameter
from stress.feasibility import World

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

SITE = config_path('site_grid.yaml')


def test_a_geotiff_site_plans_and_a_bad_raster_is_refused_keeping_the_world(
        ros_domain, tmp_path):
    world = World.from_file(SITE)
    with NodeProcess(['-r', '__ns:=/site', '--params-file', SITE,
                      '-p', 'planner.seed:=3']) as proc:
        c = PlannerClient(ros_domain, namespace='site')
        try:
            assert c.wait_for_planner(60.0), proc.log()
            lo, hi, source = c.get_parameters('bounds.min', 'bounds.max', 'terrain.source')
            assert source == 'grid'
            np.testing.assert_allclose(lo[:2], world.lo[:2])     # the raster's extent
            np.testing.assert_allclose(hi[:2], world.hi[:2])
            since = c.mark()
            c.publish_goal(world.params['goal'])
            done = c.wait_status(lambda s: s['source'] == 'goal_pose'
                                 and s['state'] in ('succeeded', 'failed'), since, 180.0)
            assert done is not None and done['state'] == 'succeeded', c.statuses_since(since)
            # ~/status names the raster in force: file, size, cells and a short hash.
            assert 'site_grid.tif' in done['terrain'] and 'sha256' in done['terrain']
            msg = c.wait_path(lambda m: len(m.poses) > 0, since, 10.0)
            verdict = World({**world.params, 'bounds.min': list(lo), 'bounds.max': list(hi)},
                            os.path.dirname(SITE)).check(msg_to_path(msg))
            assert verdict.ok, verdict.problems[:3]
            # A raster that is not one: refused, naming the file; the world stays.
            bad = tmp_path / 'broken.tif'
            bad.write_bytes(b'not a GeoTIFF')
            since = c.mark()
            (result,) = c.set_parameters(Parameter('terrain.grid.file', value=str(bad)))
            assert not result.successful and 'broken.tif' in result.reason, result.reason
            refused = c.wait_status(lambda s: s['state'] == 'rejected'
                                    and s['source'] == 'parameters', since)
            assert refused and 'broken.tif' in refused['reason']
            assert refused['code'] != errors.INTERNAL_ERROR
            assert c.get_parameters('terrain.grid.file')[0].endswith('site_grid.tif')
            since = c.mark()
            c.publish_goal(world.params['goal'])
            again = c.wait_status(lambda s: s['source'] == 'goal_pose'
                                  and s['state'] in ('succeeded', 'failed'), since, 180.0)
            assert again is not None and again['state'] == 'succeeded'
        finally:
            c.close()
