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
The ROS contract (README, "The ROS contract"): names and QoS profiles, in one place.

Relative names, so that a namespace per UAV gives a fleet. Node, demo, tests and stress
scripts import these instead of spelling topic names again.
"""

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

NODE_NAME = 'grkoa_planner'

GOAL_TOPIC = 'goal_pose'  # geometry_msgs/PoseStamped (RViz "2D Goal Pose")
START_TOPIC = 'start_pose'  # geometry_msgs/PoseStamped
PATH_TOPIC = 'planned_path'  # nav_msgs/Path, latched
COST_TOPIC = '~/cost'  # std_msgs/Float64, best cost after every iteration
STATUS_TOPIC = '~/status'  # diagnostic_msgs/DiagnosticStatus, one per state change
GET_PLAN_SERVICE = '~/get_plan'  # nav_msgs/srv/GetPlan
MARKERS_TOPIC = '~/markers'  # visualization_msgs/MarkerArray, latched: the world
PLAN_MARKERS_TOPIC = '~/plan_markers'  # MarkerArray, latched: start, goal, waypoints, path
TRAJECTORY_TOPIC = '~/trajectory'  # trajectory_msgs/MultiDOFJointTrajectory, latched
ODOM_TOPIC = '~/odom'  # nav_msgs/Odometry: the live start
PLAN_PATH_ACTION = '~/plan_path'  # grkoa_interfaces/action/PlanPath (when it is built)
# The lifecycle (rcl_lifecycle's own names, served by rclpy.lifecycle): lifecycle_msgs.
CHANGE_STATE_SERVICE = '~/change_state'  # srv ChangeState
GET_STATE_SERVICE = '~/get_state'  # srv GetState
GET_AVAILABLE_STATES_SERVICE = '~/get_available_states'  # srv GetAvailableStates
GET_AVAILABLE_TRANSITIONS_SERVICE = '~/get_available_transitions'  # GetAvailableTransitions
TRANSITION_EVENT_TOPIC = '~/transition_event'  # msg TransitionEvent
# The one "joint" of ~/trajectory: the UAV's body frame, as multirotor trajectory trackers
# name it.
TRAJECTORY_JOINT = 'base_link'
# geometry_msgs/PoseWithCovarianceStamped, RViz "2D Pose Estimate": a second way to set the
# start. Relative like goal_pose (and like Nav2's AMCL): '/initialpose', RViz's default,
# for a node without a namespace; '/NS/initialpose' in a namespace, so one RViz tool sets
# the start of one UAV and not of the whole fleet.
INITIAL_POSE_TOPIC = 'initialpose'
# diagnostic_msgs/DiagnosticArray: absolute, where diagnostic_updater publishes and the
# diagnostic aggregator and rqt_robot_monitor listen, whatever the node's namespace.
DIAGNOSTICS_TOPIC = '/diagnostics'

# Reliable + volatile: what RViz's goal tool publishes with. A transient-local
# subscription would be incompatible with it and silently receive nothing.
POSE_QOS = QoSProfile(
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# "Latched": late joiners (RViz, rosbag2, a second node) get the last path.
PATH_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
# ~/trajectory is the timed planned_path: latched the same way, and replaced with it.
TRAJECTORY_QOS = PATH_QOS
# Odometry streams at the vehicle's rate: the default sensor-data profile (best effort,
# volatile, depth 5) matches both reliable and best-effort publishers (PX4's bridge, Gazebo
# and robot_localization publish either), and only the newest message matters.
ODOM_QOS = QoSProfile(
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# Default profile (reliable, volatile, depth 10) for progress and status. The cost topic
# keeps a deeper queue so that a recorder keeps every iteration of a 50-iteration plan.
COST_QOS = QoSProfile(
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# ~/plan_path's feedback (one per iteration, in a burst): as deep as ~/cost on the node's
# side. A client keeps what its own subscription's depth allows (rclpy's default: 10).
PLAN_PATH_FEEDBACK_QOS = COST_QOS
STATUS_QOS = QoSProfile(
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# ~/status latched: a late subscriber gets the current state at once. It replaces
# STATUS_QOS on the node's publisher; a volatile subscriber still matches it.
STATUS_LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
# The world: latched like the path, one MarkerArray (the newest replaces all before it).
MARKERS_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)
# The plan's markers: latched the same way, on a topic of their own so that a stream of
# starts never re-sends the terrain.
PLAN_MARKERS_QOS = MARKERS_QOS
# rcl_lifecycle publishes transition events with rcl's default profile: reliable,
# volatile, depth 10. Not latched: the current state is what ~/get_state answers.
TRANSITION_EVENT_QOS = QoSProfile(
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# Start poses from RViz: reliable + volatile, as POSE_QOS and for the same reason.
INITIAL_POSE_QOS = POSE_QOS
# The diagnostic aggregator subscribes reliable + volatile (the ROS default profile).
DIAGNOSTICS_QOS = QoSProfile(
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
# ~/get_plan: DDS keeps up to GET_PLAN_QOS.depth requests not yet taken by the node; the
# node takes them promptly and queues at most GET_PLAN_QUEUE for planning (one at a time),
# answering any request beyond that at once with an empty path and the code BUSY. So every
# request that reaches the node is answered. The depth bounds the burst a client can send
# at once: the default services profile (depth 10) silently dropped requests beyond ~11.
GET_PLAN_QOS = QoSProfile(
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)
GET_PLAN_QUEUE = 16
# A query that has planned planner.get_plan_timeout seconds (a parameter) while another
# waits is stopped (answered with an empty path, state preempted): a long query, or one
# whose caller is gone, cannot hold the queue for ever.
