"""The resolution ``ros2 run bendpath_ros <exe>`` performs, proven without the ros2 CLI.

``ros2 run`` finds the package prefix through the ament index on ``AMENT_PREFIX_PATH`` and
executes ``<prefix>/lib/bendpath_ros/<exe>``.  These tests do the same with
``ament_index_python`` for three installs: the ``pip install .`` that ``make`` did into
``.venv``, a fresh ``pip install . --prefix`` into a temporary prefix, and a ``colcon build``
of the package in a temporary workspace (sourced through its ``setup.sh``).  Each executable
must start with ``--ros-args``, join the ROS graph under the remapped name, and exit with
status 0 on SIGINT.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

REPO = Path(__file__).resolve().parents[1]
EXECUTABLES = ('perceive', 'advise')
DOMAIN_ID = 11
PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'bendpath_ros', 'resource',
                 'config', 'launch', 'scripts')


def ros_env(tmp_path: Path, **extra: str) -> dict[str, str]:
    """Environment of a child process: loopback only, a domain id of this file's own."""
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(DOMAIN_ID),
               ROS_LOG_DIR=str(tmp_path / 'ros_log'), PYTHONUNBUFFERED='1')
    env['PATH'] = f'{Path(sys.executable).parent}{os.pathsep}{env.get("PATH", "")}'
    env.pop('PYTHONPATH', None)
    env.update(extra)
    return env


def resolve_prefix(env: dict[str, str]) -> Path:
    """Ask ament_index_python, in a child with ``env``, for the package prefix."""
    code = ('from ament_index_python.packages import get_package_prefix;'
            "print(get_package_prefix('bendpath_ros'))")
    out = subprocess.run([sys.executable, '-c', code], env=env, check=True,
                         capture_output=True, text=True, timeout=60)
    return Path(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope='module')
def graph_probe():
    """Yield a node of the test process, in its own context, to watch the ROS graph."""
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    node = Node('packaging_probe', context=context)
    yield node
    node.destroy_node()
    rclpy.shutdown(context=context)


def wait_for_node(probe: Node, name: str, proc: subprocess.Popen, timeout: float = 30.0):
    """Wait until ``name`` is in the graph; fail early if the process died."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f'{name} exited with {proc.returncode} before joining the graph:\n'
                        f'{out}\n{err}')
        if name in probe.get_node_names():
            return
        time.sleep(0.1)
    pytest.fail(f'{name} did not appear in the ROS graph within {timeout} s')


def check_executables(prefix: Path, env: dict[str, str], probe: Node, tag: str) -> None:
    """Each executable exists, is executable, starts with --ros-args and stops on SIGINT."""
    for exe in EXECUTABLES:
        path = prefix / 'lib' / 'bendpath_ros' / exe
        assert path.is_file(), f'{path} missing'
        assert os.access(path, os.X_OK), f'{path} is not executable'
        node_name = f'{tag}_{exe}'
        proc = subprocess.Popen(
            [str(path), '--ros-args', '-r', f'__node:={node_name}',
             '-p', 'use_sim_time:=false', '--log-level', 'warn'],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            wait_for_node(probe, node_name, proc)
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 0, f'{exe} exited with {proc.returncode}:\n{out}\n{err}'


def check_share(prefix: Path) -> None:
    """Check that the ament marker, package.xml, config/ and launch/ are under share/."""
    share = prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'bendpath_ros').is_file()
    assert (share / 'bendpath_ros' / 'package.xml').is_file()
    for name in ('perceive.yaml', 'advise.yaml'):
        assert (share / 'bendpath_ros' / 'config' / name).is_file()
    assert (share / 'bendpath_ros' / 'launch' / 'bendpath.launch.py').is_file()


def test_pip_install_in_venv_resolves(tmp_path, graph_probe):
    """The ``pip install .`` that ``make`` performs into ``.venv``.

    A venv is not a sourced ROS workspace: its prefix goes on ``AMENT_PREFIX_PATH`` the way
    ``.venv/bin/activate`` (extended by the Makefile) puts it there.
    """
    env = ros_env(tmp_path, AMENT_PREFIX_PATH=sys.prefix)
    prefix = resolve_prefix(env)
    assert prefix.resolve() == Path(sys.prefix).resolve()
    check_share(prefix)
    check_executables(prefix, env, graph_probe, 'venv')


def copy_package(dest: Path) -> Path:
    """Copy the package's files (not build leftovers) to ``dest``, as a checkout has them."""
    dest.mkdir(parents=True)
    for name in PACKAGE_FILES:
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, dest / name,
                            ignore=shutil.ignore_patterns('__pycache__', '*.pyc'))
        else:
            shutil.copy2(source, dest / name)
    return dest


def test_pip_install_into_prefix_resolves(tmp_path, graph_probe):
    """A fresh ``pip install .`` into an empty temporary prefix.

    ``--ignore-installed`` keeps pip from uninstalling the copy already in ``.venv``.
    """
    source = copy_package(tmp_path / 'src')
    prefix = tmp_path / 'prefix'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '-q', '--no-deps',
                    '--ignore-installed', '--no-build-isolation', '--prefix', str(prefix), '.'],
                   check=True, timeout=300, env=ros_env(tmp_path), cwd=source)
    site = sysconfig.get_path('purelib', vars={'base': str(prefix)})
    env = ros_env(tmp_path, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=site)
    assert resolve_prefix(env) == prefix
    check_share(prefix)
    check_executables(prefix, env, graph_probe, 'prefix')


def test_colcon_build_resolves(tmp_path, graph_probe):
    """``colcon build`` in a temporary workspace, then the workspace's ``setup.sh``."""
    colcon = Path(sys.executable).parent / 'colcon'
    assert colcon.is_file(), 'colcon is a test dependency (requirements-test.txt)'
    copy_package(tmp_path / 'ws' / 'src' / 'bendpath_ros')
    ws = tmp_path / 'ws'
    build = subprocess.run([str(colcon), 'build', '--base-paths', 'src'], cwd=ws,
                           env=ros_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = ws / 'install' / 'bendpath_ros'
    # What a user gets after `. install/setup.sh`: the environment the workspace exports.
    sourced = subprocess.run(['sh', '-c', '. install/setup.sh && env'], cwd=ws,
                             env=ros_env(tmp_path), capture_output=True, text=True,
                             check=True, timeout=60)
    env = dict(line.split('=', 1) for line in sourced.stdout.splitlines() if '=' in line)
    assert resolve_prefix(env) == prefix
    check_share(prefix)
    check_executables(prefix, env, graph_probe, 'colcon')
