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
goes through five steps, all of them here, with one pending-change object (``Change``):

1. ``prepare`` (awaited by the parameter services, on the executor): the request is read,
   and validated together with every other parameter on the set-up thread, which also sets
   up a new world (loads its raster, computes its terrain curvature bound), so the
   executor keeps serving meanwhile;
2. ``pre_set`` (rclpy's pre-set callback): empty arrays are normalised, and a change that
   takes its box from the raster (below) gets ``bounds.min`` and ``bounds.max`` added, at
   the raster's box, so that the parameters hold the box in force;
3. rclpy's own checks (types, descriptor ranges, read-only) in ``set_parameters_atomically``;
4. ``on_set`` (rclpy's on-set callback): the prepared result is the verdict when it is for
   this very change against the settings still current; otherwise (a change the node makes
   itself, or the request changed on the way) the change is validated here, once;
5. ``post_set`` (rclpy's post-set callback): the validated Settings are applied, through
   ``apply(settings, names)``.

Validation runs once per request. Nothing here publishes: refusals go to ``report``.

**The box of a raster.** A change that makes or changes a raster world (it names
``terrain.source`` or any ``terrain.grid.*``, and the terrain is then ``grid``) without
naming ``bounds.min`` or ``bounds.max`` takes the box from the raster, as the node does at
start-up: its extent in x and y, from its lowest ground to its highest ground plus the
ceiling (``Scenario``'s default). A change that names a box keeps it, and the box must lie
inside the raster (refused otherwise, naming the field and its value). A change made in
this process (``node.set_parameters``) follows the same rule, validated on the caller's
thread in ``pre_set``.

While the node is unconfigured (``settings`` is None: no world is loaded) a change is
taken as it comes, with rclpy's own checks only: the node reads and validates every
parameter together when it is configured, as a Nav2 server reads its parameters in
``on_configure``.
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
from ..errors import (
    code_of,
    field_of,
    INTERNAL_ERROR,
    INVALID_PARAMETER,
    PlanInputError,
    RESOURCE_LIMIT,
)
from ..world.scenario import PARAMETERS, WORLD_NAMES

Refusal = Tuple[str, str, str]  # (reason, code, field)
BOX = ('bounds.min', 'bounds.max')
# The parameters that make a raster: a change of any of them is a new raster.
RASTER_NAMES = frozenset(
    p.name for p in PARAMETERS if p.name == 'terrain.source' or p.name.startswith('terrain.grid.')
)


def takes_raster_box(values: dict, names: Iterable[str]) -> bool:
    """Whether a change of ``names`` to ``values`` takes its box from the raster."""
    names = set(names)
    return (
        values.get('terrain.source') == 'grid'
        and bool(names & RASTER_NAMES)
        and not names & set(BOX)
    )


@dataclass(eq=False)
class Change:
    """One parameter change on its way: what it sets, and the verdict once validated."""

    names: frozenset  # the parameter names it sets
    values: dict  # every planner parameter's value after it
    base: Optional[Settings]  # the settings it is validated against (None: none yet)
    settings: Optional[Settings] = None  # the result, when accepted
    refusal: Optional[Refusal] = None  # why not, when refused
    validated: bool = False
    box: Optional[Tuple[list, list]] = None  # the raster's box it took (then in names)

    def same_as(self, other: 'Change') -> bool:
        """Whether ``other`` is this change, against the same settings."""
        return (
            self.validated
            and self.names == other.names
            and self.base is other.base
            and _same_values(self.values, other.values)
        )

    def asked_as(self, other: 'Change') -> bool:
        """Whether ``other`` is this change as it was asked, before it took its box."""
        if self.box is None:
            return self.same_as(other)
        skip = set(BOX)
        return (
            self.validated
            and self.names - skip == other.names
            and self.base is other.base
            and _same_values(
                {k: v for k, v in self.values.items() if k not in skip},
                {k: v for k, v in other.values.items() if k not in skip},
            )
        )

    def validate(self, base_dirs: Sequence[str] = ()) -> 'Change':
        """
        Validate this change (``check_change``); take the raster's box when it should.

        The box taken joins the change: ``names`` and ``values`` then hold it, as they will
        once ``pre_set`` has added it to the request.
        """
        self.settings, self.refusal = check_change(self.values, self.names, self.base, base_dirs)
        self.validated = True
        self.take_box()
        return self

    def take_box(self) -> None:
        """Make the box in force part of the change, if it was taken from the raster."""
        if (
            self.settings is None
            or self.box is not None
            or not takes_raster_box(self.values, self.names)
        ):
            return
        sc = self.settings.scenario
        self.box = ([float(v) for v in sc.bounds_min], [float(v) for v in sc.bounds_max])
        self.values = dict(self.values, **dict(zip(BOX, self.box)))
        self.names = self.names | frozenset(BOX)


def validate_change(
    values: dict, names: Iterable[str], current: Settings, base_dirs: Sequence[str] = ()
) -> Settings:
    """
    Validate the parameter set ``values`` after a change of ``names``; return its Settings.

    ``current`` is the node's settings before the change. A change that takes its box
    from the raster (``takes_raster_box``) is validated without ``bounds.*``, so the
    Scenario fills them in from the raster, as at start-up. The budget is checked first (no
    allocation), and the world's set-up is reused when the change leaves the ground alone.
    A change of the world is never refused for where the start or the goal lies (the world
    is a fact: the node reports a start it puts inside a threat, and refuses goals from
    it); a change of only the default ``start`` or ``goal`` must name a valid point.
    Raises ValueError (PlanInputError with a code).
    """
    names = set(names)
    if takes_raster_box(values, names):
        values = {k: v for k, v in values.items() if k not in BOX}  # the raster's box
    requests.check_budget(values)
    world_change = bool(names & WORLD_NAMES)
    scenario = None
    if not world_change and not (names & SCENARIO_NAMES):
        scenario = current.scenario  # nothing of the world to set up again
    elif not world_change:
        # Only fields that are not the world (start, goal, the UAV's dynamics): the ground
        # and the threats, and their set-up, stay as they are.
        scenario = current.scenario.replace(
            **{p.field: values[p.name] for p in PARAMETERS if not p.world and p.name in values}
        )
    settings = settings_from_parameters(values, scenario=scenario, base_dirs=base_dirs)
    settings.scenario.adopt_setup(current.scenario)
    if not world_change:
        for name in sorted(names & {'start', 'goal'}):
            requests.check_point(name, values[name], settings.scenario)
    return settings


def check_change(
    values: dict, names: Iterable[str], current: Settings, base_dirs: Sequence[str] = ()
):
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
        return None, (
            f'the change could not be checked: {type(exc).__name__}: {exc}',
            INTERNAL_ERROR,
            '',
        )


class ParameterHandler:
    """
    The node's parameter transaction (see the module text).

    ``node``: the rclpy node whose parameters these are; ``names``: the declared planner and
    scenario parameters; ``settings``: the validated settings (None while the node is
    unconfigured; the node sets them when it configures, and None at cleanup); ``apply``:
    called on the executor with the new Settings and the names that changed; ``wake``:
    called from the set-up thread when a prepared change is ready (the node triggers a
    guard condition, so the awaiting service coroutine resumes); ``lock``: held while the
    settings are swapped and ``apply`` runs, so that a plan's "check against the current
    world, then publish" is one step against a change.
    """

    def __init__(
        self,
        node,
        names: Iterable[str],
        settings: Optional[Settings],
        apply: Callable[[Settings, frozenset], None],
        normalise: Callable[[List[Parameter]], List[Parameter]],
        wake: Callable[[], None],
        lock,
        base_dirs: Sequence[str] = (),
    ):
        self._node = node
        self._base_dirs = tuple(base_dirs)  # where a relative raster file is looked for
        self._lock = lock  # held while the settings swap and apply runs
        self.names = tuple(names)
        self._known = frozenset(self.names)
        self.settings = settings  # the applied snapshot; one reference swap
        self._apply = apply
        self._normalise = normalise
        self._wake = wake
        self._pending: Optional[Change] = None  # the change being applied
        self.last_refusal: Optional[Refusal] = None
        self.quiet = False  # the node's own sets while configuring: no log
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
                continue  # use_sim_time, require_scenario ...
            if p.type_ == Parameter.Type.NOT_SET:
                raise PlanInputError(
                    f'{p.name} cannot be deleted: every parameter of this node always has a value',
                    field=p.name,
                    code=INVALID_PARAMETER,
                )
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
        if change is None or change.base is None:
            return ''  # unconfigured: checked at configure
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
            settings, refusal = check_change(
                change.values, change.names, change.base, self._base_dirs
            )
            if settings is not None and change.names & WORLD_NAMES:
                try:
                    settings.scenario.curvature_bound  # cached on the scenario
                    settings.scenario.terrain.prepare()  # a raster's tables, cached on it
                except MemoryError:
                    settings, refusal = (
                        None,
                        (
                            'the terrain needs more memory than there is',
                            RESOURCE_LIMIT,
                            'terrain.hills.x',
                        ),
                    )
                except Exception as exc:  # noqa: BLE001 - a world that cannot be checked
                    settings, refusal = (
                        None,
                        (
                            f'the terrain cannot be set up: {type(exc).__name__}: {exc}',
                            INTERNAL_ERROR,
                            'terrain.hills.x',
                        ),
                    )
            change.settings, change.refusal, change.validated = settings, refusal, True
            change.take_box()
        finally:
            done.set_result(True)
            self._wake()

    # ---- 2. rclpy's pre-set callback ----------------------------------------------------
    def pre_set(self, parameters: List[Parameter]) -> List[Parameter]:
        """
        Normalise a request; add the raster's box to one that takes it (see the module text).

        The box is the prepared change's; a change that was not prepared (one made in this
        process) is validated here, once, and ``on_set`` then uses that verdict.
        """
        parameters = self._normalise(list(parameters))
        try:
            change = self._change(parameters)
        except Exception:  # noqa: BLE001 - on_set refuses it, with the reason
            return parameters
        if (
            change is None
            or change.base is None
            or not takes_raster_box(change.values, change.names)
        ):
            return parameters  # unconfigured: the box at configure
        prepared = self._pending
        if prepared is None or not prepared.asked_as(change):
            prepared = self._pending = change.validate(self._base_dirs)
        if prepared.box is None:
            return parameters  # refused: on_set says why
        return parameters + [
            Parameter(name, Parameter.Type.DOUBLE_ARRAY, value)
            for name, value in zip(BOX, prepared.box)
        ]

    # ---- 4. rclpy's on-set callback -----------------------------------------------------
    def on_set(self, parameters) -> SetParametersResult:
        """Validate the whole set as it would be after the change; refuse with a reason."""
        prepared, self._pending = self._pending, None
        try:
            change = self._change(parameters)
        except PlanInputError as exc:
            return self._refuse((str(exc), exc.code, exc.field))
        except Exception as exc:  # noqa: BLE001 - a callback must never raise
            return self._refuse((f'the change could not be read: {exc}', INTERNAL_ERROR, ''))
        if change is None or change.base is None:
            return SetParametersResult(successful=True)  # unconfigured: see the module
        if prepared is not None and prepared.same_as(change):
            change = prepared  # validated (and set up off the executor)
        else:
            change.validate(self._base_dirs)
            if (
                change.settings is not None
                and prepared is not None
                and prepared.settings is not None
            ):
                change.settings.scenario.adopt_setup(prepared.settings.scenario)
        if change.refusal is not None:
            return self._refuse(change.refusal)
        self._pending = change
        return SetParametersResult(successful=True)

    def _refuse(self, refusal: Refusal) -> SetParametersResult:
        self.last_refusal = refusal
        return SetParametersResult(successful=False, reason=refusal[0])

    # ---- 5. rclpy's post-set callback ---------------------------------------------------
    def post_set(self, parameters) -> None:
        """Apply the change that ``on_set`` accepted."""
        names = frozenset(p.name for p in parameters)
        change, self._pending = self._pending, None
        if not names & self._known:
            return
        if self.settings is None:
            if self.quiet:
                return
            self._node.get_logger().info(
                f'parameters set ({", ".join(sorted(names))}); the node is unconfigured: '
                'they are checked when it is configured'
            )
            return
        if change is None or change.settings is None or change.names != names:
            # Not through on_set (cannot happen with rclpy's callbacks): validate once.
            change = Change(names, self.values(), self.settings).validate(self._base_dirs)
            if change.settings is None:
                self._node.get_logger().error(
                    f'parameters set ({", ".join(sorted(names))}) but not applied: '
                    f'{change.refusal[0]}'
                )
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
