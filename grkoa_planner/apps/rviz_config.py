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
The RViz configuration of a planner in a namespace: ``config/planner.rviz`` rewritten.

``config/planner.rviz`` names the topics of a planner without a namespace, absolutely
(``/planned_path``, ``/grkoa_planner/markers``, ``/goal_pose``, ``/initialpose``), so that
``rviz2 -d planner.rviz`` shows it as is. For a planner in namespace ``uav1`` the launch
file writes a copy in which every such topic is ``/uav1/...``: one RViz per UAV, whose
"2D Goal Pose" and "2D Pose Estimate" reach that UAV only. Topics that stay global in a
namespaced system (``/tf``, ``/tf_static``, ``/clock``, ``/diagnostics``, ...) are kept.

Plain YAML in and out; no ROS import (the launch file and the tests use it alike).
"""

import os
import re
import tempfile
from typing import Any

# Topics that are shared by the whole system, whatever the namespace of the planner.
GLOBAL_TOPICS = frozenset(
    {'/tf', '/tf_static', '/clock', '/diagnostics', '/rosout', '/parameter_events'}
)
_NAMESPACE = re.compile(r'^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$')


def normalise_namespace(namespace: str) -> str:
    """Return ``namespace`` as '/a/b' ('' for none); ValueError when it is not a ROS name."""
    ns = str(namespace).strip().strip('/')
    if not ns:
        return ''
    if not _NAMESPACE.match(ns):
        raise ValueError(
            f'namespace={namespace!r} is not a valid ROS namespace (letters, '
            'digits and _, in /-separated parts that do not start with a digit)'
        )
    return '/' + ns


def _prefix(topic: Any, ns: str) -> Any:
    if isinstance(topic, str) and topic.startswith('/') and topic not in GLOBAL_TOPICS:
        return ns + topic
    return topic


def namespace_topics(config: Any, namespace: str) -> Any:
    """
    Return a copy of a parsed RViz config with its absolute topics moved into ``namespace``.

    Every ``Topic`` entry is rewritten, in displays and tools alike, whether it is a plain
    string or a mapping with a ``Value`` (RViz 2's form, next to its QoS settings).
    """
    ns = normalise_namespace(namespace)

    def walk(node):
        if isinstance(node, dict):
            out = {}
            for key, value in node.items():
                if key == 'Topic' and isinstance(value, dict):
                    value = dict(value, Value=_prefix(value.get('Value'), ns))
                elif key == 'Topic':
                    value = _prefix(value, ns)
                out[key] = walk(value)
            return out
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    return walk(config) if ns else config


def namespaced_config_text(text: str, namespace: str) -> str:
    """Rewrite the text of an RViz config for ``namespace`` (the text itself for none)."""
    import yaml  # deferred: only rewriting needs it

    if not normalise_namespace(namespace):
        return text
    config = namespace_topics(yaml.safe_load(text), namespace)
    return yaml.safe_dump(config, default_flow_style=False, sort_keys=False)


def write_namespaced_config(source: str, namespace: str, directory: str = '') -> str:
    """
    Return the path of an RViz config for ``namespace``: ``source`` itself for none.

    Otherwise writes ``planner_<ns>.rviz`` (the namespace's '/' as '_') into ``directory``
    (default: a new temporary directory) and returns its path.
    """
    ns = normalise_namespace(namespace)
    if not ns:
        return source
    with open(source, 'r', encoding='utf-8') as fh:
        text = namespaced_config_text(fh.read(), ns)
    directory = directory or tempfile.mkdtemp(prefix='grkoa_rviz_')
    stem = os.path.splitext(os.path.basename(source))[0]
    path = os.path.join(directory, f'{stem}_{ns.strip("/").replace("/", "_")}.rviz')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(text)
    return path
