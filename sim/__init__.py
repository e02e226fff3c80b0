"""Simulators: the ROS sim_node and the MAVLink autopilot emulator (for tests)."""
