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
The ROS way of installing: ``colcon build`` in a workspace, then the installed executable.

The repository is copied to ``<tmp>/src/grkoa_planner`` and built with colcon from PyPI
(colcon-core, colcon-ros, colcon-python-setup-py; setuptools < 80) by the README's
command, as on a ROS 2 Jazzy machine. colcon-ros builds the ament_python package with no
ROS install: it reads package.xml with catkin_pkg and runs setup.py. ``grkoa_interfaces``
(an ament_cmake package, as it is) is built by colcon-cmake with the venv's ROS wheels as
the underlay, where a ROS install would have /opt/ros/jazzy (the venv's copies of the
wheels' CMake files fixed by tools/build_interfaces.py, which bash run.sh ran). The install
space is then entered as ``source install/setup.sh`` does, and the installed ``planner`` is
started and must answer ``~/get_plan`` and a ``~/plan_path`` goal, and exit 0 on SIGINT.
"""

import ast
import os
import shutil
import signal
import subprocess
import sys
import sysconfig

from grkoa_planner.ros.client import PlannerClient, pose, READY_TIMEOUT
from grkoa_planner.ros.launching import domain_environment, NodeProcess, wait_until
import pytest

pytestmark = pytest.mark.ros

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = 'grkoa_planner'
INTERFACES = 'grkoa_interfaces'
# What a clone would not hold: environments, colcon's spaces, outputs, caches.
SKIP_TOP = {'.venv', 'build', 'install', 'log', 'out', '.git', '.pytest_cache'}
BUILD_TIMEOUT = 600


def _ignore(directory, names):
    skip = {n for n in names if n == '__pycache__' or n.endswith('.egg-info')}
    if os.path.samefile(directory, REPO):
        skip |= SKIP_TOP & set(names)
    return skip


def _colcon():
    colcon = shutil.which('colcon', path=os.path.dirname(sys.executable))
    if colcon is None:
        pytest.fail(
            f'colcon is not installed beside {sys.executable}: run '
            f"{sys.executable} -m pip install -e '.[test]' (bash run.sh does)"
        )
    return colcon


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    """Build a colcon workspace with the repository in src/; (root, build result)."""
    ws = tmp_path_factory.mktemp('ws')
    shutil.copytree(REPO, ws / 'src' / PKG, ignore=_ignore, symlinks=True)
    # COLCON_HOME: no user defaults (~/.colcon) may change the build. The venv is the
    # underlay: what `source /opt/ros/jazzy/setup.bash` would set, for CMake and ament.
    env = dict(
        os.environ,
        COLCON_HOME=str(ws / '.colcon'),
        AMENT_PREFIX_PATH=sys.prefix,
        CMAKE_PREFIX_PATH=sys.prefix,
        PATH=os.pathsep.join((os.path.dirname(sys.executable), os.environ['PATH'])),
    )
    env.pop('COLCON_DEFAULTS_FILE', None)
    # The README's command: colcon does not look inside a package for more packages.
    build = subprocess.run(
        [
            _colcon(),
            'build',
            '--base-paths',
            'src',
            f'src/{PKG}/{INTERFACES}',
            '--event-handlers',
            'console_direct+',
        ],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=BUILD_TIMEOUT,
        stdin=subprocess.DEVNULL,
    )
    print(build.stdout[-3000:], build.stderr, sep='\n')
    return ws, build


@pytest.fixture(scope='module')
def install_env(workspace):
    """
    Return os.environ as ``. install/setup.sh`` leaves it.

    POSIX sh: ``install/setup.bash`` needs colcon-bash, which sources the same hooks.
    """
    ws, build = workspace
    assert build.returncode == 0, build.stderr
    env = dict(os.environ, COLCON_HOME=str(ws / '.colcon'))
    dump = subprocess.run(
        ['sh', '-c', '. ./install/setup.sh && env -0'],
        cwd=ws,
        env=env,
        capture_output=True,
        timeout=60,
        check=True,
    )
    return dict(entry.split('=', 1) for entry in dump.stdout.decode().split('\0') if entry)


def test_colcon_builds_the_repository_as_an_ament_python_package(workspace):
    ws, build = workspace
    assert build.returncode == 0, build.stderr
    assert f'Finished <<< {PKG}' in build.stdout
    assert 'Traceback' not in build.stderr
    # colcon-ros took it as ros.ament_python (package.xml), not as a plain setup.py
    # package: only its build task writes the AMENT_PREFIX_PATH hook.
    hooks = ws / 'install' / PKG / 'share' / PKG / 'hook'
    assert (
        hooks / 'ament_prefix_path.dsv'
    ).read_text().strip() == 'prepend-non-duplicate;AMENT_PREFIX_PATH;'


def test_colcon_builds_grkoa_interfaces_as_it_is_before_the_planner(workspace):
    ws, build = workspace
    assert build.returncode == 0, build.stderr
    assert f'Finished <<< {INTERFACES}' in build.stdout
    # package.xml's exec_depend orders it first.
    assert build.stdout.index(f'Finished <<< {INTERFACES}') < build.stdout.index(
        f'Starting >>> {PKG}'
    )
    prefix = ws / 'install' / INTERFACES
    site = prefix / os.path.relpath(sysconfig.get_path('purelib'), sys.prefix)
    assert (site / INTERFACES / 'action' / '_plan_path.py').is_file()
    assert (prefix / 'share' / INTERFACES / 'action' / 'PlanPath.action').is_file()
    assert (
        prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / INTERFACES
    ).is_file()


def test_the_install_space_has_the_executable_index_marker_and_share_files(workspace):
    ws, build = workspace
    assert build.returncode == 0, build.stderr
    prefix = ws / 'install' / PKG
    planner = prefix / 'lib' / PKG / 'planner'
    assert planner.is_file() and os.access(planner, os.X_OK)
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).is_file()
    share = prefix / 'share' / PKG
    assert (share / 'package.xml').read_bytes() == open(
        os.path.join(REPO, 'package.xml'), 'rb'
    ).read()
    configs = {p.name for p in (share / 'config').iterdir()}
    assert configs >= {'complex_forest.yaml', 'simple_forest.yaml', 'planner.rviz'}
    launch = share / 'launch' / 'planner.launch.py'
    tree = ast.parse(launch.read_text(), str(launch))  # launch_ros has no PyPI wheel
    assert 'generate_launch_description' in {
        f.name for f in tree.body if isinstance(f, ast.FunctionDef)
    }
    site = prefix / os.path.relpath(sysconfig.get_path('purelib'), sys.prefix)
    for module in (
        'grkoa_planner/ros/node.py',
        'grkoa_planner/apps/demo/run.py',
        'grkoa_msgs_py/contract.py',
    ):
        assert (site / module).is_file(), module


def test_setup_sh_puts_the_install_space_first(workspace, install_env, tmp_path):
    ws, _ = workspace
    prefix = str(ws / 'install' / PKG)
    assert install_env['AMENT_PREFIX_PATH'].split(os.pathsep)[0] == prefix
    probe = subprocess.run(
        [
            sys.executable,
            '-c',
            'import grkoa_planner.node, grkoa_msgs_py.contract\n'
            'import grkoa_interfaces.action\n'
            'from grkoa_planner.resources import config_path\n'
            'print(grkoa_planner.node.__file__); print(grkoa_msgs_py.contract.__file__)\n'
            'print(config_path()); print(grkoa_interfaces.action.__file__)',
        ],
        env=install_env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    files = probe.stdout.split()
    assert len(files) == 4 and all(f.startswith(prefix + os.sep) for f in files[:3]), files
    assert files[3].startswith(str(ws / 'install' / INTERFACES) + os.sep), files
    # The config is found through the ament index, in the install's share/.
    assert files[2] == os.path.join(prefix, 'share', PKG, 'config', 'complex_forest.yaml')


def test_the_installed_planner_answers_get_plan_and_exits_0_on_sigint(
    workspace, install_env, ros_domain, tmp_path
):
    ws, _ = workspace
    prefix = ws / 'install' / PKG
    params = prefix / 'share' / PKG / 'config' / 'complex_forest.yaml'
    log_path = tmp_path / 'planner.log'
    env = dict(install_env, **domain_environment(ros_domain))
    node = NodeProcess(
        ['--params-file', str(params), '-p', 'planner.seed:=3'],
        log_path=str(log_path),
        env=env,
        command=[str(prefix / 'lib' / PKG / 'planner')],
    )
    client = PlannerClient(ros_domain, name='grkoa_colcon_client')
    try:
        assert client.wait_for_planner(READY_TIMEOUT), node.log()
        path = client.get_plan(None, None)  # the node's default start and goal
        assert len(path.poses) == 100 and path.header.frame_id == 'map'
        first, last = path.poses[0].pose.position, path.poses[-1].pose.position
        assert (first.x, first.y, first.z) == pytest.approx((10.0, 10.0, 50.0))
        assert (last.x, last.y, last.z) == pytest.approx((94.0, 89.0, 150.0))
        # ~/plan_path, served with the workspace's grkoa_interfaces.
        from action_msgs.msg import GoalStatus
        from grkoa_msgs_py import contract
        from rclpy.action import ActionClient
        from grkoa_interfaces.action import PlanPath

        action = ActionClient(client.node, PlanPath, client.name(contract.PLAN_PATH_ACTION))
        assert action.wait_for_server(timeout_sec=READY_TIMEOUT), node.log()
        with client.paused():  # ros2/rclpy#1123: see PlannerClient.paused
            sent = action.send_goal_async(PlanPath.Goal(goal=pose((94.0, 89.0, 150.0))))
        assert wait_until(sent.done, 30.0) and sent.result().accepted
        with client.paused():
            result = sent.result().get_result_async()
        assert wait_until(result.done, 60.0), node.log()
        assert result.result().status == GoalStatus.STATUS_SUCCEEDED
        assert len(result.result().result.path.poses) == 100
        action.destroy()
        node.signal(signal.SIGINT)
        assert node.wait(10) == 0, node.log()
    finally:
        client.close()
        node.stop()
    log = log_path.read_text()
    assert 'Traceback' not in log, log
    assert 'ready:' in log
