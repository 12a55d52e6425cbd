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
The message boundary of grkoa_planner: the only package that converts numpy <-> messages.

- ``contract``: topic and service names and their QoS profiles (README, "The ROS contract").
- ``convert``: numpy arrays <-> ``PoseStamped``, ``Path`` and the ``DiagnosticStatus`` of
  ``~/status``; ``/initialpose`` poses, the goal's orientation, ``/diagnostics`` arrays.
- ``markers``: the scenario (terrain, bounds, threats, start, goal, waypoints) as the
  ``visualization_msgs/MarkerArray`` of ``~/markers``.

It imports ROS message types, never the optimiser.
"""

from .convert import (
    diagnostics_array,
    initial_pose_to_pose_stamped,  # noqa: F401
    msg_to_path,
    parse_status,
    path_to_msg,
    pose_to_array,
    status_msg,
)

__all__ = [
    'diagnostics_array',
    'initial_pose_to_pose_stamped',
    'msg_to_path',
    'parse_status',
    'path_to_msg',
    'pose_to_array',
    'status_msg',
]
