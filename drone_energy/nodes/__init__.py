"""rclpy nodes: thin shells around the core (no formula lives here)."""
