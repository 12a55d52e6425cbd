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
The planner's settings: one home for their names, defaults, types, ranges and descriptions.

Every setting is a field of a frozen dataclass, declared with ``number``, ``integer``,
``flag`` or ``choice``; the field's metadata holds its true range or allowed values and a
one-line description, and ``__post_init__`` validates every field against it, so the
settings are checked in one place whoever builds them (``plan()``, the CLIs, the node).

- ``PlannerSettings``: ``planner.algorithm``, ``planner.population``, ... and one
  hyper-parameter dataclass per algorithm (``planner.grkoa.*``: ``GRKOAHyper``, ...),
  plus the cost options (``cost.*``: ``CostSettings``).
- ``PlannerSettings.from_parameters(flat)`` reads the dotted keys of a ROS parameters file
  (the same file as the Scenario; unknown ``planner.*``/``cost.*`` keys are refused, with a
  suggestion for near misses); ``to_parameters()`` is its inverse.
- ``specs()`` lists every setting as a ``Spec`` (name, default, kind, range, choices,
  description): the node generates its ROS parameter descriptors from it.
- The validators (``check_number``, ``check_integer``, ``check_flag``, ``check_choice``)
  are the ones the Scenario and the optimisers use too.
- ``check_resources`` refuses sizes that cannot be planned within ``limits.MEMORY_BUDGET``
  (and, given the scenario, a terrain check of one path beyond ``limits.CHECK_WORK``).

Precedence, everywhere: an explicit argument (a ``plan()`` keyword, a CLI flag, a ROS
parameter set at run time) overrides the parameters file, which overrides these defaults.
"""

import dataclasses
from dataclasses import dataclass, field, fields
import difflib
import math
from typing import Any, ClassVar, Dict, Iterable, List, Mapping, Optional, Tuple

import numpy as np

from .errors import INVALID_PARAMETER, PlanInputError, RESOURCE_LIMIT, UNKNOWN_PARAMETER
from .limits import CHECK_POINTS, CHECK_WORK, MEMORY_BUDGET

_INT_MAX = 2**31 - 1


# ---- validators: the one home of the number/integer/flag/choice checks ---------------------
def _range_text(lo, hi, lo_open=False, hi_open=False) -> str:
    if lo is not None and hi is not None:
        return f'in {"(" if lo_open else "["}{lo:g}, {hi:g}{")" if hi_open else "]"}'
    if lo is not None:
        return f'{">" if lo_open else ">="} {lo:g}'
    if hi is not None:
        return f'{"<" if hi_open else "<="} {hi:g}'
    return 'finite'


def check_number(
    name: str,
    value: Any,
    lo: Optional[float] = None,
    hi: Optional[float] = None,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Check a finite real number (not a bool or a string) in the range; return a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise PlanInputError(f'{name}={value!r} must be a number', name)
    v = float(value)
    if (
        not math.isfinite(v)
        or (lo is not None and (v < lo or (lo_open and v == lo)))
        or (hi is not None and (v > hi or (hi_open and v == hi)))
    ):
        raise PlanInputError(
            f'{name}={value!r} must be a finite number {_range_text(lo, hi, lo_open, hi_open)}',
            name,
        )
    return v


def check_integer(
    name: str, value: Any, lo: Optional[int] = None, hi: Optional[int] = None
) -> int:
    """Check an integer (not a bool, not a float) in [lo, hi]; return an int."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise PlanInputError(f'{name}={value!r} must be an integer', name)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bound = f'>= {lo}' if hi is None else f'<= {hi}' if lo is None else f'>= {lo} and <= {hi}'
        raise PlanInputError(f'{name}={value!r} must be an integer {bound}', name)
    return int(value)


def check_flag(name: str, value: Any) -> bool:
    """Check a boolean switch (True or False, not 1 or 'yes')."""
    if not isinstance(value, (bool, np.bool_)):
        raise PlanInputError(f'{name}={value!r} must be True or False', name)
    return bool(value)


