"""Record topics with rclpy into memory, then write them as an MCAP rosbag2 bag.

Like ``ros2 bag record``: each topic's type is taken from the ROS graph, the subscription
takes the reliability its publishers offer (a reliable subscription would not match a
best-effort publisher), and messages are kept as raw CDR bytes with their receive time
(``time.time_ns()``, the same clock as the player's publish times) so that deserialising
never slows the callbacks down.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bendpath_ros.replay.player import message_class, wait_for


@dataclass(frozen=True)
class Received:
    """One recorded message: topic, ROS type, receive time (ns) and CDR bytes."""

    topic: str
    msgtype: str
    recv_ns: int
    rawdata: bytes


class TopicRecorder:
    """Subscribe topics on ``node`` as their publishers appear and keep every message.

    Parameters
    ----------
    node : rclpy.node.Node
        Spun by the caller (an executor thread); callbacks only append to a list.
    topics : iterable of str
        Topic names, relative ones resolved in the node's namespace.
    depth : int
        History depth of each subscription (keep-last); large, so a busy moment in the
        recording process does not lose messages of a reliable publisher.
    """

    def __init__(self, node: Node, topics, depth: int = 200) -> None:
        self.node = node
        self.depth = depth
        self.wanted = [node.resolve_topic_name(t) for t in topics]
        self.types: dict[str, str] = {}
        self.subscriptions: dict[str, object] = {}
        self.messages: list[Received] = []
        self._lock = threading.Lock()

    def subscribe_available(self) -> list[str]:
        """Subscribe every wanted topic that now has a publisher; return those still missing."""
        graph = dict(self.node.get_topic_names_and_types())
        missing = []
        for topic in self.wanted:
            if topic in self.subscriptions:
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if topic not in graph or not infos:
                missing.append(topic)
                continue
            msgtype = graph[topic][0]
            best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                              for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=ReliabilityPolicy.BEST_EFFORT if best_effort
                             else ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
            self.types[topic] = msgtype
            self.subscriptions[topic] = self.node.create_subscription(
                message_class(msgtype), topic, self._callback(topic, msgtype), qos, raw=True)
        return missing

    def wait_until_matched(self, timeout: float = 20.0) -> list[str]:
        """Subscribe and wait until every wanted topic's subscription has a publisher.

        Returns the topics that did not match within ``timeout`` (empty = all matched).
        """
        def ready() -> bool:
            if self.subscribe_available():
                return False
            return all(s.get_publisher_count() > 0 for s in self.subscriptions.values())
        wait_for(ready, timeout, period=0.05)
        return [t for t in self.wanted if t not in self.subscriptions
                or self.subscriptions[t].get_publisher_count() == 0]

    def _callback(self, topic: str, msgtype: str):
        def on_message(raw: bytes) -> None:
            received = Received(topic, msgtype, time.time_ns(), raw)
            with self._lock:
                self.messages.append(received)
        return on_message

    def snapshot(self) -> list[Received]:
        """Every message received so far, in arrival order."""
        with self._lock:
            return list(self.messages)

    def count(self, topic: str) -> int:
        """Messages received so far on ``topic`` (relative names are resolved)."""
        topic = self.node.resolve_topic_name(topic)
        with self._lock:
            return sum(1 for m in self.messages if m.topic == topic)
