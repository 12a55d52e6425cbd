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
config/planner.rviz and launch/planner.launch.py, checked without RViz or launch_ros.

Neither rviz2 nor launch_ros has a PyPI wheel: the RViz config is read as YAML and checked
against the ROS contract (topics, QoS, tools), its per-namespace copy is built for real,
and the launch file is parsed (ast) for its arguments and the node's parameters.
"""

import ast
import os

from grkoa_msgs_py import contract
from grkoa_planner.apps import rviz_config
import pytest
from rclpy.qos import DurabilityPolicy
import yaml

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RVIZ = os.path.join(REPO, 'config', 'planner.rviz')
LAUNCH = os.path.join(REPO, 'launch', 'planner.launch.py')
DURABILITY = {
    DurabilityPolicy.TRANSIENT_LOCAL: 'Transient Local',
    DurabilityPolicy.VOLATILE: 'Volatile',
}


def resolve(name, namespace=''):
    """Resolve a contract name as a node named contract.NODE_NAME in ``namespace`` does."""
    ns = f'/{namespace.strip("/")}' if namespace.strip('/') else ''
    if name.startswith('/'):
        return name
    if name.startswith('~/'):
        return f'{ns}/{contract.NODE_NAME}/{name[2:]}'
    return f'{ns}/{name}'


def entries(config):
    """Map displays by class (a second one of a class by class:name), tools by class."""
    manager = config['Visualization Manager']
    displays = {}
    for d in manager['Displays']:
        cls = d['Class'].split('/')[-1]
        displays[cls if cls not in displays else f'{cls}:{d["Name"]}'] = d
    tools = {t['Class'].split('/')[-1]: t for t in manager['Tools']}
    return displays, tools


@pytest.fixture(scope='module')
def rviz():
    with open(RVIZ, encoding='utf-8') as fh:
        return yaml.safe_load(fh)


@pytest.mark.parametrize('namespace', ['', 'uav1', '/fleet/uav_2/'])
def test_rviz_shows_the_path_and_the_markers_with_the_latched_qos(rviz, namespace):
    config = rviz_config.namespace_topics(rviz, namespace)
    displays, _ = entries(config)
    for cls, name, qos in (
        ('Path', contract.PATH_TOPIC, contract.PATH_QOS),
        ('MarkerArray', contract.MARKERS_TOPIC, contract.MARKERS_QOS),
        ('MarkerArray:Plan', contract.PLAN_MARKERS_TOPIC, contract.PLAN_MARKERS_QOS),
    ):
        topic = displays[cls]['Topic']
        assert displays[cls]['Enabled'] is True
        assert topic['Value'] == resolve(name, namespace)
        assert topic['Durability Policy'] == DURABILITY[qos.durability]
        assert topic['Reliability Policy'] == 'Reliable'
    assert config['Visualization Manager']['Global Options']['Fixed Frame'] == 'map'


@pytest.mark.parametrize('namespace', ['', 'uav1'])
def test_rviz_has_the_goal_and_pose_estimate_tools_on_the_contract_topics(rviz, namespace):
    _, tools = entries(rviz_config.namespace_topics(rviz, namespace))
    for cls, name, qos in (
        ('SetGoal', contract.GOAL_TOPIC, contract.POSE_QOS),
        ('SetInitialPose', contract.INITIAL_POSE_TOPIC, contract.INITIAL_POSE_QOS),
    ):
        topic = tools[cls]['Topic']
        assert topic['Value'] == resolve(name, namespace)
        # A volatile publisher: the node's volatile subscription matches it.
        assert topic['Durability Policy'] == DURABILITY[qos.durability] == 'Volatile'
        assert topic['Reliability Policy'] == 'Reliable'


def test_the_namespaced_copy_keeps_everything_but_the_topics(rviz, tmp_path):
    path = rviz_config.write_namespaced_config(RVIZ, 'uav1', str(tmp_path))
    assert os.path.dirname(path) == str(tmp_path) and path.endswith('planner_uav1.rviz')
    with open(path, encoding='utf-8') as fh:
        copy = yaml.safe_load(fh)
    assert copy == rviz_config.namespace_topics(rviz, 'uav1')
    assert rviz_config.namespace_topics(copy, '') == copy
    # Only Topic values differ from the original.
    displays, tools = entries(copy)
    base_displays, base_tools = entries(rviz)
    for new, old in ((displays, base_displays), (tools, base_tools)):
        for key in old:
            a, b = dict(new[key]), dict(old[key])
            a.pop('Topic', None), b.pop('Topic', None)
            assert a == b, key
    # No namespace: the installed file itself, untouched.
    assert rviz_config.write_namespaced_config(RVIZ, '', str(tmp_path)) == RVIZ
    assert rviz_config.write_namespaced_config(RVIZ, '/', str(tmp_path)) == RVIZ


def test_global_topics_stay_global_and_plain_string_topics_move():
    config = {
        'Displays': [
            {'Topic': '/scan'},
            {'Topic': {'Value': '/tf'}},
            {'Topic': {'Value': 'relative'}},
            {'Topic': '/diagnostics'},
        ]
    }
    out = rviz_config.namespace_topics(config, 'a/b')
    assert out == {
        'Displays': [
            {'Topic': '/a/b/scan'},
            {'Topic': {'Value': '/tf'}},
            {'Topic': {'Value': 'relative'}},
            {'Topic': '/diagnostics'},
        ]
    }
    assert config['Displays'][0] == {'Topic': '/scan'}  # the input is not changed


@pytest.mark.parametrize('bad', ['1uav', 'uav-1', 'a//b', 'uav 1'])
def test_an_invalid_namespace_is_refused(bad):
    with pytest.raises(ValueError, match='namespace'):
        rviz_config.normalise_namespace(bad)


def _calls(tree, name):
    return [
        n
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name
    ]


def _launch_configuration(node):
    calls = _calls(node, 'LaunchConfiguration') if isinstance(node, ast.AST) else []
    return [c.args[0].value for c in calls]


def test_launch_declares_its_arguments_and_passes_them_to_the_node():
    with open(LAUNCH, encoding='utf-8') as fh:
        tree = ast.parse(fh.read(), LAUNCH)
    declared = {c.args[0].value for c in _calls(tree, 'DeclareLaunchArgument')}
    assert declared == {'namespace', 'params_file', 'use_sim_time', 'rviz', 'autostart'}
    nodes = {
        next(k.value.value for k in c.keywords if k.arg == 'executable'): c
        for c in _calls(tree, 'Node')
    }
    assert set(nodes) == {'planner', 'rviz2'}
    planner = {k.arg: k.value for k in nodes['planner'].keywords}
    assert planner['name'].value == contract.NODE_NAME
    assert _launch_configuration(planner['namespace']) == ['namespace']
    params = planner['parameters']
    assert _launch_configuration(params.elts[0]) == ['params_file']
    overrides = {k.value: v for k, v in zip(params.elts[1].keys, params.elts[1].values)}
    assert _launch_configuration(overrides['use_sim_time']) == ['use_sim_time']
    assert _launch_configuration(overrides['autostart']) == ['autostart']
    assert isinstance(overrides['require_scenario'], ast.Constant)
    assert overrides['require_scenario'].value is True
    # RViz: only with rviz:=true, in the namespace, with the namespaced config.
    rviz = {k.arg: k.value for k in nodes['rviz2'].keywords}
    assert isinstance(rviz['namespace'], ast.Name) and rviz['namespace'].id == 'namespace'
    opaque = _calls(tree, 'OpaqueFunction')
    assert len(opaque) == 1
    condition = next(k.value for k in opaque[0].keywords if k.arg == 'condition')
    assert _launch_configuration(condition) == ['rviz']
    assert _calls(tree, 'write_namespaced_config')
