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

"""The parameter services' request helpers, without DDS."""

from grkoa_planner.resources import config_path
from grkoa_planner.ros.parameter_service import (
    expand_world_request,
    is_empty,
    normalise_empty_arrays,
    startup_arrays,
    TransactionalParameterService,
    undeclared,
)
from grkoa_planner.ros.parameters import default_values, HILLS, SCENARIO_NAMES, THREATS
from grkoa_planner.world.scenario import Scenario
import pytest
from rcl_interfaces.msg import ParameterType, SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters
import rclpy
from rclpy.parameter import Parameter

FOREST = Scenario.from_yaml(config_path('complex_forest.yaml'))


# ---- parameter requests -----------------------------------------------------------------
@pytest.mark.parametrize(
    'parameter',
    [
        Parameter('threats.x', Parameter.Type.NOT_SET),
        Parameter('threats.x', Parameter.Type.BOOL_ARRAY, []),
        Parameter('threats.x', Parameter.Type.BYTE_ARRAY, []),
        Parameter('threats.x', Parameter.Type.INTEGER_ARRAY, []),
        Parameter('threats.x', Parameter.Type.STRING_ARRAY, []),
    ],
)
def test_an_empty_list_of_any_type_becomes_an_empty_double_array(parameter):
    assert is_empty(parameter)
    (out,) = normalise_empty_arrays(THREATS)([parameter])
    assert out.type_ == Parameter.Type.DOUBLE_ARRAY and list(out.value) == []


def test_other_parameters_pass_unchanged():
    params = [
        Parameter('planner.seed', Parameter.Type.NOT_SET),
        Parameter('threats.x', Parameter.Type.INTEGER_ARRAY, [1]),
    ]
    assert normalise_empty_arrays(THREATS)(params) == params


def test_a_complete_terrain_replaces_the_world():
    defaults = default_values()
    request = [Parameter(n, Parameter.Type.DOUBLE_ARRAY, [1.0]) for n in HILLS]
    request.append(Parameter('planner.seed', value=3))
    out = {
        p.name: p for p in expand_world_request(request, HILLS, THREATS, SCENARIO_NAMES, defaults)
    }
    assert set(out) == set(SCENARIO_NAMES) | {'planner.seed'}
    for n in THREATS:
        assert out[n].type_ == Parameter.Type.DOUBLE_ARRAY and out[n].value == []
    assert out['bounds.max'].value == defaults['bounds.max']
    assert out['frame_id'].value == defaults['frame_id']


def test_a_switch_to_a_grid_leaves_the_box_to_the_raster_and_keeps_the_file():
    request = [Parameter('terrain.source', value='grid')]
    out = {
        p.name: p
        for p in expand_world_request(request, HILLS, THREATS, SCENARIO_NAMES, default_values())
    }
    # Left out, so the box comes from the raster and the file keeps its current value.
    assert not {'bounds.min', 'bounds.max', 'terrain.grid.file'} & set(out)
    assert all(out[n].value == [] for n in HILLS + THREATS)
    assert out['uav.max_height_agl'].value == default_values()['uav.max_height_agl']


def test_a_partial_request_is_left_alone_and_the_last_duplicate_wins():
    request = [
        Parameter('terrain.hills.x', value=[1.0]),
        Parameter('planner.seed', value=3),
        Parameter('planner.seed', value=4),
    ]
    out = expand_world_request(request, HILLS, THREATS, SCENARIO_NAMES, default_values())
    assert [(p.name, p.value) for p in out] == [('terrain.hills.x', [1.0]), ('planner.seed', 4)]


def test_startup_fill():
    defaults = default_values()
    none = startup_arrays({}, HILLS, THREATS, defaults)
    assert none['threats.x'] == defaults['threats.x']  # the complex forest
    hills = startup_arrays(dict.fromkeys(HILLS, True), HILLS, THREATS, defaults)
    assert set(hills) == set(THREATS) and hills['threats.x'] == []


def test_undeclared_names_are_named_with_near_misses(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        node = rclpy.create_node('grkoa_test_undeclared', context=context)
        node.declare_parameter('uav.clearance', 2.0)
        text = undeclared(
            node, [Parameter('uav.clearence', value=3.0), Parameter('uav.clearance', value=3.0)]
        )
        assert text == 'not parameters of this node: uav.clearence (did you mean uav.clearance?)'
        assert undeclared(node, [Parameter('uav.clearance', value=3.0)]) == ''
        node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.fixture
def bare_node(ros_domain):
    """Yield a node with the transactional services, two equal arrays and an unset one."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node(
        'grkoa_test_transactions', context=context, start_parameter_services=False
    )
    node.declare_parameter('a', [1.0])
    node.declare_parameter('b', [1.0])
    node.declare_parameter('unset', Parameter.Type.DOUBLE_ARRAY)

    def equal(params):
        values = {n: node.get_parameter(n).value for n in ('a', 'b')}
        values.update({p.name: p.value for p in params if p.name in values})
        ok = len(values['a']) == len(values['b'])
        return SetParametersResult(successful=ok, reason='' if ok else 'unequal lengths')

    node.add_on_set_parameters_callback(equal)
    service = TransactionalParameterService(node, expand=list)
    try:
        yield node, service
    finally:
        node.destroy_node()
        context.try_shutdown()


def _completed(coroutine):
    """Run a service coroutine that never waits (no ``prepare`` hook); return its result."""
    try:
        coroutine.send(None)
    except StopIteration as done:
        return done.value
    coroutine.close()
    raise AssertionError('the set callback waited although nothing was to be prepared')


def test_a_set_request_is_one_transaction(bare_node):
    node, service = bare_node
    msgs = [
        Parameter('a', value=[1.0, 2.0]).to_parameter_msg(),
        Parameter('b', value=[1.0, 2.0]).to_parameter_msg(),
    ]
    # One at a time (rclpy's own service) each would be refused; together they apply.
    response = _completed(
        service._set_parameters_callback(
            SetParameters.Request(parameters=msgs), SetParameters.Response()
        )
    )
    assert [r.successful for r in response.results] == [True, True]
    assert list(node.get_parameter('b').value) == [1.0, 2.0]
    msgs = [
        Parameter('a', value=[1.0]).to_parameter_msg(),
        Parameter('b', value=[1.0, 2.0, 3.0]).to_parameter_msg(),
    ]
    response = _completed(
        service._set_parameters_callback(
            SetParameters.Request(parameters=msgs), SetParameters.Response()
        )
    )
    assert [r.successful for r in response.results] == [False, False]
    assert all(r.reason.endswith('unequal lengths') for r in response.results)
    assert list(node.get_parameter('a').value) == [1.0, 2.0]  # nothing changed


def test_an_unset_parameter_does_not_empty_a_get_answer(bare_node):
    node, service = bare_node
    response = service._get_parameters_callback(
        GetParameters.Request(names=['a', 'unset', 'b']), GetParameters.Response()
    )
    assert [v.type for v in response.values] == [
        ParameterType.PARAMETER_DOUBLE_ARRAY,
        ParameterType.PARAMETER_NOT_SET,
        ParameterType.PARAMETER_DOUBLE_ARRAY,
    ]