def check_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """One of the allowed strings."""
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise PlanInputError(
            f'{name}={value!r} must be one of {", ".join(map(repr, choices))}', name
        )
    return value


# ---- field declarations -------------------------------------------------------------------
def number(default: float, doc: str, lo=None, hi=None, lo_open=False, hi_open=False):
    """Declare a real-valued setting with its range and description."""
    return field(
        default=default,
        metadata={
            'kind': 'number',
            'doc': doc,
            'lo': lo,
            'hi': hi,
            'lo_open': lo_open,
            'hi_open': hi_open,
        },
    )


def integer(default: int, doc: str, lo=None, hi=None):
    """Declare an integer setting with its closed range and description."""
    return field(
        default=default,
        metadata={
            'kind': 'integer',
            'doc': doc,
            'lo': lo,
            'hi': hi,
            'lo_open': False,
            'hi_open': False,
        },
    )


def flag(default: bool, doc: str):
    """Declare a boolean switch with its description."""
    return field(default=default, metadata={'kind': 'flag', 'doc': doc})


def choice(default: str, doc: str, choices: Tuple[str, ...]):
    """Declare a string option with its allowed values and description."""
    return field(
        default=default, metadata={'kind': 'choice', 'doc': doc, 'choices': tuple(choices)}
    )


def _check_field(name: str, meta: Mapping[str, Any], value: Any):
    kind = meta['kind']
    if kind == 'number':
        return check_number(name, value, meta['lo'], meta['hi'], meta['lo_open'], meta['hi_open'])
    if kind == 'integer':
        return check_integer(name, value, meta['lo'], meta['hi'])
    if kind == 'flag':
        return check_flag(name, value)
    return check_choice(name, value, meta['choices'])


class _Validated:
    """Mixin of the settings dataclasses: validate every declared field at construction."""

    PREFIX: ClassVar[str] = ''

    def __post_init__(self):
        for f in fields(self):  # type: ignore[arg-type]  # every subclass is a dataclass
            if 'kind' in f.metadata:
                object.__setattr__(
                    self,
                    f.name,
                    _check_field(self.PREFIX + f.name, f.metadata, getattr(self, f.name)),
                )
        self._check()

    def _check(self) -> None:
        """Cross-field checks of a subclass."""

    def replace(self, **changes):
        """Return a copy with some fields changed (validated again); unknown names refused."""
        names = {f.name for f in fields(self)}  # type: ignore[arg-type]
        unknown = sorted(set(changes) - names)
        if unknown:
            raise PlanInputError(
                f'{self.PREFIX.rstrip(".") or "settings"}: unknown hyper-parameter(s) '
                f'{unknown}; known: {", ".join(sorted(names))}',
                self.PREFIX + unknown[0],
                UNKNOWN_PARAMETER,
            )
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def to_dict(self) -> Dict[str, Any]:
        """Field name -> value (this level only)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]


# ---- per-algorithm hyper-parameters ---------------------------------------------------------
UPDATE_ORDERS = ('snapshot', 'sequential')
PARTNER_MODES = ('single', 'mean')
L_MODES = ('reference', 'paper')


@dataclass(frozen=True)
class KOAHyper(_Validated):
    """KOA (Abdel-Basset et al. 2023): the paper's version unless reference_mu_bug."""

    PREFIX: ClassVar[str] = 'planner.koa.'
    mu0: float = number(
        0.1,
        'KOA mu0: mu(t) = mu0 exp(-gamma t / T), the gravity constant at t = 0.',
        lo=0.0,
        lo_open=True,
    )
    gamma: float = number(15.0, 'KOA gamma: the decay rate of mu(t).', lo=0.0)
    Tc: int = integer(
        3, 'KOA Tc: number of saw-tooth cycles of the a2 schedule.', lo=1, hi=_INT_MAX
    )
    reference_mu_bug: bool = flag(
        False,
        'Emulate the reference MATLAB code, which overwrites '
        'mu with the mass factor inside its planet loop.',
    )
    update_order: str = choice(
        'snapshot',
        "Population update order: 'snapshot' computes "
        'every candidate of a sweep from the sweep-start population '
        "(vectorised); 'sequential' moves planets one after the other "
        'as the reference code does.',
        UPDATE_ORDERS,
    )


