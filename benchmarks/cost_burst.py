#!/usr/bin/env python3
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
How many of a plan's ``~/cost`` messages a subscriber of a given depth receives.

    bash run.sh python -m benchmarks.cost_burst [--plans 5] [--depths 1 5 10 25 50 100]

A plan publishes up to K + 2 values on ``~/cost`` (after initialisation, after each of the
K iterations and after the refinement; fewer when the global search ends at its stall, so
the node runs here with ``planner.stall_iterations`` 0) as fast as it computes them: a
burst of tens of messages within a plan's tens of milliseconds. This starts the real node
(bundled complex forest) and, for every depth, two reliable volatile subscribers in this process:

- *prompt*: its executor spins all the time in a thread of its own (the best case);
- *late*: its executor is spun only after the plan has finished, as a subscriber busy with
  something else (a recorder writing to disk, a GUI drawing) would be: only what the
  middleware queued for it, at most ``depth`` messages, is there.

Prints, per depth, the messages received per plan (minimum and median over ``--plans``
plans) out of all the plan sent (what the prompt subscriber of the largest depth got).
A measurement on a shared machine, not a test.
"""

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--plans', type=int, default=5, help='plans to measure (default 5)')
    p.add_argument('--depths', type=int, nargs='+', default=[1, 5, 10, 25, 50, 100])
    p.add_argument('--config', default='complex_forest.yaml')
    args = p.parse_args(argv)

    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from grkoa_msgs_py import contract
    from grkoa_msgs_py.convert import parse_status
    from grkoa_planner.resources import config_path
    from grkoa_planner.ros.launching import NodeProcess, use_private_domain
    from grkoa_planner.world.scenario import Scenario
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    def private_topic(name):
        return expand_topic_name(name, contract.NODE_NAME, '/')

    config = config_path(args.config)
    scenario = Scenario.from_yaml(config)
    domain = use_private_domain()
    cost_topic = private_topic(contract.COST_TOPIC)
    status_topic = private_topic(contract.STATUS_TOPIC)
    log = os.path.join(tempfile.mkdtemp(prefix='grkoa_cost_burst_'), 'node.log')

    def qos(depth):
        return QoSProfile(
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.VOLATILE,
            history=HistoryPolicy.KEEP_LAST,
        )

    def make(name):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node(name, context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        return context, node, executor

    counts = {(mode, d): [] for mode in ('prompt', 'late') for d in args.depths}
    current = {}
    lock = threading.Lock()

    def counter(key):
        def cb(_msg):
            with lock:
                current[key] = current.get(key, 0) + 1

        return cb

    statuses = []
    # Every iteration (no stall end, planner.stall_iterations 0): the longest burst, K + 2.
    node_args = ['--params-file', config, '-p', 'planner.seed:=1']
    node_args += ['-p', 'planner.stall_iterations:=0']
    with NodeProcess(node_args, log) as planner:
        prompt_ctx, prompt, prompt_ex = make('grkoa_cost_prompt')
        late_ctx, late, late_ex = make('grkoa_cost_late')
        try:
            subs = [
                prompt.create_subscription(Float64, cost_topic, counter(('prompt', d)), qos(d))
                for d in args.depths
            ]
            subs += [
                late.create_subscription(Float64, cost_topic, counter(('late', d)), qos(d))
                for d in args.depths
            ]
            prompt.create_subscription(
                DiagnosticStatus,
                status_topic,
                lambda m: statuses.append(parse_status(m)),
                contract.STATUS_QOS,
            )
            goal_pub = prompt.create_publisher(
                PoseStamped, private_topic(contract.GOAL_TOPIC), contract.POSE_QOS
            )
            stop = threading.Event()
            spinner = threading.Thread(
                target=lambda: [
                    prompt_ex.spin_once(timeout_sec=0.01) for _ in iter(stop.is_set, True)
                ],
                daemon=True,
            )
            spinner.start()
            deadline = time.monotonic() + 30
            while not (
                goal_pub.get_subscription_count() and all(s.get_publisher_count() for s in subs)
            ):
                planner.check_alive()
                late_ex.spin_once(timeout_sec=0.05)
                if time.monotonic() > deadline:
                    print('cost_burst: the node did not match within 30 s', file=sys.stderr)
                    return 1
            time.sleep(0.5)
            for _ in range(args.plans):
                with lock:
                    current.clear()
                done = len(statuses)
                goal = PoseStamped()
                goal.header.frame_id = scenario.frame_id
                goal.pose.position.x, goal.pose.position.y, goal.pose.position.z = map(
                    float, scenario.goal
                )
                goal_pub.publish(goal)
                deadline = time.monotonic() + 60
                while not any(s['state'] in ('succeeded', 'failed') for s in statuses[done:]):
                    if time.monotonic() > deadline:
                        print('cost_burst: no outcome within 60 s', file=sys.stderr)
                        return 1
                    time.sleep(0.01)
                time.sleep(0.5)  # the prompt ones: anything in flight
                end = time.monotonic() + 0.5  # the late ones: only now
                while time.monotonic() < end:
                    late_ex.spin_once(timeout_sec=0.01)
                with lock:
                    for key in counts:
                        counts[key].append(current.get(key, 0))
            stop.set()
            spinner.join(2)
        finally:
            for ctx, node, ex in ((prompt_ctx, prompt, prompt_ex), (late_ctx, late, late_ex)):
                ex.shutdown()
                node.destroy_node()
                ctx.try_shutdown()
    total = max(counts[('prompt', max(args.depths))])
    print(
        f'~/cost messages received per plan, of {total} sent ({args.plans} plans, '
        f'{os.path.basename(config)}, ROS_DOMAIN_ID {domain}; min / median):'
    )
    print('| depth | prompt subscriber | late subscriber |')
    print('|---:|---:|---:|')
    for d in args.depths:
        a, b = counts[('prompt', d)], counts[('late', d)]
        print(
            f'| {d} | {min(a)} / {statistics.median(a):g} | {min(b)} / {statistics.median(b):g} |'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
