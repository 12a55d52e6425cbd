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

"""LiveStart: the age of the odometry start and the quiet logging of start streams."""

from grkoa_planner.errors import PlanInputError, START_STALE
from grkoa_planner.ros.live_start import LiveStart, REPORT_PERIOD
import numpy as np
import pytest


def test_an_odometry_start_goes_stale_after_the_timeout():
    live = LiveStart()
    p = np.array([1.0, 2.0, 3.0])
    live.started(p, 'odom', now=100.0)
    live.check('goal_pose', p, now=100.9, timeout=1.0)  # fresh enough
    with pytest.raises(PlanInputError) as err:
        live.check('goal_pose', p, now=101.5, timeout=1.0)
    assert err.value.code == START_STALE and err.value.field == 'planner.start_timeout'
    assert '1.50 s old' in str(err.value) and 'planner.start_timeout=1 s' in str(err.value)
    live.check('goal_pose', p, now=1e6, timeout=0.0)  # 0: never stale


def test_a_start_set_another_way_is_not_live():
    live = LiveStart()
    odom, pose = np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0])
    live.started(odom, 'odom', now=0.0)
    live.started(pose, 'start_pose', now=0.0)
    assert live.age(pose, now=50.0) is None  # the start is the pose's
    live.check('goal_pose', pose, now=50.0, timeout=1.0)
    assert live.age(odom, now=50.0) == 50.0


def test_streams_log_their_first_start_only_and_rviz_clicks_every_one():
    live = LiveStart()
    p = np.zeros(3)
    assert [live.started(p, 'odom', t) for t in range(3)] == [True, False, False]
    assert live.started(p, 'start_pose', 3) is True
    assert live.started(p, 'start_pose', 4) is False
    assert live.started(p, 'initialpose', 5) and live.started(p, 'initialpose', 6)
    assert live.started(p, 'odom', 7) is True


def test_odometry_refusals_are_throttled_per_code():
    live = LiveStart()
    assert live.should_report('odom', 'BAD_FRAME', 0.0)
    assert not live.should_report('odom', 'BAD_FRAME', 1.0)
    assert live.should_report('odom', 'NOT_FINITE', 1.5)  # a new reason: at once
    assert live.should_report('odom', 'NOT_FINITE', 1.5 + REPORT_PERIOD)
    assert all(live.should_report('start_pose', 'BAD_FRAME', 0.0) for _ in range(3))
