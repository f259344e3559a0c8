"""The ``perceive`` node: camera image in, path understanding out."""

from __future__ import annotations

import sys

from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image

from bendpath_ros.nodes.runtime import run_node


class PerceiveNode(Node):
    """Subscribe ``image`` and hand each frame to the core pipeline."""

    def __init__(self) -> None:
        super().__init__('perceive')
        self.frames_received = 0
        self.create_subscription(Image, 'image', self._on_image, qos_profile_sensor_data)

    def _on_image(self, msg: Image) -> None:
        self.frames_received += 1


def main(args=None) -> int:
    """Run the node (``ros2 run bendpath_ros perceive``)."""
    return run_node(PerceiveNode, args)


if __name__ == '__main__':
    sys.exit(main())
