"""Helpers of the node tests: node processes over loopback DDS and a probe node to talk to them.

Each test file uses its own ``ROS_DOMAIN_ID``; traffic stays on this machine
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) and logs go to a temporary directory.  Every
wait is for a condition (a match, a message) with a generous deadline, never a fixed
sleep.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

REPO = Path(__file__).resolve().parents[1]


def ros_env(tmp_path: Path, domain: int) -> dict[str, str]:
    """Return the environment of a node process (and set it for the test process)."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(tmp_path / 'ros_log'), OMP_NUM_THREADS='1',
               RCUTILS_COLORIZED_OUTPUT='0', PYTHONUNBUFFERED='1',
               # a node that hangs is sent SIGABRT (NodeProcess.interrupt): its threads'
               # stacks then go to its log
               PYTHONFAULTHANDLER='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOG_DIR'):
        os.environ[key] = env[key]
    return env


class NodeProcess:
    """A node started as ``python -m bendpath_ros.nodes.<exe> --ros-args ...``.

    Every instance is remembered until closed, so that :func:`close_all` (called by
    ``conftest.py`` at the end of the session) leaves no node behind even when a fixture
    failed half-way: a stray node in a test's domain would answer the next run's probes.
    """

    running: list[NodeProcess] = []

    def __init__(self, exe: str, ros_args: list[str], env: dict[str, str], log: Path):
        self.log_path = log
        self._log = log.open('w')
        self.proc = subprocess.Popen(
            [sys.executable, '-m', f'bendpath_ros.nodes.{exe}', '--ros-args', *ros_args],
            env=env, stdout=self._log, stderr=subprocess.STDOUT)
        NodeProcess.running.append(self)

    def alive(self) -> bool:
        """Return True while the process runs."""
        return self.proc.poll() is None

    def output(self) -> str:
        """Return what the process wrote to stdout and stderr so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def interrupt(self, timeout: float = 20.0) -> int:
        """Send SIGINT and return the exit status.

        A node still running after ``timeout`` seconds is sent SIGABRT, which makes the
        interpreter's fault handler write every thread's stack to the log, and the test
        fails with the end of that log (what the node was waiting for).
        """
        if self.alive():
            self.proc.send_signal(signal.SIGINT)
        try:
            try:
                return self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.send_signal(signal.SIGABRT)
                try:
                    self.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    pass
                raise AssertionError(f'the node did not exit within {timeout:.0f} s of '
                                     f'SIGINT; its log ends:\n{self.output()[-6000:]}'
                                     ) from None
        finally:
            self.close()

    def close(self) -> None:
        """Kill the process if it still runs."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        self._log.close()
        if self in NodeProcess.running:
            NodeProcess.running.remove(self)


def close_all() -> None:
    """Kill every node process that a test started and did not close."""
    for process in list(NodeProcess.running):
        process.close()


class Probe:
    """The test's own rclpy node and executor, in its own context."""

    def __init__(self, domain: int, name: str = 'probe') -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], bool], timeout: float, what: str,
                   process: NodeProcess | None = None) -> None:
        """Spin until ``condition()`` holds; fail with ``what`` after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            if process is not None and not process.alive():
                raise AssertionError(f'node died while waiting for {what}:\n'
                                     f'{process.output()}')
            if time.monotonic() > deadline:
                log = process.output() if process is not None else ''
                raise AssertionError(f'timed out after {timeout} s waiting for {what}\n{log}')
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Destroy the node and shut the context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def collect(probe: Probe, msg_type, topic: str, qos=10) -> list:
    """Subscribe ``topic`` and return the list the received messages are appended to."""
    received: list = []
    probe.node.create_subscription(msg_type, topic, received.append, qos)
    return received


def diagnostics_values(array, name_part: str) -> tuple[int, str, dict[str, str]] | None:
    """Return ``(level, message, values)`` of the status whose name contains ``name_part``."""
    for status in array.status:
        if name_part in status.name:
            level = status.level if isinstance(status.level, int) else \
                int.from_bytes(status.level, 'little')
            return level, status.message, {kv.key: kv.value for kv in status.values}
    return None


def set_parameters(probe: Probe, node_name: str, params: dict, timeout: float = 20.0):
    """Set parameters of a remote node through its service; return the SetParametersResults."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    client = probe.node.create_client(SetParameters, f'/{node_name}/set_parameters')
    probe.spin_until(client.service_is_ready, timeout, f'{node_name}/set_parameters')
    request = SetParameters.Request(
        parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in params.items()])
    future = client.call_async(request)
    probe.spin_until(future.done, timeout, 'set_parameters response')
    probe.node.destroy_client(client)
    return future.result().results


def get_parameters(probe: Probe, node_name: str, names: list[str], timeout: float = 20.0):
    """Return the values of remote parameters, in the order of ``names``."""
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python
    client = probe.node.create_client(GetParameters, f'/{node_name}/get_parameters')
    probe.spin_until(client.service_is_ready, timeout, f'{node_name}/get_parameters')
    future = client.call_async(GetParameters.Request(names=names))
    probe.spin_until(future.done, timeout, 'get_parameters response')
    probe.node.destroy_client(client)
    return [parameter_value_to_python(v) for v in future.result().values]
