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
The node at the edges of its resource budget, over DDS (the figures: stop_latency.py).

- KOA's sequential update order at the largest population: one sweep moves the 1000
  planets one at a time (seconds to minutes), and a new goal or SIGINT used to wait for
  the sweep to end. The sweep polls the stop before every planet now, so the plan is
  pre-empted inside its first sweep, and SIGINT stops it without the worker's
  'did not stop' warning.
"""

import signal

from grkoa_planner.ros.client import PlannerClient
from grkoa_planner.ros.launching import NodeProcess, wait_until
import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

GOAL_A, GOAL_B = (94.0, 89.0, 150.0), (92.0, 88.0, 150.0)
# 1000 planets x 99 dimensions: each planet's step builds GRKOA's 1000 x 1000 pair
# distances, so one sequential sweep takes about 20 s on one core (longer under load).
SEQUENTIAL = [
    '-p',
    'planner.population:=1000',
    '-p',
    'planner.waypoints:=33',
    '-p',
    'planner.samples:=300',
    '-p',
    'planner.iterations:=10000000',
    '-p',
    'planner.grkoa.update_order:=sequential',
    '-p',
    'planner.refine:=false',
    '-p',
    'planner.seeding:=random',
    '-p',
    'planner.seed:=3',
]


def _state(state, goal):
    return lambda s: s['state'] == state and np.allclose(s.get('goal', np.full(3, np.nan)), goal)


def test_a_sequential_sweep_is_preempted_and_signalled_inside_the_sweep(ros_domain):
    with NodeProcess(['-r', '__ns:=/budget_seq', *SEQUENTIAL]) as proc:
        c = PlannerClient(ros_domain, namespace='budget_seq')
        try:
            assert c.wait_for_planner(), proc.log()
            since = c.mark()
            with c.cost_messages() as costs:
                c.publish_goal(GOAL_A)
                # The initial population is evaluated (iteration 0): the first sweep runs.
                assert wait_until(lambda: len(costs) >= 1, 60.0), proc.log()
            c.publish_goal(GOAL_B)
            pre = c.wait_status(_state('preempted', GOAL_A), since, 15.0)
            assert pre is not None, c.statuses_since(since)
            assert pre['iteration'] == 0  # stopped inside its first sweep
            assert c.wait_status(_state('planning', GOAL_B), since, 15.0)
            proc.signal(signal.SIGINT)
            code = proc.wait(15.0)
        finally:
            c.close()
        log = proc.log()
        assert code == 0, log
        assert 'did not stop' not in log and 'Traceback' not in log, log
        assert 'abandoned: shutting down' in log
