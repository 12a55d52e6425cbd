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
The bags the demo writes (rosbags, MCAP storage) read back with a reader no one here wrote.

``mcap`` (Foxglove's MCAP library) and ``mcap-ros2-support`` (its ROS 2 CDR decoder, which
decodes from the message definitions stored in the bag, not from any ROS install) open the
bag as a viewer such as Foxglove does. The ``bag`` fixture records one here from a few
messages, a MarkerArray of the world included, through ``write_bag`` as the demo does;
``read_bag`` works on any rosbag2 MCAP bag, e.g. the demo's own.
"""

import glob
import os

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from grkoa_msgs_py import contract
from grkoa_msgs_py.convert import path_to_msg, status_msg
from grkoa_msgs_py.markers import NS_TERRAIN, scenario_markers
from grkoa_planner.apps.demo.bag import write_bag
from grkoa_planner.resources import config_path
from grkoa_planner.world.scenario import Scenario
from nav_msgs.msg import Path
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray
import yaml

_INSTALL = "pip install -e '.[test]' (bash run.sh setup does)"
mcap_reader = pytest.importorskip('mcap.reader', reason=f'mcap is a test dependency: {_INSTALL}')
mcap_ros2_decoder = pytest.importorskip(
    'mcap_ros2.decoder', reason=f'mcap-ros2-support is a test dependency: {_INSTALL}'
)

MARKERS = '/grkoa_planner/markers'
PATH = '/planned_path'
STATUS = '/grkoa_planner/status'
COST = '/grkoa_planner/cost'


def read_bag(bag_dir):
    """
    Read a rosbag2 MCAP bag with mcap + mcap-ros2-support only.

    Returns (channels, messages): topic -> (schema name, message encoding, channel
    metadata) and topic -> [(log time ns, decoded message)], in file order.
    """
    files = sorted(glob.glob(os.path.join(str(bag_dir), '*.mcap')))
    assert files, f'no .mcap file in {bag_dir}'
    channels, messages = {}, {}
    for name in files:
        with open(name, 'rb') as fh:
            reader = mcap_reader.make_reader(
                fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()]
            )
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                channels[channel.topic] = (
                    schema.name,
                    channel.message_encoding,
                    dict(channel.metadata),
                )
                messages.setdefault(channel.topic, []).append((message.log_time, decoded))
    return channels, messages


@pytest.fixture(scope='module')
def scenario():
    return Scenario.from_yaml(config_path('complex_forest.yaml'))


@pytest.fixture(scope='module')
def bag(tmp_path_factory, scenario):
    """Record a bag as the demo does; (bag directory, topic -> [(t_ns, rclpy message)])."""
    stamp = Time(sec=5, nanosec=6)
    line = np.linspace(scenario.start, scenario.goal, 20)
    topics = {
        MARKERS: ('visualization_msgs/msg/MarkerArray', MarkerArray, contract.MARKERS_QOS),
        PATH: ('nav_msgs/msg/Path', Path, contract.PATH_QOS),
        STATUS: ('diagnostic_msgs/msg/DiagnosticStatus', DiagnosticStatus, contract.STATUS_QOS),
        COST: ('std_msgs/msg/Float64', Float64, contract.COST_QOS),
    }
    received = {
        MARKERS: [
            (1_000, scenario_markers(scenario, stamp=stamp)),
            (5_000, scenario_markers(scenario, waypoints=line[5:15:5], path=line, stamp=stamp)),
        ],
        PATH: [(4_000, path_to_msg(line, scenario.frame_id, stamp))],
        STATUS: [
            (2_000, status_msg('planning', '', request_id=1)),
            (4_500, status_msg('succeeded', '', request_id=1, length=123.5)),
        ],
        COST: [(3_000 + i, Float64(data=100.0 - i)) for i in range(3)],
    }
    # What the graph reported, as the demo passes it: the declared profiles serve here.
    offered = {topic: (qos, 'RIHS01_0') for topic, (_, _, qos) in topics.items()}
    path = tmp_path_factory.mktemp('bag') / 'bag'
    records = {
        topic: [(t, serialize_message(m)) for t, m in msgs] for topic, msgs in received.items()
    }
    counts = write_bag(
        str(path), {t: (cls, qos) for t, (_, cls, qos) in topics.items()}, records, offered
    )
    assert counts == {topic: len(msgs) for topic, msgs in received.items()}
    return path, received


def xyz(points):
    return np.array([[p.x, p.y, p.z] for p in points])


def test_mcap_lists_every_topic_with_its_ros2_schema_and_qos(bag):
    path, received = bag
    channels, messages = read_bag(path)
    assert set(channels) == set(received)
    assert channels[MARKERS][:2] == ('visualization_msgs/msg/MarkerArray', 'cdr')
    assert channels[PATH][0] == 'nav_msgs/msg/Path'
    for topic in received:
        assert [t for t, _ in messages[topic]] == [t for t, _ in received[topic]]
    # rosbag2's per-channel QoS: the world and the path are latched (transient local),
    # which is what a player needs to offer them to late subscribers again.
    for topic in (MARKERS, PATH):
        (qos,) = yaml.safe_load(channels[topic][2]['offered_qos_profiles'])
        assert (qos['durability'], qos['reliability'], qos['history'], qos['depth']) == (
            'transient_local',
            'reliable',
            'keep_last',
            1,
        )


def test_the_world_markers_decode_to_what_was_built(bag):
    path, received = bag
    _, messages = read_bag(path)
    for (_, decoded), (_, built) in zip(messages[MARKERS], received[MARKERS]):
        assert [(m.ns, m.id, m.type, m.action) for m in decoded.markers] == [
            (m.ns, m.id, m.type, m.action) for m in built.markers
        ]
        assert {m.header.frame_id for m in decoded.markers} == {'map'}
        terrain = next(m for m in decoded.markers if m.ns == NS_TERRAIN)
        built_terrain = next(m for m in built.markers if m.ns == NS_TERRAIN)
        np.testing.assert_array_equal(xyz(terrain.points), xyz(built_terrain.points))
        np.testing.assert_array_equal(
            [[c.r, c.g, c.b, c.a] for c in terrain.colors],
            np.array([[c.r, c.g, c.b, c.a] for c in built_terrain.colors], dtype=np.float32),
        )
        for d, b in zip(decoded.markers, built.markers):
            assert (d.scale.x, d.scale.y, d.scale.z) == (b.scale.x, b.scale.y, b.scale.z)
            assert (d.pose.position.x, d.pose.position.y, d.pose.position.z) == (
                b.pose.position.x,
                b.pose.position.y,
                b.pose.position.z,
            )
            assert d.text == b.text
    last = messages[MARKERS][-1][1]
    assert {m.ns for m in last.markers} >= {'waypoints', 'path'}


def test_path_status_and_cost_decode(bag):
    path, received = bag
    _, messages = read_bag(path)
    ((_, decoded),) = messages[PATH]
    np.testing.assert_array_equal(
        [[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in decoded.poses],
        [
            [p.pose.position.x, p.pose.position.y, p.pose.position.z]
            for p in received[PATH][0][1].poses
        ],
    )
    assert decoded.header.frame_id == 'map' and decoded.header.stamp.sec == 5
    states = [{kv.key: kv.value for kv in m.values}['state'] for _, m in messages[STATUS]]
    assert states == ['planning', 'succeeded']
    assert [m.data for _, m in messages[COST]] == [100.0, 99.0, 98.0]
