"""The autopilot side of a drone, as pure logic: no ROS, no pymavlink, no I/O.

msg_adapters/mavlink.py turns MAVLink messages into the types of `vehicle`
and the `Request`s of the state machines into MAVLink commands;
nodes/mavlink_bridge.py wires both to a link and to ROS.
"""
