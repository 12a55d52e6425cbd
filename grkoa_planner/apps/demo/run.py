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
``bash run.sh demo``: the real node, a goal from another process, the path, a bag.

1. Picks a private ROS_DOMAIN_ID (unless one is set) and localhost-only discovery.
2. Starts the planner node (``python -m grkoa_planner.node``) as a subprocess on the
   bundled complex forest, with a fixed ``planner.seed`` so the run is repeatable.
3. A client (``grkoa_planner.ros.client.PlannerClient``) in this process waits for the
   planner, records ``planned_path`` (transient local), ``~/cost``, ``~/status`` and
   ``goal_pose`` as the serialised bytes that arrive (``bag.Recorder``), publishes the
   scenario's goal on ``goal_pose`` and waits for the outcome.
4. Writes those bytes as a rosbag2 bag (MCAP storage, version 9, the offered QoS of each
   publisher) with ``rosbags``; stamps are receive times. ``received.json`` keeps the same
   bytes, so the bag can be checked against what arrived.
5. Stops the node with SIGINT (it must exit 0), prints a summary and writes a plot.

Every process the demo starts is ended on the way out, on errors and Ctrl-C too.
"""

import argparse
import contextlib
import os
import shutil
import sys
import time

from ..plotting import plot_paths
from ...resources import config_path
from ...ros.launching import LaunchError, NodeProcess, use_private_domain, wait_until
from ...world.scenario import Scenario

DEFAULT_OUT = os.path.join('out', 'demo')
DEFAULT_SEED = 42  # any fixed seed; this one plans a clean path round the hills
READY_TIMEOUT = 30.0  # discovery: the node's endpoints match the client's
STOP_TIMEOUT = 10.0  # SIGINT -> exit

BAG_DIR = 'bag'
OUTPUTS = ('summary.txt', 'planned_path.png', 'received.json', 'node.log')


class DemoError(RuntimeError):
    """A failure the demo explains in one message (exit code 1)."""


# ---- the demo ---------------------------------------------------------------------------
def _parser():
    p = argparse.ArgumentParser(
        prog='grkoa-demo',
        description='Start the grkoa_planner ROS 2 node, send it a goal from this process, '
        'receive the path, record a rosbag2 (MCAP) bag, print a summary, plot.',
    )
    p.add_argument('--out', default=DEFAULT_OUT, help=f'output directory (default: {DEFAULT_OUT})')
    p.add_argument(
        '--config',
        default='complex_forest.yaml',
        help='ROS parameters file of the scenario (default: the bundled complex forest)',
    )
    p.add_argument(
        '--seed',
        type=int,
        default=DEFAULT_SEED,
        help=f'planner.seed of the node (default: {DEFAULT_SEED}, repeatable)',
    )
    p.add_argument(
        '--timeout',
        type=float,
        default=60.0,
        help='seconds to wait for the plan after sending the goal (default: 60)',
    )
    return p


def _fmt_point(p):
    return '(' + ', '.join(f'{v:g}' for v in p) + ')'


def _prepare_out(out):
    """Create ``out``; remove the demo's own outputs of an earlier run (only those)."""
    os.makedirs(out, exist_ok=True)
    bag = os.path.join(out, BAG_DIR)
    if os.path.isdir(bag) and not os.path.islink(bag):
        shutil.rmtree(bag)
    elif os.path.lexists(bag):
        os.unlink(bag)
    for name in OUTPUTS:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(os.path.join(out, name))
    return bag