@dataclass(frozen=True)
class GRKOAHyper(KOAHyper):
    """GRKOA: KOA plus inter-planet gravity, a Levy exploration step and a PSO velocity."""

    PREFIX: ClassVar[str] = 'planner.grkoa.'
    gravity: bool = flag(True, 'G1: inter-planet gravity Fgs replaces Fg in the exploration move.')
    levy: bool = flag(True, 'G2: add a Mantegna Levy step to the exploration move.')
    pso: bool = flag(True, 'G3: add a persistent, clamped PSO velocity to the exploitation move.')
    partner_mode: str = choice(
        'single',
        "Gravity partners: 'single', one random partner j != i; 'mean', the mean over all j != i.",
        PARTNER_MODES,
    )
    levy_beta: float = number(
        1.5, 'Levy exponent beta of the Mantegna step.', lo=0.0, hi=2.0, lo_open=True, hi_open=True
    )
    levy_scale: float = number(0.01, 'Levy step = levy_scale * s * (ub - lb).', lo=0.0)
    vmax_frac: float = number(
        0.2, 'PSO velocity clamp: |V| <= vmax_frac * (ub - lb).', lo=0.0, lo_open=True
    )
    w_max: float = number(0.9, 'PSO inertia at the first iteration (>= w_min).', lo=0.0)
    w_min: float = number(0.4, 'PSO inertia at the last iteration (<= w_max).', lo=0.0)
    c1: float = number(2.0, 'PSO cognitive coefficient c1.', lo=0.0)
    c2: float = number(2.0, 'PSO social coefficient c2.', lo=0.0)
    literal_brackets: bool = flag(
        False,
        "The seed formula's bracket placement in the exploitation move (h-term outside (1 - U1)).",
    )

    def _check(self):
        _check_inertia(self)


@dataclass(frozen=True)
class PSOHyper(_Validated):
    """Global-best PSO with linearly decreasing inertia."""

    PREFIX: ClassVar[str] = 'planner.pso.'
    w_max: float = number(0.9, 'Inertia at the first iteration (>= w_min).', lo=0.0)
    w_min: float = number(0.4, 'Inertia at the last iteration (<= w_max).', lo=0.0)
    c1: float = number(2.0, 'Cognitive coefficient c1.', lo=0.0)
    c2: float = number(2.0, 'Social coefficient c2.', lo=0.0)
    vmax_frac: float = number(
        0.2, 'Velocity clamp: |V| <= vmax_frac * (ub - lb).', lo=0.0, lo_open=True
    )

    def _check(self):
        _check_inertia(self)


@dataclass(frozen=True)
class WOAHyper(_Validated):
    """Whale Optimization Algorithm (Mirjalili & Lewis 2016)."""

    PREFIX: ClassVar[str] = 'planner.woa.'
    b: float = number(1.0, 'Spiral constant b.', lo=0.0, lo_open=True)
    l_mode: str = choice(
        'reference',
        "Spiral parameter l: 'reference', the reference code's schedule; 'paper', l ~ U(-1, 1).",
        L_MODES,
    )
    per_dim_random: bool = flag(
        True,
        'Random whale of the search move drawn per dimension '
        '(the reference code) rather than per whale.',
    )


def _check_inertia(h) -> None:
    if h.w_min > h.w_max:
        raise PlanInputError(
            f'{h.PREFIX}w_min={h.w_min!r} must not exceed {h.PREFIX}w_max={h.w_max!r}',
            h.PREFIX + 'w_min',
        )


