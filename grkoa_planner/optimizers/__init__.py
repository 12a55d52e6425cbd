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

``make_optimizer(name, **hyper)`` builds one; ``hyper_parameters(name)`` gives the
defaults of its hyper-parameters (used to declare the node's ROS parameters).
"""

import inspect
from typing import Any, Dict, Mapping, Tuple

from .base import Optimizer, OptimizeResult
from .grkoa import GRKOA
from .koa import KOA
from .pso import PSO
from .woa import WOA

OPTIMIZERS = {'grkoa': GRKOA, 'koa': KOA, 'pso': PSO, 'woa': WOA}

# Ablation name -> (base algorithm, hyper-parameters that define the variant).
VARIANTS: Mapping[str, Tuple[str, Dict[str, Any]]] = {
    'grkoa-no-gravity': ('grkoa', {'gravity': False}),
    'grkoa-no-levy': ('grkoa', {'levy': False}),
    'grkoa-no-pso': ('grkoa', {'pso': False}),
    'koa-matlab': ('koa', {'reference_mu_bug': True}),
}

ALGORITHM_NAMES = tuple(OPTIMIZERS) + tuple(VARIANTS)

__all__ = ['ALGORITHM_NAMES', 'GRKOA', 'KOA', 'make_optimizer', 'hyper_parameters',
           'Optimizer', 'OptimizeResult', 'OPTIMIZERS', 'PSO', 'VARIANTS', 'WOA']


def _resolve(name) -> Tuple[type, Dict[str, Any]]:
    """Name -> (optimiser class, the variant's hyper-parameters); ValueError if unknown."""
    if isinstance(name, str) and name in OPTIMIZERS:
        return OPTIMIZERS[name], {}
    if isinstance(name, str) and name in VARIANTS:
        base, kwargs = VARIANTS[name]
        return OPTIMIZERS[base], dict(kwargs)
    raise ValueError(f'algorithm={name!r} is not one of {", ".join(ALGORITHM_NAMES)}')


def make_optimizer(name: str, **hyper) -> Optimizer:
    """Build the optimiser called ``name``; ``hyper`` overrides a variant's settings."""
    cls, kwargs = _resolve(name)
    optimizer = cls(**{**kwargs, **hyper})
    optimizer.name = name
    return optimizer


def hyper_parameters(name: str) -> Dict[str, Any]:
    """Hyper-parameter name -> default value for ``name`` (a variant's settings applied)."""
    cls, kwargs = _resolve(name)
    defaults = {}
    for klass in reversed(cls.__mro__):            # base class first, e.g. KOA then GRKOA
        init = klass.__dict__.get('__init__')
        if init is None or klass is object:
            continue
        for p in inspect.signature(init).parameters.values():
            if p.kind is p.KEYWORD_ONLY:
                defaults[p.name] = p.default
    defaults.update(kwargs)
    return defaults
