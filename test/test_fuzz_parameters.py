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
Property-based fuzzing of the node's parameter validation (hypothesis, derandomised).

- In-process, 10 000 random changes to the node's parameters (sizes, NaN/inf, extreme
  magnitudes, inconsistent lengths), each of the declared type; those that rclpy's
  declared ranges let through reach the node's validation: it never raises, and every
  refusal names a field it concerns (validation only: no planning). The 10 000 are drawn
  by a seeded numpy sampler of the same values as the hypothesis strategies below, which
  cost some 4 ms a case to draw (five times the validation); hypothesis itself draws
  1000 more, for its bias to edge cases and its shrinking of a failure.
- In-process, 300 plausible changes of the world (every world parameter of the scenario's
  table, hill threats and their radius scale included): each accepted one is planned in
  the paper's fast mode, and every path the planner calls feasible is feasible in the
  changed world by the stress suite's independent checker.
- Over DDS, 150 random changes against a running node through its parameter service: each
  is answered (the speed is the stress suite's business), the node stays alive, and a
  refused change leaves its parameters as they were.
"""

import math

from grkoa_planner.errors import PLACEMENT_CODES, PlanInputError
from grkoa_planner.planning.planner import plan
from grkoa_planner.ros.parameter_handler import check_change
from grkoa_planner.ros.parameters import declarations, default_values, settings_from_parameters
from grkoa_planner.settings import PAPER_MODE
from grkoa_planner.world.scenario import PARAMETERS_BY_NAME, WORLD_NAMES
from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from stress.feasibility import World

DEFAULTS = default_values()
BASE = dict(DEFAULTS)
CURRENT = settings_from_parameters(BASE)
NAMES = sorted(BASE)
GROUPS = {'terrain.hills', 'threats'}
RANGES = {
    name: (d.floating_point_range or d.integer_range or [None])[0] for name, _, d in declarations()
}


def rclpy_passes(name, value):
    """Whether rclpy's descriptor range lets a scalar through to the node's callback."""
    r = RANGES.get(name)
    if r is None or isinstance(value, (list, str, bool)):
        return True
    lo, hi = min(r.from_value, r.to_value), max(r.from_value, r.to_value)
    close = (
        (lambda a, b: math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6))
        if isinstance(value, float)
        else (lambda a, b: a == b)
    )
    return bool((lo < value or close(lo, value)) and (value < hi or close(value, hi)))


FLOATS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300, 1e-154, 5e-324, 1.0, 2.0]),
    st.floats(-200.0, 1200.0),
)
INTS = st.one_of(
    st.integers(-(2**63), 2**63 - 1),
    st.integers(-5, 2000),
    st.sampled_from([0, 1, 2, 3, 20000, 10**6, 2**31]),
)
ARRAYS = st.one_of(
    st.lists(FLOATS, max_size=14),
    st.builds(lambda v, n: [v] * n, FLOATS, st.sampled_from([0, 1, 3, 4, 5, 12, 13, 1001])),
    st.lists(st.floats(0.0, 100.0), min_size=3, max_size=3),
)


def value_of(name):
    """Return a strategy for values of ``name``'s declared type (what rclpy lets through)."""
    default = DEFAULTS[name]
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return INTS
    if isinstance(default, float):
        return FLOATS
    if isinstance(default, str):
        return st.one_of(
            st.sampled_from(
                ['grkoa', 'koa', 'pso', 'woa', 'map', 'odom', '', 'mean', 'nearest', 'fitness']
            ),
            st.text(max_size=8),
        )
    return ARRAYS


CHANGES = st.lists(st.sampled_from(NAMES), min_size=1, max_size=4, unique=True).flatmap(
    lambda names: st.fixed_dictionaries({n: value_of(n) for n in names})
)


def named(reason, names):
    """Whether a refusal's reason names a changed parameter, its group, or start/goal."""
    candidates = set(names) | {'start', 'goal'}
    candidates |= {n.rsplit('.', 1)[0] for n in names}
    candidates |= {g for g in GROUPS if any(n.startswith(g) for n in names)}
    return any(c in reason for c in candidates)


# The same values as FLOATS, INTS, ARRAYS and the strings of value_of, drawn by numpy.
SPECIAL_FLOATS = [0.0, -0.0, 1e-300, 1e300, -1e300, 1e-154, 5e-324, 1.0, 2.0]
SPECIAL_FLOATS += [math.nan, math.inf, -math.inf, 1.7976931348623157e308]
SPECIAL_INTS = [0, 1, 2, 3, 20000, 10**6, 2**31, -(2**63), 2**63 - 1]
WORDS = ['grkoa', 'koa', 'pso', 'woa', 'map', 'odom', '', 'mean', 'nearest', 'fitness']
REPEATS = [0, 1, 3, 4, 5, 12, 13, 1001]


def random_float(rng: np.random.Generator) -> float:
    """Draw any double (random bits: every magnitude, NaN, inf), a special one or a plain one."""
    kind = rng.integers(3)
    if kind == 0:
        return float(np.frombuffer(rng.bytes(8), dtype=np.float64)[0])
    if kind == 1:
        return SPECIAL_FLOATS[rng.integers(len(SPECIAL_FLOATS))]
    return float(rng.uniform(-200.0, 1200.0))


def random_value(name: str, rng: np.random.Generator):
    """Draw a value of ``name``'s declared type, as ``value_of(name)`` does."""
    default = DEFAULTS[name]
    if isinstance(default, bool):
        return bool(rng.integers(2))
    if isinstance(default, int):
        kind = rng.integers(3)
        if kind == 0:
            return int(rng.integers(-(2**63), 2**63 - 1, endpoint=True))
        if kind == 1:
            return int(rng.integers(-5, 2000, endpoint=True))
        return SPECIAL_INTS[rng.integers(len(SPECIAL_INTS))]
    if isinstance(default, float):
        return random_float(rng)
    if isinstance(default, str):
        if rng.integers(2):
            return WORDS[rng.integers(len(WORDS))]
        points = rng.integers(0x20, 0xD7FF, size=rng.integers(9))
        return ''.join(chr(c) for c in points)
    kind = rng.integers(3)
    if kind == 0:
        return [random_float(rng) for _ in range(rng.integers(15))]
    if kind == 1:
        return [random_float(rng)] * REPEATS[rng.integers(len(REPEATS))]
    return [float(v) for v in rng.uniform(0.0, 100.0, size=3)]


def random_change(rng: np.random.Generator) -> dict:
    """Draw one to four parameters, each with a value of its declared type."""
    names = rng.choice(NAMES, size=int(rng.integers(1, 5)), replace=False)
    return {str(n): random_value(str(n), rng) for n in names}


def validates(change: dict) -> bool:
    """Check one change as the node does; whether it reached the node's validation."""
    if not all(rclpy_passes(n, v) for n, v in change.items()):
        return False  # refused by rclpy before the node sees it
    values = dict(BASE, **change)
    result, refusal = check_change(values, set(change), CURRENT)
    if refusal is not None:
        reason, code, field = refusal
        assert reason and code, refusal
        assert named(reason, change), (change, refusal)
        assert 'array(' not in reason
        return True
    assert result.scenario is not None and result.planner is not None
    return True


@pytest.mark.slow
@pytest.mark.timeout(600)  # some 10 s of CPU, longer on a loaded machine
def test_validation_never_raises_and_names_the_field():
    rng = np.random.default_rng(2026)
    reached = sum(validates(random_change(rng)) for _ in range(10_000))
    assert reached >= 5000, reached  # not vacuous: most get past rclpy's ranges


@pytest.mark.slow
@pytest.mark.timeout(600)
@settings(
    max_examples=1000,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
@given(CHANGES)
def test_validation_of_hypothesis_changes_never_raises_and_names_the_field(change):
    validates(change)


# ---- plausible changes of the world, planned and judged independently --------------------
def world_change(rng: np.random.Generator) -> dict:
    """One to three world parameters of the complex forest, changed plausibly."""
    names = rng.choice(sorted(WORLD_NAMES), size=int(rng.integers(1, 4)), replace=False)
    change = {}
    for name in names:
        kind = PARAMETERS_BY_NAME[name].kind
        default = BASE[name]
        if name == 'frame_id':
            change[name] = str(rng.choice(['map', 'odom', 'world']))
        elif kind == 'text':  # the raster's settings: kept (a hill world here)
            change[name] = default
        elif kind == 'pair':
            change[name] = [float(v + rng.uniform(0.5, 5.0)) for v in default]
        elif kind == 'flag':
            change[name] = bool(rng.integers(2))
        elif name == 'uav.max_height_agl':  # no ceiling, or one above the forest
            change[name] = float(rng.choice([0.0, rng.uniform(160.0, 300.0)]))
        elif kind == 'number':
            change[name] = float(
                default * rng.uniform(0.3, 2.0) if default else rng.uniform(-5.0, 5.0)
            )
        elif kind == 'point':  # the box: grow or shrink a little
            change[name] = [
                float(v + rng.uniform(-5.0, 5.0) * (v > 0 or name == 'bounds.min'))
                for v in default
            ]
        else:  # a hill or threat array: move some entries
            a = np.array(default, dtype=float)
            i = rng.integers(a.size, size=max(1, a.size // 3))
            a[i] = a[i] * rng.uniform(0.7, 1.3, size=i.size)
            change[name] = a.tolist()
    if rng.random() < 0.3:  # the paper's threat model, at some radius
        change['threats.from_hills'] = True
        change['threats.hill_radius_scale'] = float(rng.uniform(0.3, 1.2))
    return change


@pytest.mark.slow
def test_accepted_world_changes_plan_only_independently_feasible_paths():
    rng = np.random.default_rng(18)
    counts = {'changes': 0, 'accepted': 0, 'planned': 0, 'feasible': 0, 'blocked': 0}
    seen = set()
    for _ in range(300):
        change = world_change(rng)
        seen |= set(change)
        counts['changes'] += 1
        values = dict(BASE, **change)
        result, refusal = check_change(values, set(change), CURRENT)
        if refusal is not None:
            assert named(refusal[0], change), (change, refusal)
            continue
        counts['accepted'] += 1
        args = result.plan_arguments()
        fast = args['settings'].replace(
            population=12, iterations=8, seed=int(rng.integers(1 << 30)), **PAPER_MODE
        )
        try:
            r = plan(result.scenario, settings=fast)
        except PlanInputError as exc:  # the world put the start or goal out of bounds
            assert exc.code in PLACEMENT_CODES, (change, exc)
            counts['blocked'] += 1
            continue
        counts['planned'] += 1
        if r.feasible:
            counts['feasible'] += 1
            verdict = World(values).check(r.path)
            assert verdict.ok, (change, verdict.problems[:3])
    assert seen == WORLD_NAMES, sorted(WORLD_NAMES - seen)
    # Not vacuous: most changes are accepted and planned, and many paths are judged.
    assert counts['planned'] >= 150 and counts['feasible'] >= 50, counts


# ---- over DDS -----------------------------------------------------------------------------
pytest.importorskip('rclpy')


@pytest.fixture(scope='module')
def fuzz_node(ros_domain):
    from grkoa_planner.ros.client import PlannerClient
    from grkoa_planner.ros.launching import NodeProcess

    with NodeProcess(['-r', '__ns:=/fuzz', '-p', 'planner.seed:=3']) as proc:
        c = PlannerClient(ros_domain, namespace='fuzz')
        try:
            assert c.wait_for_planner(), proc.log()
            yield proc, c
        finally:
            c.close()


def _same(a, b):
    if isinstance(a, (list, tuple, np.ndarray)) or isinstance(b, (list, tuple, np.ndarray)):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.mark.ros
@pytest.mark.timeout(600)
@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=list(HealthCheck),
)
@given(change=CHANGES)
def test_dds_every_change_is_answered_and_a_refusal_changes_nothing(fuzz_node, change):
    from rclpy.parameter import Parameter

    proc, c = fuzz_node
    names = list(change)
    before = c.get_parameters(*names)
    params = [
        Parameter(n, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v])
        if isinstance(v, list)
        else Parameter(n, value=v)
        for n, v in change.items()
    ]
    result = c.set_parameters(*params, atomic=True)  # TimeoutError if never answered
    assert proc.proc.poll() is None, proc.log()
    if result.successful:  # put the node back as it was
        back = c.set_parameters(
            *[Parameter(n, p.type_, v) for n, p, v in zip(names, params, before)], atomic=True
        )
        assert back.successful, back.reason
    else:
        after = c.get_parameters(*names)
        assert all(_same(a, b) for a, b in zip(after, before)), (change, result.reason)
