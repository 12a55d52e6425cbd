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
grkoa_planner: GRKOA 3-D UAV trajectory planning over forested, hilly terrain.

The layers: ``world/`` (scenario, terrain), ``path/`` (spline, timing, cost, check),
``planning/`` (optimisers, corridors, pipeline, plan), ``ros/`` (the node) and ``apps/`` (CLI,
experiment, demo, plotting). The core (this package minus ``ros/``, ``apps/demo/`` and the
``node.py`` shim) imports no ROS module; ``test/test_layout.py`` checks it::

    from grkoa_planner import Scenario, plan, PlanResult
    scenario = Scenario.from_yaml('config/complex_forest.yaml')
    result = plan(scenario, algorithm='grkoa', seed=0)            # the planning pipeline
    paper = plan(scenario, seed=0, **PAPER_MODE)   # the paper's GRKOA (refine=False,
                                                   # seeding='random')

The names below are imported on first use (PEP 562), not with the package: the node's
process must be able to take hold of its stop signals before numpy and scipy are imported
(see ``ros/lifetime.py``).
"""

import importlib

# Each public name and the module that defines it.
_EXPORTS = {
    'build_problem': 'planning.planner',
    'plan': 'planning.planner',
    'PlanResult': 'planning.planner',
    'solve': 'planning.planner',
    'Scenario': 'world.scenario',
    'PlannerSettings': 'settings',
    'PAPER_MODE': 'settings',
}

__all__ = [
    'build_problem',
    'PAPER_MODE',
    'Scenario',
    'plan',
    'PlannerSettings',
    'PlanResult',
    'solve',
]
__version__ = '0.1.0'


def __getattr__(name: str):
    """Import a public name, or a submodule, when it is first asked for."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f'.{_EXPORTS[name]}', __name__), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f'.{name}', __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f'{__name__}.{name}':
            raise
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
