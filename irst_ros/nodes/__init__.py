"""The stack's ROS 2 nodes, one process each (``ros2 run irst_ros <name>``)."""
