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
ros2 launch grkoa_planner planner.launch.py [namespace:=NS] [params_file:=FILE] [rviz:=true].

Starts the planner node with a scenario parameters file (default: the installed complex
forest) and ``require_scenario:=true``, so a file without a scenario is refused instead of
falling back to the built-in forest. Arguments:

- ``namespace``: the node's namespace (default none). Its topics move with it:
  ``/NS/planned_path``, ``/NS/grkoa_planner/markers``, ``/NS/goal_pose``,
  ``/NS/initialpose``; ``/diagnostics`` stays global.
- ``params_file``: ROS parameters file of the scenario and planner. The bundled files key
  their parameters under ``/**/grkoa_planner``, so they apply in any namespace.
- ``use_sim_time``: follow ``/clock`` (default false).
- ``autostart``: the node configures and activates itself (default true);
  ``autostart:=false`` leaves it unconfigured for a lifecycle manager (Nav2's
  ``lifecycle_manager`` with ``node_names: [grkoa_planner]`` and ``bond_timeout: 0.0``)
  to drive.
- ``rviz``: also start RViz with the installed ``planner.rviz``: the latched path, the
  world markers, and the "2D Goal Pose" and "2D Pose Estimate" tools. For a namespace, a
  copy of the config with every topic under ``/NS`` is written to a temporary directory and
  RViz runs in the namespace too, so each UAV of a fleet has its own RViz.
"""

import os

from ament_index_python.packages import get_package_share_directory
from grkoa_planner.apps.rviz_config import write_namespaced_config
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _rviz(context, share):
    """Start RViz with planner.rviz, its topics moved into the namespace when one is given."""
    namespace = LaunchConfiguration('namespace').perform(context)
    config = write_namespaced_config(os.path.join(share, 'config', 'planner.rviz'), namespace)
    return [
        Node(
            package='rviz2',
            executable='rviz2',
            name='rviz2',
            namespace=namespace,
            arguments=['-d', config],
            parameters=[{'use_sim_time': LaunchConfiguration('use_sim_time')}],
            output='screen',
        )
    ]


def generate_launch_description():
    share = get_package_share_directory('grkoa_planner')
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'namespace', default_value='', description='namespace of the planner (and RViz)'
            ),
            DeclareLaunchArgument(
                'params_file',
                default_value=os.path.join(share, 'config', 'complex_forest.yaml'),
                description='ROS parameters file of the scenario and planner',
            ),
            DeclareLaunchArgument(
                'use_sim_time', default_value='false', description='use the /clock topic'
            ),
            DeclareLaunchArgument(
                'rviz', default_value='false', description='also start RViz with planner.rviz'
            ),
            DeclareLaunchArgument(
                'autostart',
                default_value='true',
                description='configure and activate the node at once (false: a lifecycle '
                'manager drives it)',
            ),
            Node(
                package='grkoa_planner',
                executable='planner',
                name='grkoa_planner',
                namespace=LaunchConfiguration('namespace'),
                # require_scenario: refuse to start unless the file gives a terrain (a file
                # keyed to another node name would otherwise fly the built-in forest).
                parameters=[
                    LaunchConfiguration('params_file'),
                    {
                        'use_sim_time': LaunchConfiguration('use_sim_time'),
                        'autostart': LaunchConfiguration('autostart'),
                        'require_scenario': True,
                    },
                ],
                output='screen',
                emulate_tty=True,
            ),
            OpaqueFunction(
                function=_rviz,
                kwargs={'share': share},
                condition=IfCondition(LaunchConfiguration('rviz')),
            ),
        ]
    )