def _recorded_topics(client) -> dict:
    """Map each topic the bag records to (message class, the QoS its publisher offers)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from geometry_msgs.msg import PoseStamped
    from grkoa_msgs_py import contract
    from nav_msgs.msg import Path
    from std_msgs.msg import Float64
    from visualization_msgs.msg import MarkerArray

    return {
        client.name(contract.PATH_TOPIC): (Path, contract.PATH_QOS),
        client.name(contract.COST_TOPIC): (Float64, contract.COST_QOS),
        client.name(contract.STATUS_TOPIC): (DiagnosticStatus, contract.STATUS_LATCHED_QOS),
        client.name(contract.GOAL_TOPIC): (PoseStamped, contract.POSE_QOS),
        client.name(contract.MARKERS_TOPIC): (MarkerArray, contract.MARKERS_QOS),
        client.name(contract.PLAN_MARKERS_TOPIC): (MarkerArray, contract.PLAN_MARKERS_QOS),
    }


def _wait(predicate, timeout: float, node: NodeProcess) -> bool:
    """Wait for ``predicate`` (True) or ``timeout`` (False); LaunchError if the node dies."""

    def check():
        node.check_alive()
        return predicate()

    return wait_until(check, timeout)


def _wait_outcome(client, recorder, node, since, timeout):
    """Wait for the goal's terminal status, its path and all its cost messages."""
    from grkoa_msgs_py import contract
    from grkoa_msgs_py.convert import SUCCEEDED

    found = []

    def outcome() -> bool:
        found[:] = [client.wait_outcome(since, timeout=0.0)]
        return found[0] is not None

    status_topic = client.name(contract.STATUS_TOPIC)
    if not _wait(outcome, timeout, node):
        seen = [s.get('state') for s in client.statuses_since(since)]
        raise DemoError(
            f'no outcome on {status_topic} within {timeout:g} s of the goal '
            f'(statuses so far: {seen or "none"}); node log ({node.log_path}) '
            f'ends:\n{node.log_tail()}'
        )
    status = found[0]
    if status['state'] != SUCCEEDED:
        raise DemoError(f'the plan {status["state"]}: {status.get("reason") or "no reason"}')
    path_topic = client.name(contract.PATH_TOPIC)
    if not _wait(lambda: recorder.count(path_topic) > 0 and client.paths_since(since), 5.0, node):
        raise DemoError(f'the plan succeeded but no path arrived on {path_topic}')
    # ~/cost carries one value after initialisation and one per iteration; they travel on
    # their own topic, so the last ones may land just after the status.
    cost_topic = client.name(contract.COST_TOPIC)
    expected = int(status['iteration']) + 1
    if not _wait(lambda: recorder.count(cost_topic) >= expected, 5.0, node):
        print(
            f'demo: warning: {recorder.count(cost_topic)} of {expected} cost messages arrived',
            file=sys.stderr,
        )
    # The world's markers (latched, once), and the plan's: the latched ones from before the
    # goal, then the node's update with the plan's start, goal, waypoints and path (it
    # republishes at most every 0.25 s).
    markers_topic = client.name(contract.MARKERS_TOPIC)
    plan_topic = client.name(contract.PLAN_MARKERS_TOPIC)
    if not _wait(
        lambda: recorder.count(markers_topic) >= 1 and recorder.count(plan_topic) >= 2, 5.0, node
    ):
        print(
            f'demo: warning: {recorder.count(markers_topic)} world and '
            f'{recorder.count(plan_topic)} plan marker arrays arrived, not 1 and 2',
            file=sys.stderr,
        )
    time.sleep(0.2)  # anything still in flight
    return status, client.paths_since(since)[-1][1]


