"""The ``main()`` shared by every node: init, spin, clean exit on SIGINT / SIGTERM."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node, spin it until shutdown and return the process exit status.

    SIGINT and SIGTERM (rclpy's signal handlers shut the context down) end the spin
    normally, so the process exits with status 0 as ``ros2 run`` users expect.  Once the
    spin has ended, further SIGINTs are ignored: rclpy chains its handler to Python's, so a
    signal during the tear-down would otherwise surface as a ``KeyboardInterrupt`` inside
    ``destroy_node()`` and exit with status 1 (seen in ros-tooling/topic_tools#104).
    """
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    try:
        node = make_node()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            if node is not None:
                node.destroy_node()
        except KeyboardInterrupt:
            pass
        rclpy.try_shutdown()
    return 0
