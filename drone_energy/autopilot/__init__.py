"""The autopilot side of a drone, as pure logic: no ROS, no pymavlink, no I/O.

msg_adapters/mavlink_vehicle.py turns MAVLink messages into the types of
`vehicle` and the `Request`s of the state machines into MAVLink commands
(`encode`, `message_for`); msg_adapters/mavlink.py reads the battery telemetry.
nodes/mavlink_bridge.py wires them to a link (nodes/mavlink_link.py) and to ROS.
"""
