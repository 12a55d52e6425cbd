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

"""The table of limits: one entry per limit, the names it gives, nothing heavy to import."""

import math
import subprocess
import sys

from grkoa_planner import limits


def test_every_entry_is_the_module_constant_of_its_name():
    assert limits.TABLE
    for name, lim in limits.TABLE.items():
        assert lim.name == name and getattr(limits, name) == lim.value, name
        assert isinstance(lim.value, (int, float)) and not isinstance(lim.value, bool)
        assert math.isfinite(lim.value) and lim.value > 0, name
        assert lim.unit and lim.bounds, name


def test_the_library_and_the_node_read_the_table():
    from grkoa_planner import settings
    from grkoa_planner.path import cost
    from grkoa_planner.planning import stoppable
    from grkoa_planner.ros import lifetime, requests, status
    from grkoa_planner.world import hills, raster, scenario

    for module, names in (
        (settings, ('MEMORY_BUDGET', 'CHECK_WORK', 'CHECK_POINTS')),
        (cost, ('CHECK_POINTS',)),
        (stoppable, ('CHECK_WORK',)),
        (
            scenario,
            ('MAX_COORDINATE', 'MIN_SPREAD', 'MAX_HILLS', 'MAX_THREATS', 'MAX_CONFIG_BYTES'),
        ),
        (raster, ('MAX_CELLS',)),
        (hills, ('CURVATURE_WORK',)),
        (lifetime, ('PARAMS_FILE_LIMIT', 'PARAMS_ITEMS_LIMIT')),
        (requests, ('ECHO_LIMIT',)),
        (status, ('TEXT_LIMIT',)),
    ):
        for name in names:
            assert getattr(module, name) is getattr(limits, name), (module.__name__, name)


def test_the_node_is_stricter_than_the_library():
    assert limits.NODE_HILLS <= limits.MAX_HILLS
    assert limits.NODE_THREATS <= limits.MAX_THREATS
    from grkoa_planner.settings import specs

    his = {s.name: s.hi for s in specs()}
    assert set(limits.PARAMETER_CAPS) == {
        'planner.population',
        'planner.waypoints',
        'planner.samples',
    }
    for name, cap in limits.PARAMETER_CAPS.items():
        assert his[name] is None or cap <= his[name], name


def test_show_and_the_markdown_table():
    assert limits.show(1000) == '1000'
    assert limits.show(0.01) == '0.01'
    assert limits.show(1e6) == '1e6'
    assert limits.show(2.5e17) == '2.5e17'
    text = limits.table_text()
    assert text.count('\n') == len(limits.TABLE) + 1
    for name in limits.TABLE:
        assert f'`{name}`' in text


def test_it_imports_nothing_heavy():
    # The node's process reads the params-file limits before numpy is imported.
    probe = (
        'import sys; import grkoa_planner.limits; '
        "print(sorted(m for m in ('numpy', 'scipy', 'rclpy', 'yaml') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, '-c', probe], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == '[]'
