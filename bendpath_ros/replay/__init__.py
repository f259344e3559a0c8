"""Live replay over DDS: play a bag into the nodes, record what they publish, measure.

This is the rclpy side of :mod:`bendpath_ros.bags` (which never starts a ROS context):

- :mod:`~bendpath_ros.replay.player`: publish a bag's image topic at the bag's timing,
  after the subscribers have matched.
- :mod:`~bendpath_ros.replay.recorder`: subscribe the output topics (raw CDR), keep the
  receive times, write them to an MCAP bag.
- :mod:`~bendpath_ros.replay.processes`: start ``perceive`` / ``advise`` as separate
  processes the way ``ros2 run`` would, stop them, read their resident memory.
- :mod:`~bendpath_ros.replay.live`: one replay run tying the three together, used by
  ``bendpath demo``, ``bendpath bench-nodes`` and the end-to-end tests.
- :mod:`~bendpath_ros.replay.report`: per-frame join of input, outputs and truth;
  latency and motion statistics; the contact sheet and slope plot (cv2 only).
"""
