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
The demo's recorder: what arrives on some topics, as serialised bytes, into a rosbag2 bag.

- ``Recorder``: raw subscriptions (``raw=True``, as ``ros2 bag record`` does) on a node;
  each message is kept as the CDR bytes that arrived, with its receive time. Nothing is
  deserialised or converted.
- ``offered_qos``: the QoS profile and type hash each topic's publisher offers on the graph.
- ``write_bag``: a rosbag2 bag (version 9, MCAP storage) of the recorded bytes, written with
  ``rosbags``, with the offered QoS of each publisher; ``write_received``: the same bytes as
  JSON (base64), so the bag can be checked against what arrived.
"""

import base64
import json
import threading
import time
from typing import Dict, List, Mapping, Optional, Tuple

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

Record = Tuple[int, bytes]  # (receive time in ns since the epoch, CDR bytes)


class RecordError(RuntimeError):
    """The graph does not look as the recording expects (a publisher missing or extra)."""


def type_name(cls) -> str:
    """'nav_msgs/msg/Path' for nav_msgs.msg.Path: the name rosbag2 stores."""
    package, kind = cls.__module__.split('.')[:2]
    return f'{package}/{kind}/{cls.__name__}'


class Recorder:
    """
    Record ``topics`` (topic -> (message class, QoS profile)) on ``node`` as raw bytes.

    Messages that arrive before ``start()`` are dropped, except the last one of each topic
    in ``keep_latched``: a latched publisher (transient local) sends its last message when
    the subscription matches, before the recording starts, and a bag viewer needs it (the
    world's markers). ``records()`` is a snapshot.
    """

    def __init__(self, node, topics: Mapping[str, tuple], keep_latched=()):
        self.node = node
        self.topics = dict(topics)
        self._lock = threading.Lock()
        self._recording = False
        self._keep_latched = frozenset(keep_latched)
        self._latched: Dict[str, Record] = {}
        self._records: Dict[str, List[Record]] = {topic: [] for topic in self.topics}
        self.subscriptions = {
            topic: node.create_subscription(cls, topic, self._keeper(topic), qos, raw=True)
            for topic, (cls, qos) in self.topics.items()
        }

    def _keeper(self, topic: str):
        def keep(data: bytes) -> None:
            t = time.time_ns()
            with self._lock:
                if self._recording:
                    self._records[topic].append((t, bytes(data)))
                elif topic in self._keep_latched:
                    self._latched[topic] = (t, bytes(data))

        return keep

    def matched(self) -> bool:
        """Every topic has a publisher that this side knows of."""
        return all(s.get_publisher_count() > 0 for s in self.subscriptions.values())

    def start(self) -> None:
        with self._lock:
            for topic, record in self._latched.items():
                self._records[topic].append(record)
            self._recording = True

    def count(self, topic: str) -> int:
        with self._lock:
            return len(self._records[topic])

    def records(self) -> Dict[str, List[Record]]:
        with self._lock:
            return {topic: list(rows) for topic, rows in self._records.items()}


def offered_qos(node, topics, own: Optional[str] = None) -> dict:
    """
    Map topic -> (QoSProfile offered on the graph, type hash) of its one publisher.

    On ``own`` only publishers of ``node`` itself count (others, e.g. RViz, may publish
    there too). The reliability and durability must be those of the profile in ``topics``.
    """
    out = {}
    for topic, (_, declared) in topics.items():
        infos = node.get_publishers_info_by_topic(topic)
        if topic == own:
            infos = [i for i in infos if i.node_name == node.get_name()]
        if len(infos) != 1:
            nodes = ', '.join(
                sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos)
            )
            raise RecordError(
                f'{topic} has {len(infos)} publishers, expected 1 (another '
                f'planner in this ROS domain?): {nodes or "none"}'
            )
        qos = infos[0].qos_profile
        if (qos.reliability, qos.durability) != (declared.reliability, declared.durability):
            raise RecordError(
                f'{topic} is offered {qos.reliability.name} / '
                f'{qos.durability.name}; the contract says '
                f'{declared.reliability.name} / {declared.durability.name}'
            )
        out[topic] = (qos, str(infos[0].topic_type_hash))
    return out


def to_rosbags_qos(profile, depth: int) -> Qos:
    """
    Convert an rclpy QoSProfile (as the graph reports it) to a keep-last rosbags Qos.

    DDS discovery carries neither history nor depth (the graph says UNKNOWN, 0), so they
    come from the publisher's declared profile (grkoa_msgs_py.contract).
    """

    def duration(d):
        ns = d.nanoseconds
        return QosTime(sec=ns // 10**9, nsec=ns % 10**9)

    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=int(depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=duration(profile.deadline),
        lifespan=duration(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def write_bag(path, topics, records, offered) -> Dict[str, int]:
    """
    Write ``records`` (topic -> [(t_ns, CDR bytes)]) as a rosbag2 v9 MCAP bag.

    ``topics``: topic -> (message class, declared QoS); ``offered``: from ``offered_qos``.
    Messages go in receive-time order, as they arrived. Returns topic -> message count.
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    rows = sorted((t, topic, data) for topic, msgs in records.items() for t, data in msgs)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for topic, (cls, declared) in topics.items():
            qos = to_rosbags_qos(offered[topic][0], declared.depth)
            connections[topic] = writer.add_connection(
                topic, type_name(cls), typestore=typestore, offered_qos_profiles=[qos]
            )
        for t, topic, data in rows:
            writer.write(connections[topic], t, data)
    return {topic: len(records[topic]) for topic in topics}


def write_received(path, topics, records, offered, meta) -> None:
    """received.json: ``meta``, then per topic its type, type hash and each message's CDR."""
    doc = dict(
        meta,
        topics={
            topic: {
                'type': type_name(cls),
                'type_hash': offered[topic][1],
                'messages': [
                    {'t_ns': t, 'cdr': base64.b64encode(data).decode('ascii')}
                    for t, data in records[topic]
                ],
            }
            for topic, (cls, _) in topics.items()
        },
    )
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(doc, fh, indent=1)
