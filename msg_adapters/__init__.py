"""Conversions between ROS messages / MAVLink packets and the core's plain numbers.

Holds no node: nodes/ and sim/ call these functions.
"""
