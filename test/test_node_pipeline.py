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
The node plans with the pipeline by default, with the paper's planner on request.

Real rclpy over DDS, the node in its own process: ``planner.refine:=false`` with
``planner.seeding:=random`` publishes exactly the paper's GRKOA path for the seed, the
default publishes the pipeline's, and a boxed-in start gives a clear status and no path.
"""

import os
import tempfile

from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import path_to_msg
from grkoa_planner import errors, PAPER_MODE, plan, Scenario
from grkoa_planner.resources import config_path
from grkoa_planner.ros.client import PlannerClient
from grkoa_planner.ros.launching import NodeProcess
from grkoa_planner.ros.trajectory_topic import timed_plan
import numpy as np
import pytest
from rclpy.parameter import Parameter
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

SEED = 11
CONFIG = config_path('complex_forest.yaml')
FOREST = Scenario.from_yaml(CONFIG)


def _timed_msg(result, stamp):
    """Return the Path the node publishes for ``result``: poses stamped with the timing."""
    timed = timed_plan(FOREST, FOREST.start, result.waypoints, FOREST.goal, result.path)
    return path_to_msg(result.path, 'map', stamp, times=timed.t)


def _goal_path(c, goal):
    since = c.mark()
    c.publish_goal(goal)
    done = c.wait_status(lambda s: s['state'] in ('succeeded', 'failed'), since, 60.0)
    assert done, c.statuses_since(since)
    return done, since


def test_refine_false_gives_the_papers_path_and_the_default_the_pipelines(ros_domain):
    args = ['-r', '__ns:=/pipe', '--params-file', CONFIG, '-p', f'planner.seed:={SEED}']
    with NodeProcess(args) as proc, PlannerClient(ros_domain, namespace='pipe') as c:
        assert c.wait_for_planner(), proc.log()
        done, since = _goal_path(c, FOREST.goal)
        assert done['state'] == 'succeeded', done
        assert c.wait_path(lambda m: len(m.poses) > 0, since)
        pipeline = c.paths_since(since)[-1][1]
        ours = plan(FOREST, seed=SEED)  # the library's default: the pipeline
        assert pipeline == _timed_msg(ours, pipeline.header.stamp)
        assert done['length'] == ours.length
        result = c.set_parameters(
            Parameter('planner.refine', value=False),
            Parameter('planner.seeding', value='random'),
            atomic=True,
        )
        assert result.successful, result.reason
        done, since = _goal_path(c, FOREST.goal)
        assert done['state'] == 'succeeded', done
        assert c.wait_path(lambda m: len(m.poses) > 0, since)
        paper_msg = c.paths_since(since)[-1][1]
        paper = plan(FOREST, seed=SEED, **PAPER_MODE)
        assert paper_msg == _timed_msg(paper, paper_msg.header.stamp)
        # What the pipeline is for: the same seed flies a shorter path.
        assert ours.length < paper.length


def test_a_boxed_in_start_gives_a_clear_status_and_no_path(ros_domain, tmp_path):
    ring = np.linspace(0, 2 * np.pi, 10, endpoint=False)
    params = dict(
        FOREST.to_parameters(),
        **{
            'threats.x': [float(v) for v in 20.0 + 6.0 * np.cos(ring)],
            'threats.y': [float(v) for v in 20.0 + 6.0 * np.sin(ring)],
            'threats.radius': [2.5] * 10,
            'start': [20.0, 20.0, 120.0],
            'planner.iterations': 10,
        },
    )
    fd, path = tempfile.mkstemp(suffix='.yaml', dir=tmp_path)
    with os.fdopen(fd, 'w') as fh:
        yaml.safe_dump({'/**': {'ros__parameters': params}}, fh)
    args = ['-r', '__ns:=/boxed', '--params-file', path, '-p', f'planner.seed:={SEED}']
    with NodeProcess(args) as proc, PlannerClient(ros_domain, namespace='boxed') as c:
        assert c.wait_for_planner(), proc.log()
        done, since = _goal_path(c, FOREST.goal)
        assert done['state'] == 'failed', done
        assert done['code'] == errors.NO_FEASIBLE_PATH
        assert 'no free corridor' in done['reason'] and 'random seeding' in done['reason']
        assert not [m for _, m in c.paths_since(since) if len(m.poses)]
        assert contract.NODE_NAME in proc.log()
