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
The node's managed lifecycle (``rclpy.lifecycle``), as Nav2's lifecycle manager drives it.

=============  ===========================================================================
state          what the node does
=============  ===========================================================================
unconfigured   no world: parameters are taken as they come (checked at configure); goals,
               ``~/get_plan`` and starts are refused (``NOT_ACTIVE``, the state named)
inactive       the world is loaded and checked; starts and world changes apply (a latched
               path a change makes infeasible is still withdrawn); goals and
               ``~/get_plan`` are refused; nothing is planned or re-planned
active         plans goals and answers ``~/get_plan``, as the node always did
finalized      nothing but the lifecycle services and the refusals, until SIGINT/SIGTERM
=============  ===========================================================================

=============  ===========================================================================
transition     what it does (FAILURE leaves the state as it was)
=============  ===========================================================================
configure      reads and validates every parameter together and loads the world (a
               raster from its file): FAILURE on a bad world, with the reason on the log
               and ``~/status`` (source ``lifecycle``)
activate       goals and ``~/get_plan`` are taken; logs ``ready:``
deactivate     the plan in progress stops (``preempted``, ``NOT_ACTIVE``), waiting queries
               are answered empty; the latched path stays
cleanup        the world goes; the latched path is withdrawn (the node can no longer
               check it against changes)
shutdown       from any primary state: the steps down to unconfigured, then finalized
=============  ===========================================================================

The steps of each transition, on the node's parts, are ``transitions.Transitions``.

``autostart`` (read-only, default true): the node configures and activates itself at
start-up, so ``ros2 run`` gives a node that plans at once (a bad world then stops it:
exit 1), and it can still be driven afterwards. false: it waits unconfigured for a
lifecycle manager.

In these wheels a ``~/change_state`` request for a transition that the current state does
not offer makes rclpy raise out of the executor, leaving the caller without an answer and
the node dead; ``guard_change_state`` answers ``success: false`` instead, as rclcpp does,
and logs why. rclpy's LifecyclePublisher drops a message silently while the node is not
active; the node's publishers are plain ones, so that a withdrawal (an empty path after a
world change or a cleanup) always goes out, and planning itself is what stops.
"""

from typing import Callable, List

from lifecycle_msgs.msg import Transition
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import TransitionCallbackReturn

from ..errors import NOT_ACTIVE, PlanInputError

UNCONFIGURED, INACTIVE, ACTIVE, FINALIZED = 'unconfigured', 'inactive', 'active', 'finalized'
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR

AUTOSTART = 'autostart'
AUTOSTART_DESCRIPTOR = ParameterDescriptor(
    description='Configure and activate the node at start-up (exit 1 if the world is bad), '
    'so that it plans at once, as before it was a managed node. false: the node '
    "waits unconfigured until a lifecycle manager (Nav2's lifecycle_manager, "
    'bond_timeout 0.0) or the ~/change_state service configures and activates '
    'it. Either way it answers the lifecycle services.',
    read_only=True,
)

# Why a request is refused in each state that is not active (the rest of the sentence).
_REFUSALS = {
    UNCONFIGURED: 'no world is loaded: configure and activate it (~/change_state)',
    INACTIVE: 'activate it to plan (~/change_state)',
    FINALIZED: 'it was shut down and plans no more',
}

TRANSITION_NAMES = {
    Transition.TRANSITION_CONFIGURE: 'configure',
    Transition.TRANSITION_CLEANUP: 'cleanup',
    Transition.TRANSITION_ACTIVATE: 'activate',
    Transition.TRANSITION_DEACTIVATE: 'deactivate',
    Transition.TRANSITION_UNCONFIGURED_SHUTDOWN: 'shutdown',
    Transition.TRANSITION_INACTIVE_SHUTDOWN: 'shutdown',
    Transition.TRANSITION_ACTIVE_SHUTDOWN: 'shutdown',
}


def not_active_reason(state: str) -> str:
    """Say why nothing is planned in ``state``: 'the node is inactive: activate it ...'."""
    return f'the node is {state}: {_REFUSALS.get(state, "it is changing state")}'


def not_active(state: str) -> PlanInputError:
    """Return the refusal of a goal or a query in ``state`` (code NOT_ACTIVE)."""
    return PlanInputError(not_active_reason(state), code=NOT_ACTIVE)


def current_state(node) -> str:
    """Return the label of the node's lifecycle state (rclpy keeps it in its state machine)."""
    return node._state_machine.current_state[1]


def available_transitions(node) -> List[str]:
    """Return the labels of the transitions the current state offers."""
    return [t[1] for t in node._state_machine.available_transitions]


def guard_change_state(node, log: Callable[[str], None]) -> None:
    """
    Make ``~/change_state`` answer ``success: false`` to a transition not possible now.

    rclpy's handler raises RCLError for it, out of the executor; here the request is
    checked first against the transitions the current state offers (by label if it has
    one, else by id), and ``log`` says why it was refused.
    """
    service = node._service_change_state
    handle = service.callback

    def guarded(request, response):
        transition = request.transition
        offered = node._state_machine.available_transitions
        if transition.label:
            possible = any(t[1] == transition.label for t in offered)
            name = repr(transition.label)
        else:
            possible = any(t[0] == transition.id for t in offered)
            name = f'{transition.id} ({TRANSITION_NAMES.get(transition.id, "unknown")})'
        if possible:
            try:
                return handle(request, response)
            except _rclpy.RCLError as exc:  # the state moved meanwhile
                refusal = str(exc)
        else:
            refusal = 'possible: ' + (', '.join(t[1] for t in offered) or 'none')
        log(f'transition {name} is not possible from {current_state(node)} ({refusal})')
        response.success = False
        return response

    service.callback = guarded
