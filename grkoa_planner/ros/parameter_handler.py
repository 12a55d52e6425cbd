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
One owner of a parameter change, from the request to the applied Settings.

As Nav2's planner server has a parameter handler, the node asks this one for nothing but
the current values; it is told, through ``apply``, when a change has been applied. A change
goes through four steps, all of them here, with one pending-change object (``Change``):

1. ``prepare`` (awaited by the parameter services, on the executor): the request is read,
   and validated together with every other parameter on the set-up thread, which also sets
   up a new world (its terrain curvature bound), so the executor keeps serving meanwhile;
2. rclpy's own checks (types, descriptor ranges, read-only) in ``set_parameters_atomically``;
3. ``on_set`` (rclpy's on-set callback): the prepared result is the verdict when it is for
   this very change against the settings still current; otherwise (a change the node makes
   itself, or the request changed on the way) the change is validated here, once;
4. ``post_set`` (rclpy's post-set callback): the validated Settings are applied, through
   ``apply(settings, names)``.

Validation runs once per request. Nothing here publishes: refusals go to ``report``.
"""

import array
from dataclasses import dataclass
from typing import Any, Callable, Iterable, List, Optional, Sequence, Tuple

from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter
from rclpy.task import Future

from . import requests
from .parameters import SCENARIO_NAMES, Settings, settings_from_parameters
from .worker import QueueWorker
from ..errors import code_of, field_of, INTERNAL_ERROR, INVALID_PARAMETER, PlanInputError, \
                     RESOURCE_LIMIT
from ..world.scenario import PARAMETERS, WORLD_NAMES

Refusal = Tuple[str, str, str]     # (reason, code, field)


@dataclass(eq=False)
class Change:
    """One parameter change on its way: what it sets, and the verdict once validated."""

    names: frozenset               # the parameter names it sets
    values: dict                   # every planner parameter's value after it
    base: Settings                 # the settings it is validated against
    settings: Optional[Settings] = None   # the result, when accepted
    refusal: Optional[Refusal] = None     # why not, when refused
    validated: bool = False

    def same_as(self, other: 'Change') -> bool:
        """Whether ``other`` is this change, against the same settings."""
        return (self.validated and self.names == other.names and self.base is other.base
                and _same_values(self.values, other.values))


def validate_change(values: dict, names: Iterable[str], current: Settings,
                    base_dirs: Sequence[str] = ()) -> Settings:
    """
    Validate the parameter set ``values`` after a change of ``names``; return its Settings.

    ``current`` is the node's settings before the change. The budget is checked first (no
    allocation), and the world's set-up is reused when the change leaves the ground alone.
    A change of the world is never refused for where the start or the goal lies (the world
    is a fact: the node reports a start it puts inside a threat, and refuses goals from
    it); a change of only the default ``start`` or ``goal`` must name a valid point.
    Raises ValueError (PlanInputError with a code).
    """
    names = set(names)
    requests.check_budget(values)
    world_change = bool(names & WORLD_NAMES)
    scenario = None
    if not world_change and not (names & SCENARIO_NAMES):
        scenario = current.scenario               # nothing of the world to set up again
    elif not world_change:
        # Only fields that are not the world (start, goal, the UAV's dynamics): the ground
        # and the threats, and their set-up, stay as they are.
        scenario = current.scenario.replace(**{p.field: values[p.name] for p in PARAMETERS
                                               if not p.world and p.name in values})
    settings = settings_from_parameters(values, scenario=scenario, base_dirs=base_dirs)
    settings.scenario.adopt_setup(current.scenario)
    if not world_change:
        for name in sorted(names & {'start', 'goal'}):
            requests.check_point(name, values[name], settings.scenario)
    return settings


def check_change(values: dict, names: Iterable[str], current: Settings,
                 base_dirs: Sequence[str] = ()):
    """
    Run ``validate_change`` and never raise: return (Settings, None) or (None, refusal).

    A refusal is (reason, code, field). Whatever goes wrong (a bad value, a MemoryError,
    a bug) is a refusal, so a parameter callback cannot raise.
    """
    try:
        return validate_change(values, names, current, base_dirs), None
    except PlanInputError as exc:
        return None, (str(exc), exc.code, exc.field)
    except MemoryError:
        return None, ('the change needs more memory than there is', RESOURCE_LIMIT, '')
    except ValueError as exc:
        return None, (str(exc), code_of(exc), field_of(exc) or '')
    except Exception as exc:  # noqa: BLE001 - a callback must never raise
        return None, (f'the change could not be checked: {type(exc).__name__}: {exc}',
                      INTERNAL_ERROR, '')


class ParameterHandler:
    """
    The node's parameter transaction (see the module text).

    ``node``: the rclpy node whose parameters these are; ``names``: the declared planner and
    scenario parameters; ``settings``: the validated settings at start-up; ``apply``:
    called on the executor with the new Settings and the names that changed; ``wake``:
    called from the set-up thread when a prepared change is ready (the node triggers a
    guard condition, so the awaiting service coroutine resumes); ``lock``: held while the
    settings are swapped and ``apply`` runs, so that a plan's "check against the current
    world, then publish" is one step against a change.
    """

    def __init__(self, node, names: Iterable[str], settings: Settings,
                 apply: Callable[[Settings, frozenset], None],
                 normalise: Callable[[List[Parameter]], List[Parameter]],
                 wake: Callable[[], None], lock, base_dirs: Sequence[str] = ()):
        self._node = node
        self._base_dirs = tuple(base_dirs)   # where a relative raster file is looked for
        self._lock = lock                 # held while the settings swap and apply runs
        self.names = tuple(names)
        self._known = frozenset(self.names)
        self.settings = settings          # the applied snapshot; one reference swap
        self._apply = apply
        self._normalise = normalise
        self._wake = wake
        self._pending: Optional[Change] = None      # the change being applied
        self.last_refusal: Optional[Refusal] = None
        self._setup = QueueWorker(self._set_up, 4, name='grkoa_planner_setup')

    # ---- values -------------------------------------------------------------------------
    def values(self) -> dict:
        """Map each declared parameter to its value; unset ones (no threats) left out."""
        return read_values(self._node, self.names)

    def _change(self, parameters) -> Optional[Change]:
        """Read a request as a Change (None if it sets none of our parameters)."""
        values = self.values()
        names = set()
        for p in parameters:
            names.add(p.name)
            if p.name not in self._known:
                continue                           # use_sim_time, require_scenario ...
            if p.type_ == Parameter.Type.NOT_SET:
                raise PlanInputError(f'{p.name} cannot be deleted: every parameter of this '
                                     'node always has a value', field=p.name,
                                     code=INVALID_PARAMETER)
            values[p.name] = _plain(p.value)
        if not names & self._known:
            return None
        return Change(frozenset(names), values, self.settings)

    # ---- 1. prepared off the executor ---------------------------------------------------
    async def prepare(self, parameters) -> str:
        """
        Validate a set request, and set up its world, on the set-up thread; await it.

        Run by the parameter services before they apply the request. Return a refusal
        reason, or '' to go on (a refusal is then made by ``on_set``, with its code).
        """
        try:
            change = self._change(self._normalise(list(parameters)))
        except Exception:  # noqa: BLE001 - on_set refuses it, with the reason
            return ''
        if change is None:
            return ''
        done = Future()
        if not self._setup.submit((change, done)):
            return 'the node is shutting down' if self._setup.stopping else ''
        await done
        if not change.validated:
            return 'the node is shutting down' if self._setup.stopping else ''
        self._pending = change
        return ''

    def _set_up(self, job) -> None:
        """On the set-up thread: validate a change and compute its world's costly set-up."""
        change, done = job
        try:
            settings, refusal = check_change(change.values, change.names, change.base,
                                             self._base_dirs)
            if settings is not None and change.names & WORLD_NAMES:
                try:
                    settings.scenario.curvature_bound      # cached on the scenario
                except MemoryError:
                    settings, refusal = None, ('the terrain needs more memory than there is',
                                               RESOURCE_LIMIT, 'terrain.hills.x')
                except Exception as exc:  # noqa: BLE001 - a world that cannot be checked
                    settings, refusal = None, (
                        f'the terrain cannot be set up: {type(exc).__name__}: {exc}',
                        INTERNAL_ERROR, 'terrain.hills.x')
            change.settings, change.refusal, change.validated = settings, refusal, True
        finally:
            done.set_result(True)
            self._wake()

    # ---- 3. rclpy's on-set callback -----------------------------------------------------
    def on_set(self, parameters) -> SetParametersResult:
        """Validate the whole set as it would be after the change; refuse with a reason."""
        prepared, self._pending = self._pending, None
        try:
            change = self._change(parameters)
        except PlanInputError as exc:
            return self._refuse((str(exc), exc.code, exc.field))
        except Exception as exc:  # noqa: BLE001 - a callback must never raise
            return self._refuse((f'the change could not be read: {exc}', INTERNAL_ERROR, ''))
        if change is None:
            return SetParametersResult(successful=True)
        if prepared is not None and prepared.same_as(change):
            change = prepared                      # validated and set up off the executor
        else:
            change.settings, change.refusal = check_change(change.values, change.names,
                                                           change.base, self._base_dirs)
            change.validated = True
            if change.settings is not None and prepared is not None \
                    and prepared.settings is not None:
                change.settings.scenario.adopt_setup(prepared.settings.scenario)
        if change.refusal is not None:
            return self._refuse(change.refusal)
        self._pending = change
        return SetParametersResult(successful=True)

    def _refuse(self, refusal: Refusal) -> SetParametersResult:
        self.last_refusal = refusal
        return SetParametersResult(successful=False, reason=refusal[0])

    # ---- 4. rclpy's post-set callback ---------------------------------------------------
    def post_set(self, parameters) -> None:
        """Apply the change that ``on_set`` accepted."""
        names = frozenset(p.name for p in parameters)
        change, self._pending = self._pending, None
        if not names & self._known:
            return
        if change is None or change.settings is None or change.names != names:
            # Not through on_set (cannot happen with rclpy's callbacks): validate once.
            change = Change(names, self.values(), self.settings)
            change.settings, change.refusal = check_change(change.values, names,
                                                           self.settings, self._base_dirs)
            if change.settings is None:
                self._node.get_logger().error(
                    f'parameters set ({", ".join(sorted(names))}) but not applied: '
                    f'{change.refusal[0]}')
                return
        with self._lock:
            self.settings = change.settings
            self._apply(change.settings, names)

    # ---- lifetime -----------------------------------------------------------------------
    def request_stop(self) -> list:
        return self._setup.request_stop()

    def join(self, timeout: float) -> None:
        self._setup.join(timeout)

    def is_alive(self) -> bool:
        return self._setup.is_alive()

    def abandon(self, jobs) -> None:
        """Release the set requests left waiting at shutdown (refused: shutting down)."""
        for _, done in jobs:
            if not done.done():
                done.set_result(False)


def read_value(node, name: str) -> Any:
    """Return the value of parameter ``name`` of ``node`` (None while unset)."""
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


def read_values(node, names: Iterable[str]) -> dict:
    """Map each of ``names`` to its value as a plain list or scalar; unset ones left out."""
    values = {n: _plain(read_value(node, n)) for n in names}
    return {n: v for n, v in values.items() if v is not None}


def _same_values(a: dict, b: dict) -> bool:
    """Whether two parameter sets hold the same values (NaN differs: validated again)."""
    try:
        return a.keys() == b.keys() and all(bool(a[k] == b[k]) for k in a)
    except Exception:  # noqa: BLE001 - not comparable: validate again
        return False


def _plain(value: Any) -> Any:
    """Turn rclpy's array values (array.array) into lists: messages show [1.0, 2.0]."""
    return list(value) if isinstance(value, array.array) else value
