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
Typed errors with codes, as Nav2's planner server pairs an ``error_code`` with its message.

Every refusal of the core (the Scenario, ``plan()``, the settings) raises a
``PlanInputError``: a ``ValueError`` whose message names the field and the value, with
``.field`` (the parameter or argument, e.g. ``'goal'``, ``'planner.population'``) and
``.code`` (one of the constants below). The node puts the code on ``~/status`` beside the
sentence; tests and the stress suite compare codes, not substrings.
"""

from typing import Optional

# Requests (poses).
BAD_FRAME = 'BAD_FRAME'  # header.frame_id is not the planning frame
NOT_FINITE = 'NOT_FINITE'  # a NaN or infinite number
START_OUTSIDE_BOUNDS = 'START_OUTSIDE_BOUNDS'
GOAL_OUTSIDE_BOUNDS = 'GOAL_OUTSIDE_BOUNDS'
START_BELOW_TERRAIN = 'START_BELOW_TERRAIN'
GOAL_BELOW_TERRAIN = 'GOAL_BELOW_TERRAIN'
START_IN_THREAT = 'START_IN_THREAT'
GOAL_IN_THREAT = 'GOAL_IN_THREAT'
GOAL_EQUALS_START = 'GOAL_EQUALS_START'
SHUTTING_DOWN = 'SHUTTING_DOWN'  # the node is stopping
BUSY = 'BUSY'  # too many requests waiting
BAD_ORIENTATION = 'BAD_ORIENTATION'  # a zero-norm quaternion
START_STALE = 'START_STALE'  # the live start (~/odom) is too old
NOT_ACTIVE = 'NOT_ACTIVE'  # the lifecycle state is not active
# Outcomes.
NO_FEASIBLE_PATH = 'NO_FEASIBLE_PATH'
WORLD_CHANGED = 'WORLD_CHANGED'  # a path no longer feasible in the new world
# Outcomes of a goal of the ~/plan_path action (its result's error_code; not on ~/status).
PREEMPTED = 'PREEMPTED'  # a newer goal stopped it
CANCELED = 'CANCELED'  # its sender cancelled it
# Configuration.
INVALID_PARAMETER = 'INVALID_PARAMETER'  # a value of the wrong type or out of range
UNKNOWN_PARAMETER = 'UNKNOWN_PARAMETER'  # a key that matches no declared parameter
INCONSISTENT_PARAMETERS = 'INCONSISTENT_PARAMETERS'  # e.g. hill arrays of unequal length
MISSING_PARAMETER = 'MISSING_PARAMETER'
RESOURCE_LIMIT = 'RESOURCE_LIMIT'  # a size that cannot be planned in the budget
BAD_CONFIG_FILE = 'BAD_CONFIG_FILE'  # unreadable, not YAML, not a mapping
INTERNAL_ERROR = 'INTERNAL_ERROR'

# Point codes by point name: what a bad start or goal is refused with.
_POINT_CODES = {
    ('start', 'bounds'): START_OUTSIDE_BOUNDS,
    ('goal', 'bounds'): GOAL_OUTSIDE_BOUNDS,
    ('start', 'terrain'): START_BELOW_TERRAIN,
    ('goal', 'terrain'): GOAL_BELOW_TERRAIN,
    ('start', 'threat'): START_IN_THREAT,
    ('goal', 'threat'): GOAL_IN_THREAT,
}
# Every code of a start or goal refused for where it lies.
PLACEMENT_CODES = frozenset(_POINT_CODES.values())


class PlanInputError(ValueError):
    """A refused input: ``str(e)`` is the sentence, ``e.field`` and ``e.code`` the rest."""

    def __init__(self, message: str, field: str = '', code: str = INVALID_PARAMETER):
        super().__init__(message)
        self.field = field
        self.code = code

    def with_prefix(self, prefix: str) -> 'PlanInputError':
        """Return the same error with ``prefix: `` before its message (e.g. a file name)."""
        return PlanInputError(f'{prefix}: {self}', self.field, self.code)


def point_code(name: str, problem: str) -> str:
    """
    Code for a refused point: ``name`` is a start or goal name, ``problem`` a kind.

    ``name`` may be qualified (``'get_plan.goal'``, ``'start_pose'``): a name that contains
    ``goal`` is a goal, any other a start. ``problem`` is ``'bounds'``, ``'terrain'``,
    ``'threat'`` or ``'finite'``.
    """
    if problem == 'finite':
        return NOT_FINITE
    role = 'goal' if 'goal' in name else 'start'
    return _POINT_CODES.get((role, problem), INVALID_PARAMETER)


def code_of(exc: BaseException, default: str = INVALID_PARAMETER) -> str:
    """Return the code of ``exc`` if it carries one, else ``default``."""
    return getattr(exc, 'code', None) or default


def field_of(exc: BaseException) -> Optional[str]:
    """Return the field of ``exc`` if it carries one."""
    return getattr(exc, 'field', None) or None
