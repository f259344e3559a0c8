"""ROS-type-agnostic message helpers: image codec and message content builders.

Nothing here imports rclpy or a message package.  The functions read and write message
*fields* by name (``height``, ``width``, ``encoding``, ``step``, ``data`` ...), so the same
code serves rclpy messages (live nodes) and rosbags messages (offline bag processing).
"""
