"""BatteryReading (msg_adapters.mavlink) -> sensor_msgs/BatteryState."""

from __future__ import annotations

from sensor_msgs.msg import BatteryState

from msg_adapters.mavlink import BatteryReading

NAN = float("nan")


def to_battery_state(reading: BatteryReading | None, stamp, frame_id: str = "") -> BatteryState:
    """A BatteryState from a reading; None (no reading this period) gives an all-unknown message."""
    msg = BatteryState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    if reading is None:
        reading = BatteryReading()
    msg.voltage = reading.voltage
    msg.temperature = reading.temperature
    msg.current = reading.current
    msg.charge = reading.charge
    msg.capacity = reading.capacity
    msg.design_capacity = reading.capacity
    msg.percentage = reading.percentage
    msg.power_supply_status = reading.status
    msg.power_supply_health = reading.health
    msg.power_supply_technology = reading.technology
    msg.present = reading.present
    msg.cell_voltage = [float(v) for v in reading.cell_voltage]
    msg.cell_temperature = [NAN] * len(reading.cell_voltage)
    msg.location = f"{reading.source} id {reading.battery_id}" if reading.source else ""
    msg.serial_number = ""
    return msg
