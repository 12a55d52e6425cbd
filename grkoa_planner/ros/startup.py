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
The node's parameters: declared at start-up, read and checked at configure; the ready line.

``declare_parameters`` (the node's construction) declares every planner and scenario
parameter (descriptors from the core's tables, ``parameters.declarations``) and the three
read-only start-up switches (``autostart``, ``require_scenario``, ``strict_parameters``),
and refuses overrides that match no parameter (unless ``strict_parameters`` is false).
``load_world`` (the lifecycle's configure) fills the terrain and threat arrays left out and
validates the whole set (the budget first). Both raise ValueError (``PlanInputError`` with
its field and code) when the parameters are invalid: with ``autostart`` the node does not
start; a driven configure fails and the node stays unconfigured.
"""

from dataclasses import dataclass
from typing import Sequence, Tuple

from grkoa_msgs_py import contract
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from . import requests
from .lifecycle import AUTOSTART, AUTOSTART_DESCRIPTOR
from .parameter_handler import read_value, read_values
from .parameter_service import startup_arrays
from .parameters import (
    declarations,
    default_values,
    HILLS,
    Settings,
    settings_from_parameters,
    THREATS,
)
from .requests import fmt as _fmt
from ..errors import MISSING_PARAMETER, PlanInputError, RESOURCE_LIMIT
from ..settings import unknown_keys_error

REQUIRE_SCENARIO = 'require_scenario'
STRICT_PARAMETERS = 'strict_parameters'


@dataclass(frozen=True)
class Declared:
    """What the node's construction gave: the names, and the start-up switches."""

    names: Tuple[str, ...]  # the declared planner and scenario parameters
    autostart: bool  # configure and activate at once
    require_scenario: bool  # refuse the built-in complex forest


@dataclass(frozen=True)
class Startup:
    """What a configure loaded."""

    settings: Settings  # the validated settings
    scenario_given: bool  # a terrain came from the parameters (not the built-in one)


def declare_parameters(node) -> Declared:
    """Declare ``node``'s parameters; refuse overrides that match none (see the module)."""
    table = declarations()
    names = tuple(name for name, _, _ in table)
    autostart = node.declare_parameter(AUTOSTART, True, AUTOSTART_DESCRIPTOR).value
    require = node.declare_parameter(
        REQUIRE_SCENARIO,
        False,
        ParameterDescriptor(
            description='Refuse to start unless the terrain (terrain.hills.*) comes from '
            'the parameters (a file or -p), instead of falling back to the '
            'built-in complex forest. The launch file sets it true.',
            read_only=True,
        ),
    ).value
    strict = node.declare_parameter(
        STRICT_PARAMETERS,
        True,
        ParameterDescriptor(
            description='Refuse to start (exit 1) when a parameter given at start-up (a '
            'parameters file or -p) matches no parameter of this node: a '
            'misspelt key would otherwise leave its default in force. false: '
            'log a warning and go on.',
            read_only=True,
        ),
    ).value
    for name, default, descriptor in table:
        node.declare_parameter(name, default, descriptor)
    unknown = unknown_overrides(node)
    if unknown:
        error = unknown_keys_error(unknown, node._parameters)
        if strict is not False:
            raise PlanInputError(
                f'{error} (strict_parameters:=false ignores them with a warning)',
                field=error.field,
                code=error.code,
            )
        node.log().warn(
            f'{error}: ignored, and their defaults are in force (strict_parameters is false)'
        )
    return Declared(names, autostart is not False, require is True)


def load_world(node, declared: Declared, base_dirs: Sequence[str] = ()) -> Startup:
    """Complete and validate ``node``'s parameters; return the settings (see the module)."""
    defaults = default_values()
    # The terrain and threat arrays were declared by type: fill the ones left out. An
    # empty list in a parameters file reaches rclpy as an unset override: it is given,
    # and empty. Every parameter holds a value, so that `ros2 param dump` lists them
    # all. A threat list left out means no threats when a terrain is given; with
    # neither given, the defaults are the complex forest, threats included.
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    given = {n: n in overrides or read_value(node, n) is not None for n in HILLS + THREATS}
    # An elevation raster is a terrain too; under it, hills left out mean none.
    grid = read_value(node, 'terrain.source') == 'grid'
    scenario_given = grid or any(given[n] for n in HILLS)
    if declared.require_scenario and not scenario_given:
        raise PlanInputError(
            f'{REQUIRE_SCENARIO} is true but no terrain was given: terrain.hills.* (or '
            'terrain.source: grid) are not among the parameters (is the parameters file '
            f"keyed to this node's name '{node.get_fully_qualified_name()}' or to "
            "'/**'?)",
            field='terrain.hills.x',
            code=MISSING_PARAMETER,
        )
    if grid:  # a raster given: hills and threats left out mean none
        defaults = dict(defaults, **{n: [] for n in HILLS + THREATS})
    fill = startup_arrays(given, HILLS, THREATS, defaults)
    fill.update({n: [] for n in HILLS + THREATS if given[n] and read_value(node, n) is None})
    if fill:
        node.set_parameters(
            [Parameter(n, Parameter.Type.DOUBLE_ARRAY, v) for n, v in fill.items()]
        )
    values = read_values(node, declared.names)
    box = ('bounds.min', 'bounds.max')
    if grid and not any(n in overrides for n in box):
        for name in box:  # a raster's own extent (Scenario fills them in)
            values.pop(name)
    try:
        requests.check_budget(values)
        settings = settings_from_parameters(values, base_dirs=base_dirs)
    except MemoryError:
        raise PlanInputError(
            'the parameters need more memory than there is', code=RESOURCE_LIMIT
        ) from None
    if grid and not any(n in overrides for n in box):
        sc = settings.scenario  # every parameter holds what is in force
        node.set_parameters(
            [
                Parameter(n, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in getattr(sc, f)])
                for n, f in zip(box, ('bounds_min', 'bounds_max'))
            ]
        )
    return Startup(settings, scenario_given)


def unknown_overrides(node) -> list:
    """Parameter overrides (file, -p) that match no declared parameter."""
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    declared = set(node._parameters)
    # rclpy's QoS overrides are declared only where a publisher allows them.
    return sorted(n for n in overrides if n not in declared and not n.startswith('qos_overrides.'))


def report_startup(node, settings: Settings, start, scenario_given: bool) -> None:
    """Log that the node is ready, and what it plans on (a warning on the built-in world)."""
    s = settings
    hill_threats = s.scenario.n_effective_threats - s.scenario.n_threats
    text = (
        f'ready: {s.scenario.terrain.describe()}, {s.scenario.n_threats} threats'
        + (f' (+{hill_threats} hill threats)' if hill_threats else '')
        + ', frame '
        f"'{s.frame_id}', {s.algorithm} N={s.population} K={s.iterations}; start "
        f'{_fmt(start)}; goals on {node.resolve_topic_name(contract.GOAL_TOPIC)}'
    )
    if scenario_given:
        node.log().info(text)
    else:
        node.log().warn(
            text + '; NO SCENARIO GIVEN: planning on the built-in complex '
            'forest (pass --params-file keyed to this node, or set '
            f'{REQUIRE_SCENARIO}:=true to refuse to start without one)'
        )
