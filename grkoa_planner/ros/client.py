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
``PlannerClient``: drive a running planner node from Python (a BasicNavigator for it).

It plays the role nav2_simple_commander's ``BasicNavigator`` plays for Nav2. The client
is a node of its own, in an rclpy Context of its own, spun by a background
thread, so it can live beside other rclpy users in one process. It publishes goals and
starts, records every ``planned_path`` and ``~/status`` it receives (``mark`` /
``statuses_since`` / ``paths_since`` / ``wait_status`` / ``wait_path``), calls
``~/get_plan`` and the parameter services, drives the lifecycle (``lifecycle=True``:
``change_state``, ``lifecycle_state`` ..., with every ``~/transition_event`` recorded), and
records ``~/cost`` on request. The
planner's names are expanded by rclpy's own rules for the planner's node name and
namespace, so a namespaced planner (one per UAV) is addressed by its namespace alone::

    with PlannerClient(namespace='uav1') as client:
        client.wait_for_planner()
        path = client.plan_to((94.0, 89.0, 150.0))
"""

import contextlib
import threading
import time
from typing import Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import FAILED, msg_to_path, parse_status, PREEMPTED, REJECTED, SUCCEEDED
from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState
from nav_msgs.msg import Path
from nav_msgs.srv import GetPlan
import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from .launching import wait_until

READY_TIMEOUT = 20.0
PROBE_FRAME = 'readiness_probe'  # goals in this frame are refused: a harmless round trip

TERMINAL_STATES = (SUCCEEDED, FAILED, PREEMPTED)
Mark = Tuple[int, int]  # (statuses seen, paths seen), from PlannerClient.mark()


def pose(xyz: Sequence[float], frame_id: str = 'map') -> PoseStamped:
    """Make a PoseStamped at ``xyz`` in ``frame_id``: identity orientation, zero stamp."""
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = map(float, xyz)
    msg.pose.orientation.w = 1.0
    return msg


def ends_at(goal: Sequence[float], atol: float = 1e-9) -> Callable[[Path], bool]:
    """Return a ``wait_path`` predicate: true for a path whose last pose is ``goal``."""
    target = np.asarray(goal, dtype=float)

    def check(msg: Path) -> bool:
        points = msg_to_path(msg)
        return len(points) > 0 and bool(np.allclose(points[-1], target, rtol=0.0, atol=atol))

    return check


class PlannerClient:
    """
    A client node of the planner ``node_name`` in ``namespace``.

    ``domain_id``: the ROS domain (default: ROS_DOMAIN_ID, as every ROS process does).
    ``lifecycle``: also make the lifecycle clients and record ``~/transition_event``.
    """

    def __init__(
        self,
        domain_id: Optional[int] = None,
        namespace: str = '',
        name: str = 'grkoa_client',
        node_name: str = contract.NODE_NAME,
        lifecycle: bool = False,
    ):
        self.namespace = '/' + namespace.strip('/')
        self.node_name = node_name
        self.context = rclpy.Context()
        if domain_id is None:
            rclpy.init(context=self.context)
        else:
            rclpy.init(context=self.context, domain_id=int(domain_id))
        try:
            self.node = rclpy.create_node(name, context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
        except BaseException:
            self.context.try_shutdown()
            raise
        self._lock = threading.Lock()
        self.not_ready = ''  # why the last wait for the planner gave up ('' if it did not)
        self.paths: List[Tuple[float, Path]] = []  # (receive time.time(), Path)
        self.statuses: List[dict] = []  # parsed ~/status, with 'received'
        self.transitions: List[Tuple[str, str]] = []  # (start, goal) of each event
        n = self.node
        self._lifecycle = []
        if lifecycle:
            # First of all the endpoints: the events are volatile, and the readiness probe
            # (wait_for_planner) then also covers this reader's discovery by the node.
            self.transition_sub = n.create_subscription(
                TransitionEvent,
                self.name(contract.TRANSITION_EVENT_TOPIC),
                self._on_transition,
                contract.TRANSITION_EVENT_QOS,
            )
            self._lifecycle = [
                n.create_client(srv, self.name(name))
                for srv, name in (
                    (ChangeState, contract.CHANGE_STATE_SERVICE),
                    (GetState, contract.GET_STATE_SERVICE),
                    (GetAvailableStates, contract.GET_AVAILABLE_STATES_SERVICE),
                    (GetAvailableTransitions, contract.GET_AVAILABLE_TRANSITIONS_SERVICE),
                )
            ]
        self.goal_pub = n.create_publisher(
            PoseStamped, self.name(contract.GOAL_TOPIC), contract.POSE_QOS
        )
        self.start_pub = n.create_publisher(
            PoseStamped, self.name(contract.START_TOPIC), contract.POSE_QOS
        )
        self.path_sub = n.create_subscription(
            Path, self.name(contract.PATH_TOPIC), self._on_path, contract.PATH_QOS
        )
        self.status_sub = n.create_subscription(
            DiagnosticStatus,
            self.name(contract.STATUS_TOPIC),
            self._on_status,
            contract.STATUS_QOS,
        )
        # The service's own depth: every client's reader sees every answer of the service,
        # and a depth of 10 (rclpy's default) loses its own under a crowd of callers.
        self.get_plan_client = n.create_client(
            GetPlan, self.name(contract.GET_PLAN_SERVICE), qos_profile=contract.GET_PLAN_QOS
        )
        self.set_client = n.create_client(SetParameters, self.name('~/set_parameters'))
        self.set_atomic_client = n.create_client(
            SetParametersAtomically, self.name('~/set_parameters_atomically')
        )
        self.get_client = n.create_client(GetParameters, self.name('~/get_parameters'))
        self._closing = threading.Event()
        self._spinning = threading.Lock()  # held by the spin thread around each spin_once
        self._pause_wanted = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def name(self, relative: str) -> str:
        """Return the absolute name of a topic or service of the planner ('~/x': private)."""
        return expand_topic_name(relative, self.node_name, self.namespace)

    def _spin(self) -> None:
        # spin_once, not spin: an entity destroyed from another thread (cost_messages'
        # subscription) can make one wait raise (InvalidHandle); the client must keep
        # spinning, or it goes deaf for good. Ends with the context (close).
        while self.context.ok() and not self._closing.is_set():
            try:
                with self._spinning:
                    self.executor.spin_once(timeout_sec=0.1)
                if self._pause_wanted.is_set():
                    time.sleep(0.001)  # let paused() take the lock
            except Exception:  # noqa: BLE001 - see above; close() ends the loop
                time.sleep(0.01)

    @contextlib.contextmanager
    def paused(self) -> Iterator[None]:
        """
        Hold the spin thread between two waits while the block runs.

        rclpy's ActionClient sends a request and only then records its sequence number;
        an answer taken by the spin thread in between is dropped as "unexpected" and its
        future never completes (ros2/rclpy#1123). Call ``send_goal_async``,
        ``get_result_async`` and ``cancel_goal_async`` of an ActionClient on this node
        inside ``with client.paused():``.
        """
        self._pause_wanted.set()
        try:
            with self._spinning:
                self._pause_wanted.clear()
                yield
        finally:
            self._pause_wanted.clear()

    def _on_path(self, msg: Path) -> None:
        with self._lock:
            self.paths.append((time.time(), msg))

    def _on_transition(self, msg: TransitionEvent) -> None:
        with self._lock:
            self.transitions.append((msg.start_state.label, msg.goal_state.label))

    def _on_status(self, msg: DiagnosticStatus) -> None:
        status = parse_status(msg)
        status['received'] = time.time()
        with self._lock:
            self.statuses.append(status)

    # ---- readiness --------------------------------------------------------------------
    def readiness(self) -> Dict[str, bool]:
        """
        Say, per endpoint of the planner that this client needs, whether it is matched now.

        ``wait_for_planner`` waits for all of them; when it gives up, this names the missing.
        """
        ready = {
            'goal subscriber': self.goal_pub.get_subscription_count() > 0,
            'start subscriber': self.start_pub.get_subscription_count() > 0,
            'path publisher': self.path_sub.get_publisher_count() > 0,
            'status publisher': self.status_sub.get_publisher_count() > 0,
        }
        events = getattr(self, 'transition_sub', None)
        if events is not None:
            ready['transition event publisher'] = events.get_publisher_count() > 0
        for c in (
            self.get_plan_client,
            self.set_client,
            self.set_atomic_client,
            self.get_client,
            *self._lifecycle,
        ):
            ready[f'service {c.srv_name}'] = c.service_is_ready()
        return ready

    def wait_for_planner(self, timeout: float = READY_TIMEOUT) -> bool:
        """
        Wait until the planner's endpoints match and ~/status reaches this client.

        A reader sees a writer as matched as soon as it knows of it, which may be before the
        writer knows of the reader: the first messages would then be lost. So, once every
        endpoint is matched, probe the round trip: publish goals in a frame of their own
        until the planner's refusal of one arrives on ~/status (the node logs a refusal per
        probe); then wait briefly for the refusals of the other probes, so that none of
        them lands after a ``mark`` taken on return.
        """
        deadline = time.monotonic() + timeout
        if not wait_until(lambda: all(self.readiness().values()), timeout):
            missing = [name for name, ok in self.readiness().items() if not ok]
            self.not_ready = f'not matched within {timeout:.3g} s: {", ".join(missing)}'
            return False
        since, probes = self.mark(), 0

        def refusals() -> int:
            return sum(s.get('frame_id') == PROBE_FRAME for s in self.statuses_since(since))

        while time.monotonic() < deadline:
            self.publish_goal((0.0, 0.0, 0.0), PROBE_FRAME)
            probes += 1
            if wait_until(lambda: refusals() > 0, 0.5):
                wait_until(lambda: refusals() >= probes, 1.0)
                self.not_ready = ''
                return True
        self.not_ready = (
            f'every endpoint matched, but none of {probes} probe goals was refused on '
            f'~/status within {timeout:.3g} s'
        )
        return False

    # ---- records ----------------------------------------------------------------------
    def mark(self) -> Mark:
        """(statuses seen, paths seen) so far: pass to the *_since and wait_* helpers."""
        with self._lock:
            return len(self.statuses), len(self.paths)

    def statuses_since(self, since: Mark) -> List[dict]:
        with self._lock:
            first = since[0]
            return list(self.statuses[first:])

    def paths_since(self, since: Mark) -> List[Tuple[float, Path]]:
        with self._lock:
            first = since[1]
            return list(self.paths[first:])

    def wait_status(
        self, predicate: Callable[[dict], bool], since: Mark, timeout: float = 10.0
    ) -> Optional[dict]:
        """Return the first status since ``since`` that satisfies ``predicate`` (or None)."""
        found: List[dict] = []

        def check():
            found[:] = [s for s in self.statuses_since(since) if predicate(s)]
            return bool(found)

        return found[0] if wait_until(check, timeout) else None

    def wait_path(
        self, predicate: Callable[[Path], bool], since: Mark, timeout: float = 10.0
    ) -> Optional[Path]:
        """Return the first path since ``since`` that satisfies ``predicate`` (or None)."""
        found: List[Path] = []

        def check():
            found[:] = [m for _, m in self.paths_since(since) if predicate(m)]
            return bool(found)

        return found[0] if wait_until(check, timeout) else None

    def wait_outcome(
        self, since: Mark, source: str = contract.GOAL_TOPIC, timeout: float = 60.0
    ) -> Optional[dict]:
        """
        Return the first terminal status of a request from ``source`` since ``since``.

        Terminal: succeeded, failed, preempted, or a refusal ('rejected'). None on timeout.
        """
        return self.wait_status(
            lambda s: (
                s.get('source') == source
                and (s.get('state') in TERMINAL_STATES or s.get('state') == REJECTED)
            ),
            since,
            timeout,
        )

    # ---- the lifecycle (lifecycle=True) ---------------------------------------------------
    def wait_for_lifecycle(self, timeout: float = READY_TIMEOUT) -> bool:
        """
        Wait until the lifecycle services answer and ``~/transition_event`` is matched.

        For a node that is not configured yet, which has no other interface. The round trip
        (``~/get_state`` answered) shows that the node knows this client's readers: its
        answer reached one, and the event reader was announced before it.
        """
        deadline = time.monotonic() + timeout
        if not wait_until(
            lambda: (
                self.transition_sub.get_publisher_count() > 0
                and all(c.service_is_ready() for c in self._lifecycle)
            ),
            timeout,
        ):
            self.not_ready = f'the lifecycle endpoints not matched within {timeout:.3g} s'
            return False
        while time.monotonic() < deadline:
            with contextlib.suppress(TimeoutError):
                self.lifecycle_state(timeout=1.0)
                self.not_ready = ''
                return True
        self.not_ready = f'~/get_state not answered within {timeout:.3g} s'
        return False

    def change_state(self, transition, timeout: float = 30.0) -> bool:
        """
        Ask ``~/change_state`` for a transition, by label ('configure') or id; return success.

        The shutdown transitions share the label 'shutdown'.
        """
        msg = (
            Transition(label=transition)
            if isinstance(transition, str)
            else Transition(id=int(transition))
        )
        return self.call(self._lifecycle[0], ChangeState.Request(transition=msg), timeout).success

    def lifecycle_state(self, timeout: float = 30.0) -> str:
        """Return the label of the node's lifecycle state ('unconfigured', 'active' ...)."""
        return self.call(self._lifecycle[1], GetState.Request(), timeout).current_state.label

    def available_states(self, timeout: float = 30.0) -> List[str]:
        """Return the labels of every state of the node's state machine."""
        return [
            s.label
            for s in self.call(
                self._lifecycle[2], GetAvailableStates.Request(), timeout
            ).available_states
        ]

    def available_transitions(self, timeout: float = 30.0) -> List[Tuple[str, str]]:
        """Return the transitions possible now: (label, the primary state it aims at)."""
        answer = self.call(self._lifecycle[3], GetAvailableTransitions.Request(), timeout)
        return [(t.transition.label, t.goal_state.label) for t in answer.available_transitions]

    def transitions_since(self, count: int) -> List[Tuple[str, str]]:
        """Return the transition events after the first ``count`` (start, goal labels)."""
        with self._lock:
            return list(self.transitions[count:])

    # ---- actions ----------------------------------------------------------------------
    def publish_goal(self, xyz: Sequence[float], frame_id: str = 'map') -> PoseStamped:
        """Publish a goal on goal_pose, stamped now; return the message sent."""
        msg = pose(xyz, frame_id)
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.goal_pub.publish(msg)
        return msg

    def publish_start(self, xyz: Sequence[float], frame_id: str = 'map') -> PoseStamped:
        """Publish a start on start_pose; return the message sent."""
        msg = pose(xyz, frame_id)
        self.start_pub.publish(msg)
        return msg

    def plan_to(
        self, goal: Sequence[float], frame_id: str = 'map', timeout: float = 60.0
    ) -> Optional[Path]:
        """Send a goal and wait for the path that ends there (None if none comes)."""
        since = self.mark()
        self.publish_goal(goal, frame_id)
        return self.wait_path(ends_at(goal), since, timeout)

    def call(self, client, request, timeout: float = 30.0):
        """Call a service of the planner; TimeoutError if it does not answer in time."""
        future = client.call_async(request)
        if not wait_until(future.done, timeout, period=0.005):
            client.remove_pending_request(future)
            raise TimeoutError(f'{client.srv_name} did not answer within {timeout} s')
        return future.result()

    def get_plan(
        self, start: Optional[PoseStamped], goal: Optional[PoseStamped], timeout: float = 30.0
    ) -> Path:
        """Ask ~/get_plan for a path (None: the node's default start or goal); return it."""
        request = GetPlan.Request()
        if start is not None:
            request.start = start
        if goal is not None:
            request.goal = goal
        return self.call(self.get_plan_client, request, timeout).plan

    def set_parameters(self, *parameters: Parameter, atomic: bool = False):
        """Set parameters through the node's services; return the SetParametersResult(s)."""
        msgs = [p.to_parameter_msg() for p in parameters]
        if atomic:
            return self.call(
                self.set_atomic_client, SetParametersAtomically.Request(parameters=msgs)
            ).result
        return self.call(self.set_client, SetParameters.Request(parameters=msgs)).results

    def get_parameters(self, *names: str) -> list:
        """Return the values of the named parameters (None for one that is not set)."""
        values = self.call(self.get_client, GetParameters.Request(names=list(names))).values
        return [
            Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
            for n, v in zip(names, values)
        ]

    @contextlib.contextmanager
    def cost_messages(self):
        """
        Record ~/cost values (a list) while the block runs.

        Matched on this side does not mean matched on the node's side yet (see
        ``wait_for_planner``): plan once and see a cost arrive before relying on the count.
        """
        values: List[float] = []
        topic = self.name(contract.COST_TOPIC)
        sub = self.node.create_subscription(
            Float64, topic, lambda m: values.append(m.data), contract.COST_QOS
        )
        try:
            if not wait_until(lambda: sub.get_publisher_count() > 0, READY_TIMEOUT):
                raise TimeoutError(f'no publisher on {topic}')
            yield values
        finally:
            self.node.destroy_subscription(sub)

    def close(self) -> None:
        """Stop spinning and destroy the node and its context."""
        self._closing.set()
        with contextlib.suppress(Exception):
            self.executor.shutdown()
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        self.context.try_shutdown()
        self._thread.join(5.0)

    def __enter__(self) -> 'PlannerClient':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
