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
The node's parameter services: every request is one transaction, and no parameter is unset.

Why the node serves its parameter services itself (``start_parameter_services=False``):

- ``ros2 param load NODE FILE`` (rclpy's ``AsyncParameterClient.load_parameter_file``) sends
  ONE ``SetParameters`` request holding the whole file, and rclpy's own service then sets
  the parameters one at a time. A forest file changes the length of every
  ``terrain.hills.*`` array, so each of them alone is refused (unequal lengths) while the
  frame, bounds, UAV and planner settings apply: the node is left with a mix of two
  scenarios. Here a ``SetParameters`` request is applied as one atomic set: either every
  parameter in it applies, or none does and the node keeps its old scenario. The answer
  still carries one result per parameter (what ``ros2 param load`` prints and counts); on a
  refusal each one says that the whole request was refused, and why.
- A request that holds a complete terrain (all five ``terrain.hills.*`` arrays) replaces the
  world: every scenario parameter it leaves out goes back to the value it has when the node
  is started with that file, and threats left out mean *no threats*. So after
  ``ros2 param load NODE FILE`` the node runs exactly the scenario that
  ``--params-file FILE`` gives at start-up, and loading a forest without threats removes
  the threats. Planner settings left out of the file keep their current values.
- ROS cannot type an empty list: ``threats.x: []`` reaches the node as an unset value from
  a ``--params-file`` or ``-p``, and as an empty *bool* array from ``ros2 param load`` or
  ``ros2 param set``. Every array parameter takes any empty list, whatever its type, as an
  empty double array, and the node holds ``[]`` for an empty one rather than leaving it
  unset: an unset parameter makes rclpy answer *no values at all* to a GetParameters request
  that names it, which made ``ros2 param dump`` print an empty file.

- A set request is validated, and a new world set up (its terrain curvature bound), off the
  executor thread: the set callbacks are coroutines that hand the work to ``prepare`` (the
  node runs it on a thread of its own) and await it, so goals, queries and the other
  parameter services are served meanwhile. The change is then applied on the executor, in
  one step, with the prepared result. The two set services share a mutually exclusive
  callback group, which holds a request's coroutine until it is done: set requests are
  applied one at a time, in the order they came.

The list, describe and types services are rclpy's own. Get is rclpy's too, except that a
declared parameter without a value is answered as unset instead of emptying the whole
answer (a safety net: this node gives every parameter a value).
"""

from typing import Awaitable, Callable, Dict, Iterable, List, Mapping, Optional, Sequence
import weakref

from rcl_interfaces.msg import ParameterValue, SetParametersResult
from rcl_interfaces.srv import (
    DescribeParameters,
    GetParameters,
    GetParameterTypes,
    ListParameters,
    SetParameters,
    SetParametersAtomically,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterNotDeclaredException, ParameterUninitializedException
from rclpy.parameter import Parameter
from rclpy.parameter_service import ParameterService
from rclpy.qos import qos_profile_parameters

from ..settings import with_suggestion

# Parameter types rclpy and rcl give an empty YAML list, depending on the tool.
_EMPTY_TYPES = frozenset(
    {
        Parameter.Type.NOT_SET,
        Parameter.Type.BYTE_ARRAY,
        Parameter.Type.BOOL_ARRAY,
        Parameter.Type.INTEGER_ARRAY,
        Parameter.Type.DOUBLE_ARRAY,
        Parameter.Type.STRING_ARRAY,
    }
)
REFUSED_WHOLE = 'refused with the whole request (nothing was changed): '


def is_empty(parameter: Parameter) -> bool:
    """Whether ``parameter`` is an empty list (of any type) or unset."""
    if parameter.type_ not in _EMPTY_TYPES:
        return False
    return parameter.value is None or len(parameter.value) == 0


def normalise_empty_arrays(array_names: Iterable[str]) -> Callable:
    """
    Return a pre-set callback that turns an empty list of any type into ``[]`` (doubles).

    Only for the parameters named in ``array_names`` (the double arrays whose empty value
    means "none", such as the threats); every other parameter passes unchanged.
    """
    names = frozenset(array_names)

    def callback(parameters: List[Parameter]) -> List[Parameter]:
        return [
            Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [])
            if p.name in names and is_empty(p)
            else p
            for p in parameters
        ]

    return callback


def startup_arrays(
    given: Mapping[str, bool],
    hills: Sequence[str],
    threats: Sequence[str],
    defaults: Mapping[str, list],
) -> Dict[str, list]:
    """
    Return the values for the terrain and threat arrays a parameters file left out.

    ``given`` maps each array name to whether the start-up overrides name it (an empty
    list counts as given). Hill arrays left out take the default forest's; threat arrays
    left out mean no threats when any terrain or threat array is given, and the default
    forest's threats when none is.
    """
    any_given = any(given.get(n, False) for n in (*hills, *threats))
    out = {n: list(defaults[n]) for n in hills if not given.get(n, False)}
    for n in threats:
        if not given.get(n, False):
            out[n] = list(defaults[n]) if not any_given else []
    return out


TERRAIN_SOURCE = 'terrain.source'
# Left out of a request that switches to a grid: the box (from the raster), the file (kept).
GRID_KEPT = ('bounds.min', 'bounds.max', 'terrain.grid.file')


def expand_world_request(
    parameters: Sequence[Parameter],
    hills: Sequence[str],
    threats: Sequence[str],
    scenario_names: Iterable[str],
    defaults: Mapping[str, object],
) -> List[Parameter]:
    """
    Complete a request that replaces the world; return any other request unchanged.

    A request that holds every hill array, or names the kind of terrain
    (``terrain.source``), is a new world: each scenario parameter it leaves out is added at
    its start-up value (``defaults``; threats: none; hills: none under a grid). Under a
    grid, two are not added: ``bounds.*``, so that the box comes from the raster as at
    start-up (ros/parameter_handler.py), and ``terrain.grid.file``, which keeps its current
    value (a grid has no start-up value without one), so that ``ros2 param set ...
    terrain.grid.file`` then ``ros2 param set ... terrain.source grid`` switches. Later
    duplicates of a name win, as they would in a parameters file.
    """
    by_name = {p.name: p for p in parameters}  # the last of each name wins
    source = by_name.get(TERRAIN_SOURCE)
    if not (all(n in by_name for n in hills) or source is not None):
        return list(by_name.values())
    grid = source is not None and source.value == 'grid'
    none = set(threats) | (set(hills) if grid else set())
    out = dict(by_name)
    kept = GRID_KEPT if grid else ()
    for name in sorted(scenario_names):
        if name in out or name in kept:
            continue
        value = [] if name in none else defaults.get(name)
        if value is None:
            continue
        type_ = Parameter.Type.DOUBLE_ARRAY if isinstance(value, (list, tuple)) else None
        out[name] = Parameter(name, type_, list(value) if type_ else value)
    return list(out.values())


def undeclared(node, parameters: Sequence[Parameter]) -> str:
    """Say which of ``parameters`` the node does not declare, with near misses; or ''."""
    names = sorted({p.name for p in parameters if not node.has_parameter(p.name)})
    if not names:
        return ''
    declared = list(node.list_parameters([], 0).names)  # depth 0: every name
    parts = [with_suggestion(name, declared) for name in names]
    return 'not parameters of this node: ' + ', '.join(parts)


def _unchanged_read_only(node, parameter: Parameter) -> bool:
    if not node.has_parameter(parameter.name):
        return False
    if not node.describe_parameter(parameter.name).read_only:
        return False
    current = node.get_parameter(parameter.name)
    return current.type_ == parameter.type_ and current.value == parameter.value


class TransactionalParameterService(ParameterService):
    """
    rclpy's parameter services, except that each set request is applied as one transaction.

    ``expand(parameters) -> parameters`` completes a request before it is applied (see
    ``expand_world_request``). ``prepare(parameters)``, if given, is awaited before the
    change is applied: the node validates the request and sets up its world there, off the
    executor; it returns a refusal reason, or '' to go on. The node's
    ``set_parameters_atomically`` then does the checks (descriptor types and ranges, then
    the node's whole-set validation, with what ``prepare`` found) and the change.
    """

    def __init__(
        self,
        node,
        expand: Callable[[List[Parameter]], List[Parameter]],
        on_refused: Optional[Callable[[str, str], None]] = None,
        prepare: Optional[Callable[[List[Parameter]], Awaitable[str]]] = None,
    ):
        # rclpy's ParameterService.__init__ creates all six services in the node's default
        # callback group; here the set services get a group of their own.
        self._node_weak_ref = weakref.ref(node)
        self._expand = expand
        self._on_refused = on_refused  # (names, reason) of a request refused here
        self._prepare = prepare
        sets = MutuallyExclusiveCallbackGroup()
        for srv_type, name, callback, group in (
            (DescribeParameters, 'describe_parameters', self._describe_parameters_callback, None),
            (GetParameters, 'get_parameters', self._get_parameters_callback, None),
            (GetParameterTypes, 'get_parameter_types', self._get_parameter_types_callback, None),
            (ListParameters, 'list_parameters', self._list_parameters_callback, None),
            (SetParameters, 'set_parameters', self._set_parameters_callback, sets),
            (
                SetParametersAtomically,
                'set_parameters_atomically',
                self._set_parameters_atomically_callback,
                sets,
            ),
        ):
            node.create_service(
                srv_type,
                f'{node.get_name()}/{name}',
                callback,
                qos_profile=qos_profile_parameters,
                callback_group=group,
            )

    async def _apply(self, messages) -> SetParametersResult:
        node = self._get_node()
        try:
            parameters = self._expand([Parameter.from_parameter_msg(m) for m in messages])
            # A dump holds rclpy's read-only parameters (start_type_description_service):
            # loading it back must not fail on a value it does not change.
            parameters = [p for p in parameters if not _unchanged_read_only(node, p)]
            if not parameters:
                return SetParametersResult(successful=True)
            unknown = undeclared(node, parameters)
            if unknown:
                # rclpy's own exception names no parameter (its list comes out empty).
                if self._on_refused is not None:
                    self._on_refused(', '.join(p.name for p in parameters), unknown)
                return SetParametersResult(successful=False, reason=unknown)
            if self._prepare is not None:
                refusal = await self._prepare(parameters)
                if refusal:
                    if self._on_refused is not None:
                        self._on_refused(', '.join(p.name for p in parameters), refusal)
                    return SetParametersResult(successful=False, reason=refusal)
            return node.set_parameters_atomically(parameters)
        except ParameterNotDeclaredException as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        except Exception as exc:  # noqa: BLE001 - a request must never raise out of a service
            return SetParametersResult(successful=False, reason=f'internal error: {exc}')

    def _get_parameters_callback(self, request, response):
        node = self._get_node()
        for name in request.names:
            try:
                response.values.append(node.get_parameter(name).get_parameter_value())
            except ParameterUninitializedException:
                response.values.append(ParameterValue())  # NOT_SET
            except ParameterNotDeclaredException:
                response.values = []  # as rclpy answers
                return response
        return response

    async def _set_parameters_callback(self, request, response):
        result = await self._apply(request.parameters)
        reason = result.reason if result.successful else REFUSED_WHOLE + result.reason
        response.results = [
            SetParametersResult(successful=result.successful, reason=reason)
            for _ in request.parameters
        ]
        return response

    async def _set_parameters_atomically_callback(self, request, response):
        response.result = await self._apply(request.parameters)
        return response