HYPER = {'grkoa': GRKOAHyper, 'koa': KOAHyper, 'pso': PSOHyper, 'woa': WOAHyper}

# Ablation name -> (base algorithm, the hyper-parameters that define the variant).
VARIANTS: Mapping[str, Tuple[str, Dict[str, Any]]] = {
    'grkoa-no-gravity': ('grkoa', {'gravity': False}),
    'grkoa-no-levy': ('grkoa', {'levy': False}),
    'grkoa-no-pso': ('grkoa', {'pso': False}),
    'koa-matlab': ('koa', {'reference_mu_bug': True}),
}
ALGORITHM_NAMES = tuple(HYPER) + tuple(VARIANTS)


def base_algorithm(name: Any) -> Tuple[str, Dict[str, Any]]:
    """Algorithm name -> (base algorithm, the variant's fixed hyper-parameters)."""
    if isinstance(name, str) and name in HYPER:
        return name, {}
    if isinstance(name, str) and name in VARIANTS:
        base, fixed = VARIANTS[name]
        return base, dict(fixed)
    raise PlanInputError(
        f'algorithm={name!r} is not one of {", ".join(ALGORITHM_NAMES)}', 'planner.algorithm'
    )


def hyper_for(name: str, base: Optional[Any] = None):
    """Return algorithm ``name``'s hyper-parameters: ``base`` (or the defaults), variant on."""
    algo, fixed = base_algorithm(name)
    hyper = HYPER[algo]() if base is None else base
    return hyper.replace(**fixed) if fixed else hyper


# ---- cost options and the planner ---------------------------------------------------------
@dataclass(frozen=True)
class CostSettings(_Validated):
    """Options of the path cost (``PathCost``)."""

    PREFIX: ClassVar[str] = 'cost.'
    check_spacing: float = number(
        1.0,
        'Largest spacing of the terrain check points along a '
        'segment the cost cannot prove clear from its ends. A '
        'spacing whose check points of one path exceed the '
        'budget (limits.CHECK_WORK) is refused.',
        lo=1e-3,
        hi=100.0,
    )
    threat_weight: float = number(1.0, 'Weight w_T of the threat-exposure term.', lo=0.0)
    penalty: float = number(
        1e3, 'Penalty P per violated check (plus its depth).', lo=0.0, lo_open=True
    )

    def options(self) -> Dict[str, float]:
        """Return the keyword arguments of ``PathCost``."""
        return self.to_dict()


SEEDINGS = ('random', 'corridors')
# The GRKOA paper's planner: the optimiser alone, from a uniform random population, with no
# corridor start and no refinement. ``plan(scenario, **PAPER_MODE)``; the experiment uses it.
PAPER_MODE = {'refine': False, 'seeding': 'random'}
# What the node does with the last goal when the world changes (ros/world_state.py).
REPLAN_MODES = ('if_blocked', 'always', 'never')


