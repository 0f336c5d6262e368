"""rosbag2-compatible bags: a directory with metadata.yaml and MCAP files (no rclpy here)."""
