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
The README's demo (``python -m grkoa_planner.apps.demo``), run as a user runs it.

One demo run (module fixture) into a temporary directory, in the session's private ROS
domain. Its bag is checked three ways:

- as a rosbag2 bag: rosbags reads it back; storage, version, topics, types, counts,
  offered QoS, and type hashes equal to those the node announced on the graph;
- against what the demo's recorder received (``received.json``: the serialised bytes that
  arrived on its raw subscriptions): the bag holds the very bytes, with the same stamps;
- through rosbags: each message deserialised by rosbags' Jazzy typestore and serialised
  again is the message rclpy reads from the bag (messages are compared, not bytes: a
  publisher's CDR may carry padding bytes that rosbags writes as zeros);
- against an independent oracle: ``plan()`` run here with the node's settings and seed
  gives the very path, cost history and status values the bag holds.
"""

import base64
import glob
import json
import os
import subprocess
import sys
import time

from conftest import budget
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import parse_status, path_to_msg, PLANNING, SUCCEEDED
from grkoa_planner.apps.demo.bag import offered_qos, RecordError
from grkoa_planner.apps.demo.run import DEFAULT_SEED
from grkoa_planner.planning.planner import plan
from grkoa_planner.resources import config_path
from grkoa_planner.ros.launching import wait_until
from grkoa_planner.ros.parameters import default_values, settings_from_parameters
from grkoa_planner.ros.trajectory_topic import timed_plan
from grkoa_planner.world.scenario import Scenario
from nav_msgs.msg import Path
import numpy as np
import pytest
import rclpy
from rclpy.expand_topic_name import expand_topic_name
from rclpy.serialization import deserialize_message
from rosbags.interfaces import QosDurability, QosHistory, QosReliability
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray
import yaml

pytestmark = pytest.mark.ros

PATH, COST, STATUS, GOAL, MARKERS, PLAN_MARKERS = (
    expand_topic_name(name, contract.NODE_NAME, '/')
    for name in (
        contract.PATH_TOPIC,
        contract.COST_TOPIC,
        contract.STATUS_TOPIC,
        contract.GOAL_TOPIC,
        contract.MARKERS_TOPIC,
        contract.PLAN_MARKERS_TOPIC,
    )
)
TYPES = {
    PATH: ('nav_msgs/msg/Path', Path),
    COST: ('std_msgs/msg/Float64', Float64),
    STATUS: ('diagnostic_msgs/msg/DiagnosticStatus', DiagnosticStatus),
    GOAL: ('geometry_msgs/msg/PoseStamped', PoseStamped),
    MARKERS: ('visualization_msgs/msg/MarkerArray', MarkerArray),
    PLAN_MARKERS: ('visualization_msgs/msg/MarkerArray', MarkerArray),
}
DEMO_TIMEOUT = 120
# Exactly one message each on these topics (on ~/plan_markers the node sends the newest state
# at most every MARKERS_MIN_PERIOD s: the goal's markers and the plan's may come as one),
# and on ~/cost one per iteration done and one after the refinement (counts()).
COUNTS = {PATH: 1, STATUS: 2, GOAL: 1, MARKERS: 1}


def counts(oracle) -> dict:
    """Return the messages per topic of the demo's bag: COUNTS, and ~/cost's of the plan."""
    return {**COUNTS, COST: oracle.history.size + 1}


def _planner_nodes_in(domain):
    """Return the PIDs of live planner node processes whose ROS_DOMAIN_ID is ``domain``."""
    pids = []
    for proc in glob.glob('/proc/[0-9]*'):
        try:
            with open(f'{proc}/cmdline', 'rb') as fh:
                cmdline = fh.read().split(b'\0')
            with open(f'{proc}/environ', 'rb') as fh:
                environ = fh.read().split(b'\0')
            with open(f'{proc}/stat', 'rb') as fh:
                zombie = fh.read().rsplit(b')', 1)[1].split()[0] == b'Z'
        except OSError:
            continue
        if (
            b'grkoa_planner.node' in cmdline
            and not zombie
            and f'ROS_DOMAIN_ID={domain}'.encode() in environ
        ):
            pids.append(int(os.path.basename(proc)))
    return pids


def run_demo(out, *args):
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, '-m', 'grkoa_planner.apps.demo', '--out', str(out), *args],
        capture_output=True,
        text=True,
        timeout=DEMO_TIMEOUT,
        stdin=subprocess.DEVNULL,
    )
    return proc, time.monotonic() - t0


@pytest.fixture(scope='module')
def demo(ros_domain, tmp_path_factory):
    out = tmp_path_factory.mktemp('demo')
    proc, seconds = run_demo(out)
    print(proc.stdout, proc.stderr, f'demo took {seconds:.1f} s', sep='\n')
    return out, proc


@pytest.fixture(scope='module')
def bag(demo):
    """Read the bag with rosbags: (connections by topic, {topic: [(stamp, raw CDR)]})."""
    out, _ = demo
    with Reader(out / 'bag') as reader:
        conns = {c.topic: c for c in reader.connections}
        raw = {topic: [] for topic in conns}
        for conn, timestamp, data in reader.messages():
            raw[conn.topic].append((timestamp, bytes(data)))
        assert reader.message_count == sum(len(v) for v in raw.values())
    return conns, raw


@pytest.fixture(scope='module')
def received(demo):
    out, _ = demo
    with open(out / 'received.json', encoding='utf-8') as fh:
        return json.load(fh)


def _bag_messages(bag, topic):
    return [deserialize_message(data, TYPES[topic][1]) for _, data in bag[1][topic]]


def _received_messages(received, topic):
    return [
        deserialize_message(base64.b64decode(m['cdr']), TYPES[topic][1])
        for m in received['topics'][topic]['messages']
    ]


# ---- the run ------------------------------------------------------------------------------
def test_demo_exits_0_writes_its_files_and_ends_the_node(demo, ros_domain, oracle):
    out, proc = demo
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    for name in (
        'summary.txt',
        'planned_path.png',
        'received.json',
        'node.log',
        'bag/metadata.yaml',
    ):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert len(list((out / 'bag').glob('*.mcap'))) == 1
    with open(out / 'planned_path.png', 'rb') as fh:
        assert fh.read(8) == b'\x89PNG\r\n\x1a\n'
    summary = (out / 'summary.txt').read_text()
    assert summary.strip() in proc.stdout
    for word in (
        'length',
        'feasible    true',
        f'iterations  {oracle.history.size - 1}',  # the global search's, to its stall
        'best cost',
        'plan time',
        str(out / 'bag'),
        PATH,
        COST,
        STATUS,
        GOAL,
        f'ROS_DOMAIN_ID {ros_domain}',
    ):
        assert word in summary, word
    assert _planner_nodes_in(ros_domain) == []


def test_a_rerun_replaces_the_old_outputs_and_is_repeatable(demo, bag, tmp_path, oracle):
    """An out dir with an old run in it: the old bag goes, the fixed seed plans the same."""
    out = tmp_path / 'again'
    (out / 'bag').mkdir(parents=True)
    (out / 'bag' / 'stale.mcap').write_bytes(b'old')
    (out / 'summary.txt').write_text('old')
    (out / 'keep.txt').write_text('not from the demo')
    proc, _ = run_demo(out)
    assert proc.returncode == 0, proc.stderr
    assert not (out / 'bag' / 'stale.mcap').exists()
    assert (out / 'summary.txt').read_text() != 'old'
    assert (out / 'keep.txt').read_text() == 'not from the demo'
    with Reader(out / 'bag') as reader:
        counts_ = {c.topic: c.msgcount for c in reader.connections}
        expect = counts(oracle)
        assert {t: counts_[t] for t in expect} == expect and counts_[PLAN_MARKERS] >= 1
        (conn,) = [c for c in reader.connections if c.topic == PATH]
        ((_, _, data),) = list(reader.messages(connections=[conn]))
    again, first = deserialize_message(bytes(data), Path), _bag_messages(bag, PATH)[0]
    assert [p.pose for p in again.poses] == [p.pose for p in first.poses]


def test_an_error_is_explained_and_ends_the_node(ros_domain, tmp_path):
    proc, _ = run_demo(tmp_path, '--timeout', '0')
    assert proc.returncode == 1
    assert 'demo: error: no outcome on /grkoa_planner/status within 0 s' in proc.stderr
    assert 'Traceback' not in proc.stderr
    assert not (tmp_path / 'bag').exists()
    assert _planner_nodes_in(ros_domain) == []


# ---- the bag as rosbag2 -------------------------------------------------------------------
def test_the_bag_is_rosbag2_v9_mcap_with_the_five_topics(demo, bag, received, oracle):
    out, _ = demo
    conns, raw = bag
    with open(out / 'bag' / 'metadata.yaml', encoding='utf-8') as fh:
        meta = yaml.safe_load(fh)['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert set(conns) == set(TYPES)
    for topic, (typename, _) in TYPES.items():
        assert conns[topic].msgtype == typename
        assert conns[topic].ext.serialization_format == 'cdr'
        # The hash the node (or the client, for goal_pose) announced on the ROS graph.
        assert conns[topic].digest == received['topics'][topic]['type_hash']
        assert conns[topic].digest.startswith('RIHS01_')
    counts_ = {topic: len(v) for topic, v in raw.items()}
    expect = counts(oracle)
    assert {t: counts_[t] for t in expect} == expect and 1 <= counts_[PLAN_MARKERS] <= 2
    assert {
        t['topic_metadata']['name']: t['message_count'] for t in meta['topics_with_message_count']
    } == counts_


def test_the_bag_records_each_publishers_offered_qos(bag):
    conns, _ = bag
    expected = {
        PATH: (QosDurability.TRANSIENT_LOCAL, 1),
        COST: (QosDurability.VOLATILE, 100),
        STATUS: (QosDurability.TRANSIENT_LOCAL, 1),
        GOAL: (QosDurability.VOLATILE, 10),
        MARKERS: (QosDurability.TRANSIENT_LOCAL, 1),
        PLAN_MARKERS: (QosDurability.TRANSIENT_LOCAL, 1),
    }
    for topic, (durability, depth) in expected.items():
        (qos,) = conns[topic].ext.offered_qos_profiles
        assert qos.reliability == QosReliability.RELIABLE, topic
        assert qos.durability == durability, topic
        assert (qos.history, qos.depth) == (QosHistory.KEEP_LAST, depth), topic


def test_rosbags_deserialises_every_message(bag):
    conns, raw = bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for topic, records in raw.items():
        for _, data in records:
            msg = typestore.deserialize_cdr(data, conns[topic].msgtype)
            assert type(msg).__msgtype__ == TYPES[topic][0]
    ((_, data),) = raw[PATH]
    ros_path = typestore.deserialize_cdr(data, 'nav_msgs/msg/Path')
    rclpy_path = deserialize_message(data, Path)
    assert [(p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in ros_path.poses] == [
        (p.pose.position.x, p.pose.position.y, p.pose.position.z) for p in rclpy_path.poses
    ]


# ---- the bag against what the client received ---------------------------------------------
def test_the_bag_holds_the_bytes_received_with_their_stamps(bag, received):
    _, raw = bag
    for topic in TYPES:
        arrived = [
            (m['t_ns'], base64.b64decode(m['cdr'])) for m in received['topics'][topic]['messages']
        ]
        assert raw[topic] == arrived and arrived, topic
        assert _bag_messages(bag, topic) == _received_messages(received, topic), topic


def test_a_rosbags_round_trip_gives_the_messages_rclpy_reads(bag):
    conns, raw = bag
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for topic, records in raw.items():
        for k, (_, data) in enumerate(records):
            again = typestore.serialize_cdr(
                typestore.deserialize_cdr(data, conns[topic].msgtype), conns[topic].msgtype
            )
            a, b = (deserialize_message(bytes(d), TYPES[topic][1]) for d in (again, data))
            assert a == b, f'{topic} message {k}: {a} != {b}'


def test_the_goal_in_the_bag_is_the_goal_sent(bag, received):
    (goal,) = _bag_messages(bag, GOAL)
    scenario = Scenario.from_yaml(config_path('complex_forest.yaml'))
    p = goal.pose.position
    assert [p.x, p.y, p.z] == list(scenario.goal) == received['goal']
    assert goal.header.frame_id == scenario.frame_id
    assert goal.pose.orientation.w == 1.0
    assert goal.header.stamp.sec > 0


# ---- the bag against an independent plan ----------------------------------------------------
@pytest.fixture(scope='module')
def oracle(received):
    """plan() in this process with the node's settings: its parameters file and seed."""
    assert received['seed'] == DEFAULT_SEED
    values = default_values()
    values.update(Scenario.from_yaml(received['config']).to_parameters())
    values['planner.seed'] = received['seed']
    settings = settings_from_parameters(values)
    return plan(
        settings.scenario,
        start=settings.scenario.start,
        goal=np.array(received['goal']),
        **settings.plan_arguments(),
    )


def test_the_path_is_the_plan_for_that_seed(bag, oracle, received):
    (path,) = _bag_messages(bag, PATH)
    assert oracle.feasible
    assert path.header.frame_id == 'map'
    assert path.header.stamp.sec > 0
    # Its poses are stamped with the times of the plan's timed trajectory.
    scenario = Scenario.from_yaml(received['config'])
    timed = timed_plan(
        scenario, scenario.start, oracle.waypoints, np.array(received['goal']), oracle.path
    )
    assert path == path_to_msg(oracle.path, 'map', path.header.stamp, times=timed.t)


def test_the_costs_are_the_plans_history(bag, oracle):
    costs = [m.data for m in _bag_messages(bag, COST)]
    # One message after initialisation and each iteration, one after the refinement.
    assert costs == [float(c) for c in oracle.history] + [oracle.cost]
    assert all(b <= a for a, b in zip(costs, costs[1:]))


def test_the_statuses_are_planning_then_succeeded(bag, oracle, received):
    planning, done = [parse_status(m) for m in _bag_messages(bag, STATUS)]
    assert planning['state'] == PLANNING and done['state'] == SUCCEEDED
    assert done['source'] == contract.GOAL_TOPIC and done['feasible'] is True
    # The global search ended at its stall (planner.stall_iterations), in both.
    assert done['iteration'] == len(oracle.history) - 1 < 50
    assert done['best_cost'] == oracle.cost and done['length'] == oracle.length
    assert done['seed'] == DEFAULT_SEED
    assert list(done['goal']) == received['goal']


# ---- the world in the bag ------------------------------------------------------------------
def test_the_bag_shows_the_world_and_the_plan(bag, oracle):
    """A viewer (Foxglove) gets terrain, threats and path from the bag alone."""
    (world,) = _bag_messages(bag, MARKERS)  # sent once: the world did not change
    # The goal's markers, then the plan's (one array when they came within 0.25 s).
    *before, after = _bag_messages(bag, PLAN_MARKERS)
    assert {m.ns for m in world.markers} >= {'terrain', 'bounds', 'threats'}
    for markers in (*before, after):
        assert {m.ns for m in markers.markers} >= {'start', 'goal'}
        assert not {m.ns for m in markers.markers} & {'terrain', 'threats'}
    for markers in (world, *before, after):
        assert all(m.header.frame_id == 'map' for m in markers.markers if m.ns)
    (mesh,) = [m for m in world.markers if m.ns == 'terrain']
    assert len(mesh.points) % 3 == 0 and len(mesh.points) == len(mesh.colors) > 0
    assert sum(m.ns == 'threats' for m in world.markers) == 4
    (points,) = [m for m in after.markers if m.ns == 'waypoints']
    assert np.allclose([[p.x, p.y, p.z] for p in points.points], oracle.waypoints)
    (line,) = [m for m in after.markers if m.ns == 'path']
    assert np.allclose([[p.x, p.y, p.z] for p in line.points], oracle.path)


def test_an_mcap_reader_no_one_here_wrote_reads_the_demo_bag(demo, bag, oracle):
    """The mcap packages (not rosbags, which wrote it) decode every message of the bag."""
    from test_bag_mcap import read_bag

    out, _ = demo
    channels, messages = read_bag(out / 'bag')
    assert set(channels) == set(TYPES)
    for topic, (typename, _) in TYPES.items():
        assert channels[topic][0] == typename
        assert len(messages[topic]) == len(bag[1][topic]), topic
    assert len(messages[COST]) == oracle.history.size + 1 and len(messages[MARKERS]) == 1
    assert len(messages[PLAN_MARKERS]) >= 1
    path = messages[PATH][0][1]
    assert len(path.poses) == 100


def test_a_topic_with_two_publishers_is_refused_naming_both(ros_domain):
    """Before recording, the demo refuses a topic that another node also publishes."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    try:
        a = rclpy.create_node('pub_a', namespace='/one', context=context)
        b = rclpy.create_node('pub_b', namespace='/two', context=context)
        topic = '/test_two_publishers/planned_path'
        for node in (a, b):
            node.create_publisher(Path, topic, contract.PATH_QOS)
        topics = {topic: (Path, contract.PATH_QOS)}
        assert wait_until(lambda: len(a.get_publishers_info_by_topic(topic)) == 2, budget(10))
        with pytest.raises(RecordError, match=r'has 2 publishers, expected 1') as err:
            offered_qos(a, topics)
        assert str(err.value).endswith(': /one/pub_a, /two/pub_b')
        b.destroy_node()
        assert wait_until(lambda: len(a.get_publishers_info_by_topic(topic)) == 1, budget(10))
        ((qos, _),) = offered_qos(a, topics).values()
        assert qos.reliability == contract.PATH_QOS.reliability
    finally:
        rclpy.shutdown(context=context)
