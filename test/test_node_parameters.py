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

"""ros/parameters.py: the parameter table and the whole-set validation (no ROS graph)."""

from grkoa_planner import errors
from grkoa_planner.planning.optimizers import hyper_parameters, OPTIMIZERS
from grkoa_planner.resources import config_path
from grkoa_planner.ros.parameters import (
    declarations,
    default_values,
    HILLS,
    node_spec,
    settings_from_parameters,
    THREATS,
)
from grkoa_planner.settings import specs
from grkoa_planner.world.scenario import Scenario
import numpy as np
import pytest
from rclpy.parameter import Parameter


def test_defaults_are_the_complex_forest():
    s = settings_from_parameters(default_values())
    forest = Scenario.from_yaml(config_path('complex_forest.yaml'))
    assert s.scenario.n_hills == 12 and s.scenario.n_threats == 4
    np.testing.assert_array_equal(s.scenario.hills_height, forest.hills_height)
    np.testing.assert_array_equal(s.scenario.threats_radius, forest.threats_radius)
    assert (s.algorithm, s.population, s.iterations, s.waypoints, s.samples, s.seed) == (
        'grkoa',
        30,
        50,
        5,
        100,
        -1,
    )
    assert s.frame_id == 'map' and s.goal_height >= s.scenario.clearance
    assert s.hyper.to_dict() == hyper_parameters('grkoa')


def test_every_parameter_has_a_description_and_scalars_a_range():
    table = declarations()
    names = [n for n, _, _ in table]
    assert len(names) == len(set(names))
    for algo in OPTIMIZERS:
        for key in hyper_parameters(algo):
            assert f'planner.{algo}.{key}' in names
    for name, default, d in table:
        assert d.description, name
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            assert d.integer_range or d.floating_point_range, name
    # The terrain and threat arrays are declared by type: an empty list could not be.
    typed = {n: v for n, v, _ in table if n in HILLS + THREATS}
    assert set(typed.values()) == {Parameter.Type.DOUBLE_ARRAY}


def test_absent_threats_mean_none():
    values = {k: v for k, v in default_values().items() if k not in THREATS}
    assert settings_from_parameters(values).scenario.n_threats == 0


def test_a_variant_keeps_the_settings_that_define_it():
    values = dict(default_values(), **{'planner.algorithm': 'grkoa-no-levy'})
    values['planner.grkoa.levy'] = True  # the variant's own setting wins
    s = settings_from_parameters(values)
    assert s.hyper.levy is False and s.hyper.mu0 == 0.1


@pytest.mark.parametrize(
    'change, message',
    [
        ({'terrain.hills.x': [1.0]}, 'terrain.hills arrays must have equal lengths'),
        ({'threats.radius': [1.0]}, 'threats arrays must have equal lengths'),
        ({'planner.algorithm': 'foo'}, "planner.algorithm='foo' must be one of"),
        ({'planner.grkoa.partner_mode': 'x'}, "planner.grkoa.partner_mode='x'"),
        ({'planner.pso.c1': -1.0}, 'planner.pso.c1=-1.0'),
        ({'planner.population': 1}, 'planner.population=1 must be an integer >= 2'),
        ({'planner.waypoints': -1}, 'planner.waypoints=-1'),
        ({'planner.goal_height_above_ground': 1.0}, 'planner.goal_height_above_ground=1 must be'),
        ({'cost.penalty': 0.0}, 'cost.penalty=0.0'),
        ({'frame_id': ''}, "frame_id='' must be a non-empty string"),
    ],
)
def test_invalid_sets_name_the_parameter(change, message):
    with pytest.raises(ValueError) as err:
        settings_from_parameters(dict(default_values(), **change))
    assert message in str(err.value), str(err.value)


