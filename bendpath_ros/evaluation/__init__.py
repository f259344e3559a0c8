"""Dataset readers, metrics and evaluation / benchmark drivers (ROS-free)."""
