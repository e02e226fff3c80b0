"""MAVLink telemetry -> BatteryReading -> BatteryState, on real pymavlink packets.

Every message is packed to MAVLink 2 bytes and decoded again, so the tests see
what the bridge sees from the wire (including MAVLink 2's zero truncation).
"""

from __future__ import annotations

import math

import pytest

from msg_adapters import mavlink as mav
from msg_adapters.mavlink_wire import load_signing_key, mavlink2

U16 = mav.UINT16_MAX


@pytest.fixture
def wire():
    m = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)

    def roundtrip(msg):
        return m.decode(bytearray(msg.pack(m)))

    return roundtrip


def battery_status(**kw):
    fields = dict(
        id=0, battery_function=1, type=1, temperature=2534, voltages=[4100, 4050, 4000, 3950] + [U16] * 6,
        current_battery=1234, current_consumed=1500, energy_consumed=800, battery_remaining=57,
        time_remaining=600, charge_state=mav.CHARGE_STATE_OK, voltages_ext=[0, 0, 0, 0], mode=0, fault_bitmask=0,
    )
    fields.update(kw)
    return mavlink2.MAVLink_battery_status_message(**fields)


def sys_status(voltage=15900, current=820, remaining=64):
    return mavlink2.MAVLink_sys_status_message(0, 0, 0, 250, voltage, current, remaining, 0, 0, 0, 0, 0, 0)


def test_battery_status_every_field(wire):
    r = mav.from_battery_status(wire(battery_status()), capacity_ah=5.0)
    assert r.voltage == pytest.approx(4.100 + 4.050 + 4.000 + 3.950)
    assert r.cell_voltage == pytest.approx((4.1, 4.05, 4.0, 3.95))
    assert r.current == pytest.approx(-12.34)  # 1234 cA discharging -> BatteryState negative
    assert r.consumed == pytest.approx(1.5)  # mAh -> Ah
    assert r.charge == pytest.approx(3.5)  # capacity - consumed
    assert r.capacity == 5.0
    assert r.energy_consumed == pytest.approx(80_000.0)  # hJ -> J
    assert r.percentage == pytest.approx(0.57)
    assert r.percent == pytest.approx(57.0)
    assert r.temperature == pytest.approx(25.34)  # cdegC
    assert r.time_remaining == 600
    assert r.status == mav.STATUS_DISCHARGING
    assert r.health == mav.HEALTH_GOOD
    assert r.technology == 3  # LIPO in BatteryState
    assert r.present and r.source == "BATTERY_STATUS"


@pytest.mark.parametrize(
    "field, value, attr",
    [
        ("temperature", mav.INT16_MAX, "temperature"),
        ("current_battery", -1, "current"),
        ("current_consumed", -1, "consumed"),
        ("energy_consumed", -1, "energy_consumed"),
        ("battery_remaining", -1, "percentage"),
        ("time_remaining", 0, "time_remaining"),
        ("battery_remaining", 101, "percentage"),  # out of range is unknown too
    ],
)
def test_battery_status_unknown_markers(wire, field, value, attr):
    r = mav.from_battery_status(wire(battery_status(**{field: value})), capacity_ah=5.0)
    assert math.isnan(getattr(r, attr))
    if attr == "consumed":
        assert math.isnan(r.charge)
    if attr == "current":
        assert r.status == mav.STATUS_UNKNOWN


def test_unknown_capacity_gives_nan_charge(wire):
    r = mav.from_battery_status(wire(battery_status()))
    assert math.isnan(r.capacity) and math.isnan(r.charge)


def test_cells_total_only_and_rollover(wire):
    # no cell monitoring: the pack voltage in cell 0, UINT16_MAX elsewhere
    r = mav.from_battery_status(wire(battery_status(voltages=[16200] + [U16] * 9)))
    assert r.voltage == pytest.approx(16.2) and r.cell_voltage == ()
    # a pack above 65.534 V: 65534 in cell 0, the rest in cell 1
    r = mav.from_battery_status(wire(battery_status(voltages=[U16 - 1, 4466] + [U16] * 8)))
    assert r.voltage == pytest.approx(70.0) and r.cell_voltage == ()
    # cells 11..14 in voltages_ext (0: no such cell)
    r = mav.from_battery_status(wire(battery_status(voltages=[4000] * 10, voltages_ext=[4000, 4000, 0, 0])))
    assert len(r.cell_voltage) == 12 and r.voltage == pytest.approx(48.0)
    # all cells unknown
    r = mav.from_battery_status(wire(battery_status(voltages=[U16] * 10)))
    assert math.isnan(r.voltage) and r.cell_voltage == ()
    assert r.present  # the percentage is still known


def test_booting_autopilot_is_unknown(wire):
    # ArduPilot's first messages: voltages[0] = 65535 or 0 V, remaining -1
    for volts in ([U16] * 10, [0] + [U16] * 9):
        r = mav.from_battery_status(wire(battery_status(voltages=volts, battery_remaining=-1, current_battery=-1)))
        assert math.isnan(r.voltage) and math.isnan(r.percentage) and not r.present
    # 0 V with 0 %: the gauge measured nothing, not an empty battery
    r = mav.from_battery_status(wire(battery_status(voltages=[0] + [U16] * 9, battery_remaining=0)))
    assert math.isnan(r.percentage) and not r.present
    s = mav.from_sys_status(wire(sys_status(voltage=0, current=-1, remaining=-1)))
    assert not s.present and math.isnan(s.current)
    s = mav.from_sys_status(wire(sys_status(voltage=0, current=0, remaining=0)))
    assert not s.present


