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

"""The folder listing is the architecture: the core imports no ROS, the repo stands alone."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = os.path.join(ROOT, 'grkoa_planner')
# The parts of grkoa_planner that may import ROS; everything else is the core.
ROS_SIDE = ('ros', os.path.join('apps', 'demo'), 'node.py')
ALGORITHMS = 'ALGORITHMS' + '.md'

# Run in a fresh interpreter where any ROS module (or a message package) cannot be imported.
BLOCKER = r"""
import importlib, importlib.abc, sys
ROS = ('rclpy', 'rcl_interfaces', 'rosidl', 'rmw', 'builtin_interfaces', 'std_msgs',
       'geometry_msgs', 'nav_msgs', 'diagnostic_msgs', 'visualization_msgs',
       'trajectory_msgs', 'rosbags',
       'ament_index_python', 'launch', 'grkoa_msgs_py')


class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ROS or name.split('.')[0].endswith('_msgs'):
            raise ImportError(f'{name} is a ROS module: the core must not import it')
        return None


sys.meta_path.insert(0, Block())
for module in sys.argv[1:]:
    importlib.import_module(module)
print('imported', len(sys.argv) - 1)
"""


def core_modules():
    """Every module of grkoa_planner outside the ROS side, as dotted names."""
    names = []
    for folder, dirs, files in os.walk(PACKAGE):
        rel = os.path.relpath(folder, PACKAGE)
        if any(rel == side or rel.startswith(side + os.sep) for side in ROS_SIDE):
            continue
        dirs[:] = [d for d in dirs if d != '__pycache__']
        for f in sorted(files):
            if not f.endswith('.py') or (rel == '.' and f in ROS_SIDE):
                continue
            parts = ['grkoa_planner'] + ([] if rel == '.' else rel.split(os.sep))
            if f != '__init__.py':
                parts.append(f[:-3])
            names.append('.'.join(parts))
    return names


def test_every_core_module_imports_without_ros():
    modules = core_modules()
    assert {
        'grkoa_planner.planning.planner',
        'grkoa_planner.settings',
        'grkoa_planner.path.cost',
        'grkoa_planner.apps.experiment.run',
        'grkoa_planner.planning.optimizers.grkoa',
    } <= set(modules)
    proc = subprocess.run(
        [sys.executable, '-c', BLOCKER, *modules],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip() == f'imported {len(modules)}'


def test_the_blocker_does_block_ros():
    # The check above could not fail if the blocker let rclpy through.
    proc = subprocess.run(
        [sys.executable, '-c', BLOCKER, 'grkoa_planner.ros.node'],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0 and 'is a ROS module' in proc.stderr


def _tracked_files():
    try:
        out = subprocess.run(
            ['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True, timeout=60
        )
    except OSError:
        return None
    return out.stdout.split() if out.returncode == 0 else None


def test_nothing_points_to_files_outside_the_repository():
    files = _tracked_files()
    if files is None:
        pytest.skip('not a git checkout: the list of tracked files is unknown')
    outside = ('DESIGN' + '.md', 'ROS2' + '_NOTES', 'STYLE' + '.md', '../' + 'shared')
    hits = []
    for rel in files:
        if not rel.endswith(('.py', '.md', '.yaml', '.rviz', '.xml', '.txt', '.cfg', '.sh')):
            continue
        with open(os.path.join(ROOT, rel), encoding='utf-8', errors='replace') as fh:
            for n, line in enumerate(fh, 1):
                if any(word in line for word in outside):
                    hits.append(f'{rel}:{n}: {line.strip()}')
                # The algorithms page exists only as docs/ALGORITHMS.md.
                bare = line.replace('docs/' + ALGORITHMS, '').replace('(' + ALGORITHMS + '#', '')
                if ALGORITHMS in bare and rel != 'docs/' + ALGORITHMS:
                    hits.append(f'{rel}:{n}: {line.strip()}')
    assert not hits, 'references to files outside the repository:\n' + '\n'.join(hits)


# Each layer may import only the layers below it (the top-level modules settings, errors,
# resources and limits are below every layer).
LAYERS = ('world', 'path', 'planning', 'apps')


def _imported_layers(path, layer_parts):
    """Yield (line, layer) for each grkoa_planner layer that the file at path imports."""
    import ast

    with open(path, encoding='utf-8') as fh:
        tree = ast.parse(fh.read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                package = layer_parts[:-1]  # the file's package, relative to grkoa_planner
                base = package[: len(package) - node.level + 1]
                target = base + (node.module.split('.') if node.module else [])
                if not node.module:
                    target = target + [alias.name for alias in node.names][:1]
            elif node.module and node.module.startswith('grkoa_planner.'):
                target = node.module.split('.')[1:]
            else:
                continue
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith('grkoa_planner.')]
            if not names:
                continue
            target = names[0].split('.')[1:]
        else:
            continue
        if target and target[0] in LAYERS + ('ros',):
            yield node.lineno, target[0]


def test_layers_import_only_the_layers_below():
    order = {name: n for n, name in enumerate(LAYERS)}
    order['ros'] = len(LAYERS)  # the node may use every library layer
    order['apps'] = len(LAYERS) + 1  # the demo starts the node
    bad = []
    for layer in LAYERS:
        folder = os.path.join(PACKAGE, layer)
        for parent, dirs, files in os.walk(folder):
            dirs[:] = [d for d in dirs if d != '__pycache__']
            for f in files:
                if not f.endswith('.py'):
                    continue
                rel = os.path.relpath(os.path.join(parent, f), PACKAGE)
                parts = rel[:-3].split(os.sep)
                for line, target in _imported_layers(os.path.join(parent, f), parts):
                    if order[target] > order[layer]:
                        bad.append(f'{rel}:{line} imports {target}/ from {layer}/')
    assert not bad, 'imports against the layering:\n' + '\n'.join(bad)