@pytest.mark.parametrize(
    'change, field, code',
    [
        ({'planner.grkoa.levy_beta': 2.0}, 'planner.grkoa.levy_beta', errors.INVALID_PARAMETER),
        (
            {'planner.koa.update_order': 'random'},
            'planner.koa.update_order',
            errors.INVALID_PARAMETER,
        ),
        ({'planner.population': 20000}, 'planner.population', errors.RESOURCE_LIMIT),
        (
            {'planner.waypoints': 1000, 'planner.samples': 1_000_000},
            'planner.samples',
            errors.RESOURCE_LIMIT,
        ),
        (
            {'terrain.hills.spread_x': [1e-300] * 12},
            'terrain.hills.spread_x',
            errors.INVALID_PARAMETER,
        ),
        ({'bounds.max': [1e300, 100.0, 250.0]}, 'bounds.max', errors.INVALID_PARAMETER),
    ],
)
def test_invalid_sets_carry_field_and_code(change, field, code):
    with pytest.raises(errors.PlanInputError) as err:
        settings_from_parameters(dict(default_values(), **change))
    assert (err.value.field, err.value.code) == (field, code), str(err.value)


@pytest.mark.parametrize(
    'change, name, code',
    [
        ({'start': [10.0, 10.0, 1.0]}, 'start', errors.START_BELOW_TERRAIN),
        ({'goal': [45.0, 30.0, 150.0]}, 'goal', errors.GOAL_IN_THREAT),
        (
            {'uav.clearance': 60.0, 'planner.goal_height_above_ground': 60.0},
            'start',
            errors.START_BELOW_TERRAIN,
        ),
    ],
)
def test_a_set_is_not_refused_for_where_the_start_or_goal_lies(change, name, code):
    # The node accepts the world and reports the point (the world is a fact); where the
    # point lies is checked when a plan starts from it or goes to it.
    s = settings_from_parameters(dict(default_values(), **change))
    with pytest.raises(errors.PlanInputError) as err:
        s.scenario.check_point(name, getattr(s.scenario, name))
    assert err.value.code == code


def test_descriptors_come_from_the_settings():
    table = {n: d for n, _, d in declarations()}
    for spec in specs():
        d = table[spec.name]
        assert d.description == spec.description
        assert d.additional_constraints == node_spec(spec).constraints
    beta = table['planner.grkoa.levy_beta']
    assert (beta.floating_point_range[0].from_value, beta.floating_point_range[0].to_value) == (
        0.0,
        2.0,
    )
    assert beta.additional_constraints == 'in (0, 2)'
    assert table['planner.grkoa.partner_mode'].additional_constraints == 'one of single, mean'
    pop = table['planner.population'].integer_range[0]
    assert (pop.from_value, pop.to_value) == (2, 1000)  # the node's budget
    assert 'ALGORITHMS' not in ' '.join(d.description for d in table.values())


def test_hill_threat_and_update_order_parameters_are_declared_and_checked():
    from grkoa_planner import errors

    table = {n: (v, d) for n, v, d in declarations()}
    assert table['threats.from_hills'][0] is False
    assert table['threats.hill_radius_scale'][0] == 1.0
    assert table['threats.hill_radius_scale'][1].floating_point_range
    for name in (
        'threats.from_hills',
        'threats.hill_radius_scale',
        'planner.koa.update_order',
        'planner.grkoa.update_order',
    ):
        assert table[name][1].description, name
    assert 'sequential' in table['planner.koa.update_order'][1].additional_constraints
    values = default_values()
    s = settings_from_parameters(
        {**values, 'threats.from_hills': True, 'planner.grkoa.update_order': 'sequential'}
    )
    assert s.scenario.n_effective_threats == 4 + 12
    assert s.hyper.update_order == 'sequential'
    with pytest.raises(ValueError, match='threats.hill_radius_scale'):
        settings_from_parameters({**values, 'threats.hill_radius_scale': 0.0})
    with pytest.raises(ValueError, match='update_order'):
        settings_from_parameters({**values, 'planner.koa.update_order': 'random'})
    # The complex forest's hill 0 is at (20, 35): a default start there is accepted with
    # the world (the world is a fact), and refused where it is planned from.
    s = settings_from_parameters(
        {**values, 'threats.from_hills': True, 'start': [22.0, 36.0, 130.0]}
    )
    with pytest.raises(ValueError) as exc:
        s.scenario.check_point('start', s.scenario.start)
    assert exc.value.code == errors.START_IN_THREAT and 'hill 0' in str(exc.value)
