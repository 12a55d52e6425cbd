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
The ROS 2 boundary: the only part of ``grkoa_planner`` that imports rclpy.

``node`` is the node's wiring: what is made once (``startup``: the parameters;
``parameter_handler``; ``world_state``) apart from the ROS interfaces (``inputs``: goals,
starts and ``~/get_plan``; ``plans``: the planning threads and what a plan publishes;
``status``; ``world_topics``; ``trajectory_topic``); ``lifecycle`` its managed states and
``transitions`` what each transition does to those parts. ``parameters`` are its ROS parameters
(descriptors made from the core's settings); ``worker`` the planning threads; ``requests``
the pure checks of requested poses and finished plans; ``launching`` runs the node as a
process in a private ROS domain;
``client`` is the one client facade for scripts, the demo, the tests and the stress suite;
``lifetime`` the process around the node (signals from the first moment, params files, the
drain of answers at shutdown) and ``spin`` the node's ``main`` (the executor's loop, the
shutdown in order).

A process started as the node (``python -m grkoa_planner.node``) holds its stop signals
from here on, before ``node`` imports numpy and rclpy (see ``lifetime``).
"""

from . import lifetime as _lifetime

if _lifetime.started_as_node():
    _lifetime.hold_stop_signals()