@dataclass(frozen=True)
class PlannerSettings(_Validated):
    """Everything ``plan()`` needs besides the Scenario, start, goal and callbacks."""

    PREFIX: ClassVar[str] = 'planner.'
    algorithm: str = choice(
        'grkoa', 'Optimiser: grkoa, koa, pso, woa or an ablation variant.', ALGORITHM_NAMES
    )
    population: int = integer(30, 'Population size N.', lo=2, hi=100_000)
    iterations: int = integer(
        50, 'Iterations K; N (K + 1) objective evaluations in all.', lo=0, hi=10_000_000
    )
    waypoints: int = integer(
        5,
        'Optimised intermediate waypoints n (3n decision '
        'variables); 0: chosen from the route (the turns of the '
        "shortest corridor; 5 in the paper's mode).",
        lo=0,
        hi=1000,
    )
    samples: int = integer(100, 'Samples M of the smoothed path.', lo=2, hi=1_000_000)
    seed: int = integer(
        0, 'Random seed; -1 draws a fresh seed for every plan.', lo=-1, hi=_INT_MAX
    )
    refine: bool = flag(
        True,
        'Refine the best candidates by a gradient method on the '
        "spline's control points, accepted only if the exact check passes "
        "(false, with seeding random: the paper's planner).",
    )
    seeding: str = choice(
        'corridors',
        "Initial population: 'corridors', a third of it "
        'from distinct free-space corridors of a coarse graph search, the '
        "rest uniform; 'random', all uniform in the box (the paper).",
        SEEDINGS,
    )
    stall_iterations: int = integer(
        5,
        'With refine: the global search ends once this many iterations in a row have not '
        'lowered its best by more than 0.01 %, and the refinement goes on from there '
        '(0: never; all planner.iterations are run).',
        lo=0,
        hi=10_000_000,
    )
    more_waypoints: int = integer(
        0,
        'With refine: after the refinement, try the path again '
        'with this many waypoints (0: off), kept if it costs less.',
        lo=0,
        hi=100,
    )
    replan_on_change: str = choice(
        REPLAN_MODES[0],
        'Node only: what the node does with the last goal when the world '
        '(terrain, threats, bounds, UAV geometry, frame) changes at run time: if_blocked '
        're-plans it from the current start when its path is no longer feasible (or it has '
        'none); always re-plans after every change; never does not. A running plan is not '
        'restarted: it finishes, is re-checked against the world of that moment, and is '
        're-planned if it is no longer feasible. A latched path that is no longer feasible '
        'is withdrawn (an empty Path) in every mode.',
        REPLAN_MODES,
    )
    goal_height_above_ground: float = number(
        10.0,
        "Node only: a goal with z <= 0 (as RViz's 2D Goal Pose sends) is lifted to "
        'this height above the terrain under it (>= uav.clearance).',
        lo=0.0,
        hi=1e6,
    )
    start_timeout: float = number(
        1.0,
        'Node only: a goal is refused (START_STALE) while the start is the last ~/odom '
        'position and that message arrived more than this many seconds ago (0: never).',
        lo=0.0,
        hi=3600.0,
    )
    get_plan_timeout: float = number(
        2.0,
        'Node only: a ~/get_plan query that has planned this many seconds while another '
        'query waits is stopped and answered with an empty path (state preempted, the '
        'reason on ~/status), so that a long query cannot hold the queue.',
        lo=0.0,
        hi=3600.0,
        lo_open=True,
    )
    grkoa: GRKOAHyper = field(default_factory=GRKOAHyper)
    koa: KOAHyper = field(default_factory=KOAHyper)
    pso: PSOHyper = field(default_factory=PSOHyper)
    woa: WOAHyper = field(default_factory=WOAHyper)
    cost: CostSettings = field(default_factory=CostSettings)

    def _check(self):
        for f in fields(self):
            cls = _NESTED.get(f.name)
            if cls is not None and not isinstance(getattr(self, f.name), cls):
                raise PlanInputError(
                    f'planner settings: {f.name}={getattr(self, f.name)!r} '
                    f'must be a {cls.__name__}',
                    _nested_prefix(f.name),
                )

    def hyper(self, algorithm: Optional[str] = None):
        """Hyper-parameters of ``algorithm`` (default: this one), a variant's fixed ones on."""
        name = self.algorithm if algorithm is None else algorithm
        return hyper_for(name, getattr(self, base_algorithm(name)[0]))

    # ---- parameters files ------------------------------------------------------------------
    @classmethod
    def from_parameters(
        cls, flat: Mapping[str, Any], base: Optional['PlannerSettings'] = None
    ) -> 'PlannerSettings':
        """
        Build from dotted parameter names (``planner.population``, ``cost.penalty``, ...).

        Keys outside ``planner.*``/``cost.*`` are ignored (the Scenario's); an unknown key
        inside them is refused (UNKNOWN_PARAMETER, with a suggestion); a bad value is
        refused naming the key (INVALID_PARAMETER). Unset keys keep ``base``'s value (by
        default, the defaults).
        """
        base = cls() if base is None else base
        top: Dict[str, Any] = {}
        nested: Dict[str, Dict[str, Any]] = {}
        unknown = []
        for key, value in flat.items():
            if not isinstance(key, str) or not key.startswith(('planner.', 'cost.')):
                continue
            target = _KEY_INDEX.get(key)
            if target is None:
                unknown.append(key)
            elif target[0] is None:
                top[target[1]] = value
            else:
                nested.setdefault(target[0], {})[target[1]] = value
        if unknown:
            raise unknown_keys_error(unknown, PARAMETER_NAMES)
        for group, changes in nested.items():
            top[group] = getattr(base, group).replace(**changes)
        return dataclasses.replace(base, **top) if top else base

    def to_parameters(self) -> Dict[str, Any]:
        """Dotted name -> value of every setting (inverse of ``from_parameters``)."""
        out = {}
        for key, (group, name) in _KEY_INDEX.items():
            out[key] = getattr(self if group is None else getattr(self, group), name)
        return out


