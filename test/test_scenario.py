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

"""Scenario: terrain formula, loading from the ROS parameters file, validation."""

import math
import re

from grkoa_planner.planning.planner import plan
from grkoa_planner.resources import config_path
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
import yaml

SIMPLE = config_path('simple_forest.yaml')
COMPLEX = config_path('complex_forest.yaml')


def one_hill(**kw):
    base = {
        'hills_x': [50.0],
        'hills_y': [40.0],
        'hills_height': [80.0],
        'hills_spread_x': [10.0],
        'hills_spread_y': [5.0],
        'start': (5.0, 5.0, 10.0),
        'goal': (95.0, 95.0, 10.0),
    }
    base.update(kw)
    return Scenario(**base)


def test_terrain_matches_formula_at_hand_computed_points():
    s = one_hill()
    # At the centre: h exactly.
    assert s.terrain_height(50.0, 40.0) == pytest.approx(80.0)
    # One spread away in x: h / e.
    assert s.terrain_height(60.0, 40.0) == pytest.approx(80.0 / math.e)
    # One spread away in both x and y: h / e^2.
    assert s.terrain_height(40.0, 45.0) == pytest.approx(80.0 * math.exp(-2.0))
    # Vectorised over any shape.
    z = s.terrain_height(np.array([[50.0, 60.0]]), np.array([[40.0, 40.0]]))
    assert z.shape == (1, 2) and z[0, 1] == pytest.approx(80.0 / math.e)


def test_terrain_sums_hills_of_the_complex_forest():
    s = Scenario.from_yaml(COMPLEX)
    x, y = 52.0, 52.0  # the centre of hill 4 (h = 125)
    expected = sum(
        h * math.exp(-(((x - x0) / sx) ** 2) - ((y - y0) / sy) ** 2)
        for x0, y0, h, sx, sy in zip(
            s.hills_x, s.hills_y, s.hills_height, s.hills_spread_x, s.hills_spread_y
        )
    )
    assert s.terrain_height(x, y) == pytest.approx(expected)
    assert expected > 125.0  # neighbours add to the peak


def test_curvature_bound_holds_numerically():
    s = Scenario.from_yaml(COMPLEX)
    rng = np.random.default_rng(1)
    kappa = s.curvature_bound
    h = 1e-3
    p = rng.uniform(0, 100, (2000, 2))
    ang = rng.uniform(0, 2 * np.pi, 2000)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    f = [s.terrain_height(*(p + k * h * u).T) for k in (-1, 0, 1)]
    second = (f[0] - 2 * f[1] + f[2]) / h**2
    assert np.abs(second).max() <= kappa
    assert np.abs(second).max() > 0.05 * kappa  # the bound is not absurdly loose


def test_both_forests_load_with_the_paper_settings():
    simple, complex_ = Scenario.from_yaml(SIMPLE), Scenario.from_yaml(COMPLEX)
    assert simple.n_hills == 5 and simple.n_threats == 0
    assert complex_.n_hills == 12 and complex_.n_threats == 4
    for s in (simple, complex_):
        assert s.start.tolist() == [10.0, 10.0, 50.0]
        assert s.goal.tolist() == [94.0, 89.0, 150.0]
        assert s.bounds_max.tolist() == [100.0, 100.0, 250.0]
        assert s.uav_diameter == 1.0
        assert s.extra['planner.waypoints'] == 5
    assert complex_.threats_radius.tolist() == [6.0, 5.0, 5.0, 5.0]


def test_nested_keys_and_wildcard_node_name_load_the_same(tmp_path):
    with open(COMPLEX) as fh:
        flat = next(iter(yaml.safe_load(fh).values()))['ros__parameters']
    nested = {}
    for key, value in flat.items():
        node = nested
        *head, last = key.split('.')
        for part in head:
            node = node.setdefault(part, {})
        node[last] = value
    path = tmp_path / 'nested.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': nested}}))
    a, b = Scenario.from_yaml(COMPLEX), Scenario.from_yaml(path)
    assert a.to_parameters() == b.to_parameters()
    assert Scenario.from_dict(flat).to_parameters() == a.to_parameters()


def test_absent_threat_list_means_no_threats():
    s = one_hill()
    assert s.n_threats == 0


@pytest.mark.parametrize(
    'changes, field',
    [
        ({'hills_y': [1.0, 2.0]}, 'terrain.hills'),
        ({'hills_spread_x': [0.0]}, 'terrain.hills.spread_x[0]=0.0'),
        ({'hills_spread_y': [-3.0]}, 'terrain.hills.spread_y[0]=-3.0'),
        ({'hills_height': [float('nan')]}, 'terrain.hills.height'),
        ({'threats_x': [1.0], 'threats_y': [1.0], 'threats_radius': [-1.0]}, 'threats.radius[0]'),
        ({'threats_x': [1.0, 2.0], 'threats_y': [1.0], 'threats_radius': [1.0]}, 'threats'),
        ({'bounds_min': [0.0, 0.0, 300.0]}, 'bounds.min z=300.0'),
        ({'bounds_max': [100.0, 100.0]}, 'bounds.max'),
        ({'uav_diameter': 0.0}, 'uav.diameter=0.0'),
        ({'safety_margin': float('inf')}, 'uav.safety_margin'),
        ({'start': (5.0, 5.0, float('nan'))}, 'start'),
        ({'goal': (50.0, 40.0)}, 'goal'),
        ({'frame_id': ''}, 'frame_id'),
    ],
)
def test_bad_scenarios_raise_naming_the_field(changes, field):
    with pytest.raises(ValueError) as err:
        one_hill(**changes)
    assert field in str(err.value)


