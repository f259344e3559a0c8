"""ROS-free core: numpy + OpenCV pure functions and small frozen dataclasses.

Nothing in this package imports rclpy or any ROS message module.
"""