_NESTED: Dict[str, Any] = {
    'grkoa': GRKOAHyper,
    'koa': KOAHyper,
    'pso': PSOHyper,
    'woa': WOAHyper,
    'cost': CostSettings,
}


def _nested_prefix(group: str) -> str:
    return _NESTED[group].PREFIX


def _build_index() -> Dict[str, Tuple[Optional[str], str]]:
    index: Dict[str, Tuple[Optional[str], str]] = {}
    for f in fields(PlannerSettings):
        if f.name in _NESTED:
            for g in fields(_NESTED[f.name]):
                index[_NESTED[f.name].PREFIX + g.name] = (f.name, g.name)
        else:
            index[PlannerSettings.PREFIX + f.name] = (None, f.name)
    return index


_KEY_INDEX = _build_index()
PARAMETER_NAMES = tuple(_KEY_INDEX)  # every planner.* and cost.* key, in a stable order


@dataclass(frozen=True)
class Spec:
    """One setting as the node declares it: see ``specs``."""

    name: str  # dotted parameter name
    default: Any
    kind: str  # 'number' | 'integer' | 'flag' | 'choice'
    description: str
    lo: Optional[float] = None
    hi: Optional[float] = None
    lo_open: bool = False
    hi_open: bool = False
    choices: Tuple[str, ...] = ()

    @property
    def constraints(self) -> str:
        """Return the allowed values in words, e.g. ``'in (0, 2)'`` or ``'one of a, b'``."""
        if self.kind == 'choice':
            return 'one of ' + ', '.join(self.choices)
        if self.kind == 'flag':
            return 'true or false'
        text = _range_text(self.lo, self.hi, self.lo_open, self.hi_open)
        return ('integer ' if self.kind == 'integer' else '') + text


def specs() -> List[Spec]:
    """Every planner.* and cost.* setting with its default, range and description."""
    defaults = PlannerSettings()
    out = []
    for key, (group, name) in _KEY_INDEX.items():
        owner = PlannerSettings if group is None else _NESTED[group]
        f = next(g for g in fields(owner) if g.name == name)
        m = f.metadata
        obj = defaults if group is None else getattr(defaults, group)
        out.append(
            Spec(
                name=key,
                default=getattr(obj, name),
                kind=m['kind'],
                description=m['doc'],
                lo=m.get('lo'),
                hi=m.get('hi'),
                lo_open=m.get('lo_open', False),
                hi_open=m.get('hi_open', False),
                choices=m.get('choices', ()),
            )
        )
    return out


def with_suggestion(key: str, known: Iterable[str]) -> str:
    """Return ``key``, followed by '(did you mean K?)' when a known key K is near it."""
    near = difflib.get_close_matches(key, list(known), n=1, cutoff=0.75)
    return f'{key} (did you mean {near[0]}?)' if near else key


