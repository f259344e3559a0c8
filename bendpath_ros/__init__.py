"""bendpath_ros: monocular, training-free path understanding and slope speed advice.

Layers (no module imports from a layer above it):

- :mod:`bendpath_ros.core` -- ROS-free numpy/OpenCV pipeline, one module per paper stage.
- :mod:`bendpath_ros.nodes` -- thin rclpy nodes (``perceive``, ``advise``) over the core.
- :mod:`bendpath_ros.cli` -- the ``bendpath`` offline command over the same core.
"""

__version__ = '0.1.0'
