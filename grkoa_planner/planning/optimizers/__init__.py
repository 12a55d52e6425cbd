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
The optimisers, by name: the four algorithms and the ablation variants of GRKOA/KOA.

``make_optimizer(name, hyper, **overrides)`` builds one from its hyper-parameter
dataclass (settings.py); ``hyper_parameters(name)`` gives their defaults as a dict.
"""

from typing import Dict

from .base import Optimizer, OptimizeResult
from .grkoa import GRKOA
from .koa import KOA
from .pso import PSO
from .woa import WOA
from ...errors import PlanInputError
from ...settings import ALGORITHM_NAMES, base_algorithm, hyper_for, VARIANTS

OPTIMIZERS = {'grkoa': GRKOA, 'koa': KOA, 'pso': PSO, 'woa': WOA}

__all__ = [
    'ALGORITHM_NAMES',
    'GRKOA',
    'KOA',
    'make_optimizer',
    'hyper_parameters',
    'Optimizer',
    'OptimizeResult',
    'OPTIMIZERS',
    'PSO',
    'VARIANTS',
    'WOA',
]


def make_optimizer(name: str, hyper=None, **overrides) -> Optimizer:
    """
    Build the optimiser called ``name``.

    ``hyper`` is its settings dataclass (``settings.GRKOAHyper`` ...; default: the
    defaults); a variant's defining settings are applied to it, then ``overrides``.
    """
    base, fixed = base_algorithm(name)
    cls = OPTIMIZERS[base]
    h = cls.Hyper() if hyper is None else hyper
    if type(h) is not cls.Hyper:
        raise PlanInputError(
            f'{name}: hyper={h!r} must be a {cls.Hyper.__name__}', cls.Hyper.PREFIX.rstrip('.')
        )
    changes = {**fixed, **overrides}
    optimizer = cls(h.replace(**changes) if changes else h)
    optimizer.name = name
    return optimizer


def hyper_parameters(name: str) -> Dict[str, object]:
    """Hyper-parameter name -> default value for ``name`` (a variant's settings applied)."""
    return hyper_for(name).to_dict()
