"""Turning a run's record into metrics, plots and a report (numpy/matplotlib, no rclpy)."""