def unknown_keys_error(unknown: Iterable[str], known: Iterable[str]) -> PlanInputError:
    """One error naming every unknown key, each with a suggestion when one is near."""
    known = list(known)
    unknown = sorted(unknown)
    parts = [with_suggestion(key, known) for key in unknown]
    return PlanInputError(
        f'unknown parameter{"s" if len(unknown) > 1 else ""}: {", ".join(parts)}',
        unknown[0],
        UNKNOWN_PARAMETER,
    )


# ---- resource budget ------------------------------------------------------------------------
# The limits (MEMORY_BUDGET; CHECK_POINTS, the cost's terrain check points per
# terrain_deficits call, in groups of rows (PathCost._terrain_terms); CHECK_WORK, one path's
# check points x (hills + CHECK_POINT_OVERHEAD), the smallest piece of an evaluation that
# cannot be split) are in limits.py. Measured: a check point needs about CHECK_POINT_BYTES
# while the call runs, and costs about as much as CHECK_POINT_OVERHEAD hills.
CHECK_POINT_BYTES = 128
CHECK_POINT_OVERHEAD = 40


def row_check_points(settings: PlannerSettings, scenario, waypoints: Optional[int] = None) -> int:
    """
    Return the most terrain check points one path of these settings can need in the cost.

    ``waypoints`` defaults to ``planner.waypoints`` (the optimiser's paths); the
    refinement's second try has ``planner.more_waypoints``.

    A segment the curvature bound cannot prove clear is split into pieces of at most
    ``cost.check_spacing``: a path of length L has at most L / spacing + M check points.
    The sampled B-spline is never longer than its control polygon (start, the n waypoints,
    goal), and each of its n + 1 legs is at most the box's diagonal.
    """
    legs = (settings.waypoints if waypoints is None else int(waypoints)) + 1
    return (
        int(math.ceil(legs * _diagonal(scenario) / settings.cost.check_spacing)) + settings.samples
    )


def _diagonal(scenario) -> float:
    return float(
        np.linalg.norm(
            np.asarray(scenario.bounds_max, dtype=float)
            - np.asarray(scenario.bounds_min, dtype=float)
        )
    )


def plan_memory(settings: PlannerSettings, scenario=None) -> Dict[str, float]:
    """
    Estimate, in bytes, the largest arrays one plan builds with these settings.

    - ``pairwise``: GRKOA's inter-planet gravity builds N x N arrays (the Gram matrix of the
      largest pair distance, about 4 of them alive at once; the 'mean' partner mode about
      8);
    - ``population``: the optimiser's N x 3n arrays (about 40 alive during a sweep);
    - ``paths``: the cost's N x M arrays for the sampled paths (about 40 alive);
    - ``spline``: the M x (n + 2) B-spline basis (of the more_waypoints too, when on);
    - ``refine``: the refinement's maps of its ~3M check points, (3M, n);
    - with the ``scenario`` (a ``Scenario``): ``check_points``, the cost's terrain check
      points of one group of rows (``row_check_points``, CHECK_POINTS), and the
      refinement's per-evaluation arrays, (3M, hills) and (threats, M).
    """
    h = settings.hyper()
    N, M, n = settings.population, settings.samples, settings.waypoints
    fine = max(n, settings.more_waypoints) if settings.refine else n
    pairwise = 0
    if isinstance(h, GRKOAHyper) and h.gravity:
        pairwise = 8 * N * N * (8 if h.partner_mode == 'mean' else 4)
    use: Dict[str, float] = {
        'pairwise': pairwise,
        'population': 8 * N * 3 * n * 40,
        'paths': 8 * N * M * 40,
        'spline': 8 * M * (fine + 2),
        'refine': 8 * 3 * M * fine * 2 if settings.refine else 0,
    }
    if scenario is not None:
        per_row = row_check_points(settings, scenario)
        use['check_points'] = CHECK_POINT_BYTES * min(N * per_row, max(CHECK_POINTS, per_row))
        if settings.refine:
            use['refine'] += (
                8 * M * (3 * (scenario.n_hills + 10) + 16 * scenario.n_effective_threats)
            )
    return use


