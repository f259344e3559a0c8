"""rclpy nodes: adapters that convert messages and call :mod:`bendpath_ros.core`."""
