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
The node's ROS parameters: names, defaults, descriptors and validation.

Every field of the scenario and of the planner settings is a parameter, named as in the
scenario file: the planner's (``planner.*``, each algorithm's ``planner.<algorithm>.*``,
``cost.*``) come from the one declaration in ``grkoa_planner/settings.py``, descriptors
included (description, true integer or floating-point range, allowed values in
``additional_constraints``), so ``ros2 param describe`` shows the limits the planner
enforces. Defaults are the bundled complex forest (``config/complex_forest.yaml``), so a
node started without a parameters file plans there.

``settings_from_parameters`` checks a whole set at once with the core's own code
(``Scenario``, ``PlannerSettings``, ``build_problem``), so the node accepts exactly what
``plan()`` accepts, and every error names the parameter and its value.
"""

import dataclasses
from dataclasses import dataclass
import math
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.parameter import Parameter

from ..errors import PLACEMENT_CODES, PlanInputError
from ..limits import PARAMETER_CAPS
from ..planning.planner import build_problem
from ..resources import config_path
from ..settings import PlannerSettings, Spec, specs
from ..world.scenario import (
    HILL_ARRAYS,
    PARAMETERS as SCENARIO_PARAMETERS,
    Scenario,
    SCENARIO_NAMES,
    THREAT_ARRAYS,
)

HILLS = HILL_ARRAYS
THREATS = THREAT_ARRAYS
GOAL_HEIGHT = 'planner.goal_height_above_ground'

_INT_MIN, _INT_MAX = -(2**63), 2**63 - 1


def _describe(description: str, lo=None, hi=None, constraints: str = '') -> ParameterDescriptor:
    d = ParameterDescriptor(description=description, additional_constraints=constraints)
    if isinstance(lo, int) and isinstance(hi, int):
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif lo is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ]
    return d


def spec_descriptor(spec: Spec) -> ParameterDescriptor:
    """Return the ROS descriptor of a setting: its words, range and allowed values."""
    if spec.kind == 'integer':
        lo = _INT_MIN if spec.lo is None else int(spec.lo)
        hi = _INT_MAX if spec.hi is None else int(spec.hi)
        return _describe(spec.description, lo, hi, spec.constraints)
    if spec.kind == 'number':
        lo = -math.inf if spec.lo is None else float(spec.lo)
        hi = math.inf if spec.hi is None else float(spec.hi)
        return _describe(spec.description, lo, hi, spec.constraints)
    return _describe(spec.description, constraints=spec.constraints)


def node_spec(spec: Spec) -> Spec:
    """
    Return ``spec`` with the node's tighter upper limit where it has one.

    The library allows larger sizes than the node: the node must answer every request and
    parameter change within a second, so its budget (``limits.PARAMETER_CAPS``, checked by
    ros/requests.py) is stricter, and the declared range is the one it enforces.
    """
    limit = PARAMETER_CAPS.get(spec.name)
    if limit is None or (spec.hi is not None and spec.hi <= limit):
        return spec
    return dataclasses.replace(spec, hi=limit, hi_open=False)


def default_values() -> Dict[str, Any]:
    """Every parameter's default: the bundled complex forest plus the settings' defaults."""
    forest = Scenario.from_yaml(config_path('complex_forest.yaml'))
    values = dict(forest.to_parameters())
    values.update(PlannerSettings.from_parameters(forest.extra).to_parameters())
    return values


def declarations() -> List[Tuple[str, Any, ParameterDescriptor]]:
    """
    (name, default or Parameter.Type, descriptor) for every parameter, in a stable order.

    The terrain and threat arrays are declared by type only: the node fills the ones a
    parameters file left out (see ``startup.declare_parameters``), because an absent
    threat list must mean "no threats" and an empty list cannot be typed by ROS.
    """
    v = default_values()
    table = []
    for p in SCENARIO_PARAMETERS:
        default = Parameter.Type.DOUBLE_ARRAY if p.kind == 'array' else v[p.name]
        lo, hi = (p.lo, p.hi) if p.kind == 'number' else (None, None)
        table.append((p.name, default, _describe(p.description, lo, hi, p.constraints)))
    table += [(spec.name, v[spec.name], spec_descriptor(node_spec(spec))) for spec in specs()]
    return table


def grid_base_dir(values: Mapping[str, Any], base_dirs: Sequence[str]) -> Optional[str]:
    """Return the first of ``base_dirs`` that holds the relative raster file, if any."""
    name = values.get('terrain.grid.file')
    if not isinstance(name, str) or not name or os.path.isabs(name):
        return None
    for folder in base_dirs:
        if os.path.exists(os.path.join(folder, name)):
            return folder
    return None


@dataclass(frozen=True, eq=False)
class Settings:
    """One validated, immutable snapshot of all parameters; the worker plans with one."""

    scenario: Scenario
    planner: PlannerSettings

    @property
    def frame_id(self) -> str:
        return self.scenario.frame_id

    @property
    def algorithm(self) -> str:
        return self.planner.algorithm

    @property
    def population(self) -> int:
        return self.planner.population

    @property
    def iterations(self) -> int:
        return self.planner.iterations

    @property
    def seed(self) -> int:
        return self.planner.seed

    @property
    def waypoints(self) -> int:
        return self.planner.waypoints

    @property
    def samples(self) -> int:
        return self.planner.samples

    @property
    def hyper(self):
        """Return the selected algorithm's hyper-parameters (a dataclass of settings.py)."""
        return self.planner.hyper()

    @property
    def goal_height(self) -> float:
        return self.planner.goal_height_above_ground

    def plan_arguments(self) -> Dict[str, Any]:
        """Keyword arguments of ``planner.plan`` (besides start, goal and the callbacks)."""
        return {'settings': self.planner}


def settings_from_parameters(
    values: Mapping[str, Any], scenario: Scenario = None, base_dirs: Sequence[str] = ()
) -> Settings:
    """
    Validate a whole parameter set (name -> value, unset ones left out) together.

    ``scenario``, when given, is the already validated scenario of ``values`` (the node
    passes it when no scenario parameter changed, so the world's set-up is not redone).
    ``base_dirs``: the folders of the node's parameters files, where a relative
    ``terrain.grid.file`` is looked for first. Raises PlanInputError naming the bad
    parameter and its value.
    """
    if scenario is None:
        scenario = Scenario.from_dict(
            {k: v for k, v in values.items() if k in SCENARIO_NAMES},
            base_dir=grid_base_dir(values, base_dirs),
        )
    planner = PlannerSettings.from_parameters(
        {k: v for k, v in values.items() if k not in SCENARIO_NAMES}
    )
    # Everything plan() checks before it optimises: sizes, options, the optimiser. Where
    # the default start and goal lie is not checked here: a world that puts them inside a
    # threat is still accepted (the node reports it, and refuses goals from such a start).
    try:
        build_problem(scenario, settings=planner)
    except PlanInputError as exc:
        if exc.code not in PLACEMENT_CODES or exc.field not in ('start', 'goal'):
            raise
    from ..planning.optimizers import OPTIMIZERS

    for algo, cls in OPTIMIZERS.items():  # every algorithm's, not only the selected
        cls(getattr(planner, algo))
    goal_height = planner.goal_height_above_ground
    if not goal_height >= scenario.clearance:
        raise PlanInputError(
            f'{GOAL_HEIGHT}={goal_height:g} must be >= uav.clearance='
            f'{scenario.clearance:g}, or a lifted goal would be refused',
            GOAL_HEIGHT,
        )
    return Settings(scenario=scenario, planner=planner)
