"""The functional core: numpy/scipy only, never rclpy (usable in a notebook or a sweep)."""
