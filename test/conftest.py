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
Fixtures shared by every test module.

The ROS tests start the node with ``grkoa_planner.ros.launching.NodeProcess`` and talk to
it through ``grkoa_planner.ros.client.PlannerClient``, as users do.
"""

import pytest


@pytest.fixture(scope='session')
def ros_domain():
    """
    Run the whole session in a ROS domain of its own; yield its ROS_DOMAIN_ID.

    A free id other than the caller's is set, with LOCALHOST discovery, in os.environ for
    every process the tests start, so parallel runs and other ROS users never see each
    other. Imported lazily: the ROS-free tests run without rclpy.
    """
    from grkoa_planner.ros.launching import domain_environment, select_domain

    domain = select_domain()
    with pytest.MonkeyPatch.context() as mp:
        for key, value in domain_environment(domain).items():
            mp.setenv(key, value)
        yield domain


def pytest_collection_modifyitems(config, items):
    """
    Scale every test's time limit by ``GRKOA_TEST_TIME_FACTOR`` (default 1).

    One knob for a slow or busy machine: a CPU-bound neighbour can make the DDS tests take
    several times longer without making them wrong. Assertions never time the code; the
    limits only stop a test that hangs.
    """
    import os
    try:
        factor = float(os.environ.get('GRKOA_TEST_TIME_FACTOR', '1'))
    except ValueError:
        raise pytest.UsageError('GRKOA_TEST_TIME_FACTOR must be a number') from None
    if factor == 1.0:
        return
    default = float(config.getini('timeout') or 0)
    for item in items:
        marker = item.get_closest_marker('timeout')
        limit = float(marker.args[0]) if marker and marker.args else default
        if limit:
            item.add_marker(pytest.mark.timeout(limit * factor))