def test_sys_status_fields_and_markers(wire):
    s = mav.from_sys_status(wire(sys_status()))
    assert s.voltage == pytest.approx(15.9) and s.current == pytest.approx(-8.2) and s.percentage == pytest.approx(0.64)
    assert s.source == "SYS_STATUS"
    s = mav.from_sys_status(wire(sys_status(voltage=U16, current=-1, remaining=-1)))
    assert math.isnan(s.voltage) and math.isnan(s.current) and math.isnan(s.percentage)


def test_charge_state_mapping(wire):
    cases = {
        mav.CHARGE_STATE_UNDEFINED: mav.HEALTH_UNKNOWN,
        mav.CHARGE_STATE_LOW: mav.HEALTH_GOOD,
        mav.CHARGE_STATE_EMERGENCY: mav.HEALTH_DEAD,
        mav.CHARGE_STATE_FAILED: mav.HEALTH_UNSPEC_FAILURE,
        mav.CHARGE_STATE_UNHEALTHY: mav.HEALTH_UNSPEC_FAILURE,
        250: mav.HEALTH_UNKNOWN,
    }
    for state, health in cases.items():
        assert mav.from_battery_status(wire(battery_status(charge_state=state))).health == health
    charging = mav.from_battery_status(wire(battery_status(charge_state=mav.CHARGE_STATE_CHARGING)))
    assert charging.status == mav.STATUS_CHARGING


def test_merge_fills_unknowns_from_sys_status(wire):
    bs = mav.from_battery_status(wire(battery_status(voltages=[U16] * 10, current_battery=-1)))
    ss = mav.from_sys_status(wire(sys_status()))
    merged = mav.merge(bs, ss)
    assert merged.voltage == pytest.approx(15.9) and merged.current == pytest.approx(-8.2)
    assert merged.percentage == pytest.approx(0.57)  # BATTERY_STATUS leads where it knows
    assert mav.merge(None, ss) is ss and mav.merge(bs, None) is bs


def test_garbage_attributes_never_raise():
    class Odd:
        voltages = "not a list"
        voltages_ext = None
        battery_remaining = float("nan")
        current_battery = "x"
        temperature = 1e30
        id = -5

    r = mav.from_battery_status(Odd())
    assert not r.present and math.isnan(r.temperature) and r.battery_id == 0
    assert mav.from_sys_status(object()).present is False
    assert mav.from_heartbeat(object()) is None


def test_heartbeat(wire):
    hb = mav.from_heartbeat(wire(mavlink2.MAVLink_heartbeat_message(2, 3, 128 | 1, 6, 4, 3)))
    assert hb.armed and hb.custom_mode == 6 and hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    gcs = mavlink2.MAVLink_heartbeat_message(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
    assert mav.from_heartbeat(wire(gcs)) is None


def test_modes():
    assert mav.mode_params(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, "rtl") == (1.0, 6.0, 0.0)
    assert mav.mode_params(mav.MAV_AUTOPILOT_PX4, "AUTO.RTL") == (1.0, 4.0, 5.0)
    assert mav.mode_matches(mav.MAV_AUTOPILOT_PX4, (4 << 16) | (5 << 24), "AUTO.RTL")
    assert not mav.mode_matches(mav.MAV_AUTOPILOT_PX4, (4 << 16) | (6 << 24), "AUTO.RTL")
    assert mav.mode_matches(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 4, "GUIDED")
    with pytest.raises(ValueError, match="unknown"):
        mav.mode_params(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, "NOPE")


def test_battery_state_message(wire):
    from rclpy.time import Time

    from msg_adapters.mavlink_ros import to_battery_state

    stamp = Time(seconds=12, nanoseconds=5).to_msg()
    msg = to_battery_state(mav.from_battery_status(wire(battery_status()), capacity_ah=5.0), stamp, "base_link")
    assert msg.header.stamp.sec == 12 and msg.header.frame_id == "base_link"
    assert msg.percentage == pytest.approx(0.57) and msg.voltage == pytest.approx(16.1)
    assert msg.current == pytest.approx(-12.34) and msg.charge == pytest.approx(3.5)
    assert list(msg.cell_voltage) == pytest.approx([4.1, 4.05, 4.0, 3.95]) and msg.present
    unknown = to_battery_state(None, stamp)
    assert math.isnan(unknown.percentage) and math.isnan(unknown.voltage) and not unknown.present


def test_signing_key_file(tmp_path):
    hexkey = tmp_path / "hex.key"
    hexkey.write_text("ab" * 32 + "\n")
    assert load_signing_key(hexkey) == bytes([0xAB]) * 32
    phrase = tmp_path / "phrase.key"
    phrase.write_text("correct horse battery staple\n")
    assert len(load_signing_key(phrase)) == 32
    empty = tmp_path / "empty.key"
    empty.write_text("  \n")
    with pytest.raises(ValueError, match="empty"):
        load_signing_key(empty)
    with pytest.raises(ValueError, match="cannot read"):
        load_signing_key(tmp_path / "missing.key")
