"""Publish a bag's image topic with rclpy at the bag's timing (or a rate factor).

The messages are published as the raw CDR bytes stored in the bag (``Publisher.publish``
accepts ``bytes``), so subscribers receive exactly what was recorded, header stamps
included.  Before the first message the player waits until the publisher has matched the
expected number of subscribers (rosbag2#109: a replay that starts before discovery loses
its first frames); it never sleeps a fixed time hoping discovery is done.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from bendpath_ros.bags.reader import IMAGE_TYPE, BagCorruptError, ImageBag, cdr_header_stamp_ns


@dataclass
class PlayResult:
    """What a replay published.

    Attributes
    ----------
    published : int
        Messages published.
    publish_ns : dict of int to int
        Header stamp (ns) of each published message -> ``time.time_ns()`` just before its
        publication (the latency reference).
    error : BagCorruptError or None
        The bag broke off after ``published`` messages.
    """

    published: int = 0
    publish_ns: dict[int, int] = field(default_factory=dict)
    error: BagCorruptError | None = None


def default_output_topic(msgtype: str) -> str:
    """Topic ``perceive`` subscribes for a message type: ``image`` or ``image/compressed``."""
    return 'image' if msgtype == IMAGE_TYPE else 'image/compressed'


def message_class(msgtype: str):
    """Rclpy message class of ``pkg/msg/Type``."""
    import importlib
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def wait_for(condition: Callable[[], bool], timeout: float, period: float = 0.02) -> bool:
    """Poll ``condition`` until it is true or ``timeout`` seconds passed; return it."""
    deadline = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(period)


class BagPlayer:
    """Publisher of one bag's image topic on a node (spun elsewhere or not at all).

    Parameters
    ----------
    node : rclpy.node.Node
    bag : ImageBag
    topic : str, optional
        Output topic; default :func:`default_output_topic` (relative, so namespaces and
        remapping apply).
    depth : int
        Publisher history depth (reliable, keep-last); a reliable publisher matches both
        reliable and best-effort (sensor-data) subscribers.
    """

    def __init__(self, node: Node, bag: ImageBag, topic: str | None = None,
                 depth: int = 10) -> None:
        self.bag = bag
        self.node = node
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.publisher = node.create_publisher(
            message_class(bag.msgtype), topic or default_output_topic(bag.msgtype), qos)

    def wait_for_subscribers(self, count: int = 1, timeout: float = 20.0) -> bool:
        """Wait until ``count`` subscribers matched (``get_subscription_count``)."""
        return wait_for(lambda: self.publisher.get_subscription_count() >= count, timeout)

    def play(self, rate: float = 1.0, limit: int | None = None,
             should_stop: Callable[[], bool] = lambda: False) -> PlayResult:
        """Publish the messages at the bag's timing divided by ``rate``.

        ``rate`` 2.0 plays twice as fast; ``rate`` 0 publishes as fast as possible.  The
        schedule is absolute (message ``i`` at ``t0 + (log_i - log_0) / rate``), so a late
        publication does not delay the following ones.
        """
        if rate < 0:
            raise ValueError(f'rate must be >= 0, got {rate}')
        result = PlayResult()
        start_wall = None
        start_log = 0
        try:
            for message in self.bag:
                if should_stop() or (limit is not None and result.published >= limit):
                    break
                if start_wall is None:
                    start_wall, start_log = time.monotonic(), message.log_time_ns
                elif rate > 0:
                    due = start_wall + (message.log_time_ns - start_log) * 1e-9 / rate
                    delay = due - time.monotonic()
                    if delay > 0:
                        time.sleep(delay)
                result.publish_ns[cdr_header_stamp_ns(message.rawdata)] = time.time_ns()
                self.publisher.publish(message.rawdata)
                result.published += 1
        except BagCorruptError as err:
            result.error = err
        return result