@pytest.mark.parametrize(
    'changes, name, message',
    [
        ({'goal': (50.0, 40.0, 60.0)}, 'goal', 'goal z=60 is below the terrain (80.00)'),
        ({'goal': (150.0, 40.0, 60.0)}, 'goal', 'goal x=150 is outside the bounds'),
        (
            {
                'start': (20.0, 20.0, 50.0),
                'threats_x': [21.0],
                'threats_y': [20.0],
                'threats_radius': [2.0],
            },
            'start',
            'start (20, 20) is inside threat 0',
        ),
    ],
)
def test_a_default_start_or_goal_is_checked_where_it_is_planned(changes, name, message):
    # The world is a fact: a scenario whose default start or goal lies in a threat or under
    # the ground is still a scenario. Planning from or to that point is refused.
    s = one_hill(**changes)
    with pytest.raises(ValueError, match=re.escape(message)):
        s.check_point(name, getattr(s, name))
    with pytest.raises(ValueError, match=re.escape(message)):
        plan(s, iterations=1, population=2)


def test_bad_files_raise_naming_file_and_field(tmp_path):
    with open(COMPLEX) as fh:
        data = yaml.safe_load(fh)
    params = next(iter(data.values()))['ros__parameters']
    params['terrain.hills.spread_x'] = params['terrain.hills.spread_x'][:-1]
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r'bad\.yaml.*terrain\.hills\.spread_x has 11'):
        Scenario.from_yaml(bad)
    with pytest.raises(ValueError, match='missing.yaml.*cannot be read'):
        Scenario.from_yaml(tmp_path / 'missing.yaml')
    junk = tmp_path / 'junk.yaml'
    junk.write_text('grkoa_planner: [1, 2\n')
    with pytest.raises(ValueError, match='junk.yaml.*not valid YAML'):
        Scenario.from_yaml(junk)
    del params['terrain.hills.x']
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match='missing terrain.hills.x'):
        Scenario.from_yaml(bad)


def test_check_point_accepts_good_and_returns_array():
    s = Scenario.from_yaml(COMPLEX)
    p = s.check_point('goal', [94, 89, 150])
    assert p.dtype == float and p.tolist() == [94.0, 89.0, 150.0]
    with pytest.raises(ValueError, match='goal.*3 numbers'):
        s.check_point('goal', [1.0, 2.0])


# ---- the paper's threat model: hills as threats -------------------------------------------
def test_start_or_goal_inside_a_hill_threat_is_refused_naming_the_hill():
    from grkoa_planner import errors

    # one_hill: hill 0 at (50, 40), spreads 10 and 5, so its threat radius is 10 (scale 1).
    s = one_hill(start=(5.0, 5.0, 90.0), goal=(95.0, 95.0, 90.0))
    assert s.check_point('start', (56.0, 40.0, 90.0)).tolist() == [56.0, 40.0, 90.0]
    hills = s.replace(threats_from_hills=True)
    with pytest.raises(ValueError) as exc:
        hills.check_point('start', (56.0, 40.0, 90.0))
    assert exc.value.code == errors.START_IN_THREAT and exc.value.field == 'start'
    assert 'hill 0' in str(exc.value)
    with pytest.raises(ValueError) as exc:
        hills.check_point('goal', (50.0, 49.0, 90.0))
    assert exc.value.code == errors.GOAL_IN_THREAT
    # At scale 0.5 the radius is 5: 6 units from the centre is outside (5 + D = 6 is not).
    half = s.replace(threats_from_hills=True, hill_radius_scale=0.5)
    assert half.check_point('start', (56.5, 40.0, 90.0))[0] == 56.5
    with pytest.raises(ValueError) as exc:
        half.check_point('goal', (56.0, 40.0, 90.0))
    assert exc.value.code == errors.GOAL_IN_THREAT


@pytest.mark.parametrize(
    'key, value',
    [
        ('threats.from_hills', 'yes'),
        ('threats.from_hills', 1),
        ('threats.hill_radius_scale', 0.0),
        ('threats.hill_radius_scale', -1.0),
        ('threats.hill_radius_scale', float('nan')),
        ('threats.hill_radius_scale', True),
    ],
)
def test_bad_hill_threat_options_are_refused_naming_them(key, value):
    params = {**Scenario.from_yaml(SIMPLE).to_parameters(), key: value}
    with pytest.raises(ValueError, match=key.replace('.', r'\.')):
        Scenario.from_dict(params)


def test_hill_threat_options_load_from_the_file_and_default_off():
    assert not Scenario.from_yaml(SIMPLE).threats_from_hills
    s = Scenario.from_yaml(config_path('simple_forest_paper_threats.yaml'))
    assert s.threats_from_hills and s.hill_radius_scale == 1.0
    np.testing.assert_array_equal(
        s.effective_threats_radius, np.maximum(s.hills_spread_x, s.hills_spread_y)
    )