def run(args) -> str:
    """Run the demo and return the summary text; DemoError with a reason on failure."""
    try:
        import rclpy  # noqa: F401 - only to say what is missing, before starting anything
        import rosbags  # noqa: F401
    except ImportError as exc:
        raise DemoError(
            f'{exc.name} is not installed: run "bash run.sh demo", which sets up '
            ".venv, or pip install -e '.[ros]'"
        ) from None
    from grkoa_msgs_py import contract
    from grkoa_msgs_py.convert import msg_to_path

    from . import bag as recording
    from ...ros.client import PlannerClient

    try:
        config = config_path(args.config)
        scenario = Scenario.from_yaml(config)
    except ValueError as exc:
        raise DemoError(str(exc)) from None
    domain = use_private_domain(reuse_ambient=True)
    out = args.out
    bag = _prepare_out(out)
    log_path = os.path.join(out, 'node.log')
    ros_args = ['--params-file', config, '-p', f'planner.seed:={args.seed}']
    print(
        f'demo: ROS_DOMAIN_ID={domain}, discovery '
        f'{os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}; starting the planner node on '
        f'{os.path.basename(config)} (seed {args.seed}), log {log_path}',
        flush=True,
    )
    with (
        NodeProcess(ros_args, log_path) as node,
        PlannerClient(domain, name='grkoa_demo_client') as client,
    ):
        topics = _recorded_topics(client)
        recorder = recording.Recorder(
            client.node,
            topics,
            keep_latched=[
                client.name(contract.MARKERS_TOPIC),
                client.name(contract.PLAN_MARKERS_TOPIC),
            ],
        )
        if not node.wait_log('ready:', READY_TIMEOUT):
            node.check_alive()
            raise DemoError(
                f'the planner node did not say ready within {READY_TIMEOUT:g} s; its log '
                f'({log_path}) ends:\n{node.log_tail()}'
            )
        if not client.wait_for_planner(READY_TIMEOUT):
            missing = client.not_ready
        elif not _wait(recorder.matched, READY_TIMEOUT, node):
            missing = "the recorder's topics not matched"
        else:
            missing = ''
        if missing:
            node.check_alive()
            raise DemoError(
                f"the planner node's topics did not match (DDS discovery; {missing}); its "
                f'log ({log_path}) ends:\n{node.log_tail()}'
            )
        _wait(lambda: False, 0.3, node)  # let the node's side match ours too
        goal_topic = client.name(contract.GOAL_TOPIC)
        try:
            offered = recording.offered_qos(client.node, topics, own=goal_topic)
        except recording.RecordError as exc:
            raise DemoError(str(exc)) from None
        recorder.start()
        since = client.mark()
        goal = client.publish_goal(scenario.goal, scenario.frame_id)
        print(
            f'demo: goal {_fmt_point(scenario.goal)} in {scenario.frame_id!r} sent on '
            f'{goal_topic}',
            flush=True,
        )
        status, path_msg = _wait_outcome(client, recorder, node, since, args.timeout)
        records = recorder.records()
        counts = recording.write_bag(bag, topics, records, offered)
        code = node.stop(STOP_TIMEOUT)
        if node.killed:
            raise DemoError(
                f'the planner node did not exit within {STOP_TIMEOUT:g} s of '
                f'SIGINT; its log ({log_path}) ends:\n{node.log_tail()}'
            )
        if code != 0:
            raise DemoError(
                f'the planner node exited with code {code} on SIGINT; its log '
                f'({log_path}) ends:\n{node.log_tail()}'
            )
        recording.write_received(
            os.path.join(out, 'received.json'),
            topics,
            records,
            offered,
            {
                'config': config,
                'seed': args.seed,
                'domain_id': int(domain),
                'goal': [goal.pose.position.x, goal.pose.position.y, goal.pose.position.z],
            },
        )
    points = msg_to_path(path_msg)
    png = os.path.join(out, 'planned_path.png')
    plot_paths(
        scenario,
        {f'{status.get("algorithm", "grkoa").upper()} via {contract.PATH_TOPIC}': points},
        png,
        title=f'{os.path.basename(config)}: length {status["length"]:.1f}, seed {args.seed}',
    )
    summary = _summary(
        config,
        args.seed,
        domain,
        status,
        path_msg,
        points,
        bag,
        {topic: recording.type_name(cls) for topic, (cls, _) in topics.items()},
        counts,
        png,
        log_path,
    )
    with open(os.path.join(out, 'summary.txt'), 'w', encoding='utf-8') as fh:
        fh.write(summary + '\n')
    return summary


def _summary(
    config, seed, domain, status, path_msg, points, bag, topics, counts, png, log_path
) -> str:
    lines = [
        f'grkoa_planner demo: {os.path.basename(config)}, {status.get("algorithm", "?")}, '
        f'seed {seed}, ROS_DOMAIN_ID {domain}',
        f'  path        {len(points)} poses in {path_msg.header.frame_id!r}, '
        f'{_fmt_point(points[0])} -> {_fmt_point(points[-1])}',
        f'  length      {status["length"]:.3f}',
        f'  feasible    {str(bool(status["feasible"])).lower()}',
        f'  iterations  {status["iteration"]}',
        f'  best cost   {status["best_cost"]:.3f}',
        f'  plan time   {status["seconds"]:.3f} s',
        f'  bag         {bag} (rosbag2 v9, MCAP)',
    ]
    width = max(len(t) for t in topics)
    for topic, typename in topics.items():
        lines.append(f'    {topic:<{width}}  {typename:<38} {counts[topic]:>3} messages')
    lines += [f'  plot        {png}', f'  node log    {log_path}']
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Run the demo; exit 0 on success, 1 with a reason on failure, 130 on Ctrl-C."""
    args = _parser().parse_args(argv)
    try:
        summary = run(args)
    except (DemoError, LaunchError) as exc:
        print(f'demo: error: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('demo: interrupted', file=sys.stderr)
        return 130
    print(summary)
    return 0


if __name__ == '__main__':
    sys.exit(main())