def check_resources(
    settings: PlannerSettings, budget: float = MEMORY_BUDGET, scenario=None
) -> None:
    """
    Refuse (RESOURCE_LIMIT) settings that cannot be planned within the budget.

    The largest arrays (``plan_memory``) must fit in ``budget``; with the ``scenario``, one
    path's terrain check points (``row_check_points``) must also stay within CHECK_WORK,
    the work of the smallest piece of an evaluation that a stop cannot interrupt.
    """
    use = plan_memory(settings, scenario)
    what, size = max(use.items(), key=lambda kv: kv[1])
    if sum(use.values()) > budget:
        N, M, n = settings.population, settings.samples, settings.waypoints
        spacing = f'cost.check_spacing={settings.cost.check_spacing:g}'
        fine = max(n, settings.more_waypoints)
        words = {
            'pairwise': (
                f'planner.population={N}',
                f'{settings.algorithm} builds {N}^2 pairwise arrays',
            ),
            'population': (f'planner.population={N}', f'{N} x {3 * n} population arrays'),
            'paths': (f'planner.samples={M}', f'{N} paths of {M} samples'),
            'spline': (
                (f'planner.more_waypoints={fine}' if fine > n else f'planner.samples={M}'),
                f'a {M} x {fine + 2} spline basis',
            ),
            'refine': (
                (f'planner.more_waypoints={fine}' if fine > n else f'planner.samples={M}'),
                f'the refinement of {fine} waypoints on {M} samples',
            ),
            'check_points': (
                spacing,
                f'{N} paths of planner.waypoints={n} in these bounds, '
                'with terrain check points at most '
                f'{settings.cost.check_spacing:g} apart,',
            ),
        }
        name, reason = words[what]
        raise PlanInputError(
            f'{name}: {reason} need about {size / 2**30:.2f} GiB '
            f'({sum(use.values()) / 2**30:.2f} GiB in all); the limit is '
            f'{budget / 2**30:.2f} GiB',
            name.split('=')[0],
            RESOURCE_LIMIT,
        )
    if scenario is not None:
        n = settings.waypoints
        fine = max(n, settings.more_waypoints) if settings.refine else n
        points = row_check_points(settings, scenario, fine)
        work = float(points) * (scenario.n_hills + CHECK_POINT_OVERHEAD)
        if work > CHECK_WORK:
            which = f'planner.more_waypoints={fine}' if fine > n else f'planner.waypoints={n}'
            raise PlanInputError(
                f'cost.check_spacing={settings.cost.check_spacing:g}: with '
                f'{which} in bounds of diagonal '
                f'{_diagonal(scenario):.4g}, one path may need {points:.3g} terrain check '
                f'points, {work:.3g} terrain terms with {scenario.n_hills} terrain.hills '
                f'(the work of one path, which a stop cannot interrupt); the limit is '
                f'{CHECK_WORK:.3g}',
                'cost.check_spacing',
                RESOURCE_LIMIT,
            )


__all__ = [
    'ALGORITHM_NAMES',
    'base_algorithm',
    'check_choice',
    'check_flag',
    'check_integer',
    'check_number',
    'check_resources',
    'CostSettings',
    'GRKOAHyper',
    'HYPER',
    'hyper_for',
    'INVALID_PARAMETER',
    'KOAHyper',
    'PAPER_MODE',
    'PARAMETER_NAMES',
    'plan_memory',
    'PlannerSettings',
    'PSOHyper',
    'REPLAN_MODES',
    'row_check_points',
    'SEEDINGS',
    'Spec',
    'specs',
    'unknown_keys_error',
    'VARIANTS',
    'with_suggestion',
    'WOAHyper',
]
