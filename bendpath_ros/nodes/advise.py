"""The ``advise`` node: sloping gradient in, Table 3 speed advice out."""

from __future__ import annotations

import sys

from rclpy.node import Node

from bendpath_ros.nodes.runtime import run_node


class AdviseNode(Node):
    """Turn the dominant slope into brake / accelerate / maintain advice."""

    def __init__(self) -> None:
        super().__init__('advise')


def main(args=None) -> int:
    """Run the node (``ros2 run bendpath_ros advise``)."""
    return run_node(AdviseNode, args)


if __name__ == '__main__':
    sys.exit(main())
