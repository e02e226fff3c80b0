"""MAVLink telemetry -> BatteryReading -> BatteryState, on real pymavlink packets.

Every message is packed to MAVLink 2 bytes and decoded again, so the tests see
what the bridge sees from the wire (including MAVLink 2's zero truncation).
"""

from __future__ import annotations

import math

import pytest

from drone_energy.autopilot import vehicle as v
from msg_adapters import mavlink as mav
from msg_adapters import mavlink_vehicle as mv
from msg_adapters.mavlink_wire import load_signing_key, mavlink2, mavutil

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
        time_remaining=600, charge_state=mavlink2.MAV_BATTERY_CHARGE_STATE_OK, voltages_ext=[0, 0, 0, 0], mode=0, fault_bitmask=0,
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
    cs = "MAV_BATTERY_CHARGE_STATE_"
    cases = {
        "UNDEFINED": mav.HEALTH_UNKNOWN,
        "OK": mav.HEALTH_GOOD,
        "LOW": mav.HEALTH_GOOD,
        "CRITICAL": mav.HEALTH_DEAD,  # the autopilot's critical failsafe shows in power_supply_health
        "EMERGENCY": mav.HEALTH_DEAD,
        "FAILED": mav.HEALTH_UNSPEC_FAILURE,
        "UNHEALTHY": mav.HEALTH_UNSPEC_FAILURE,
    }
    for state, health in cases.items():
        r = mav.from_battery_status(wire(battery_status(charge_state=getattr(mavlink2, cs + state))))
        assert r.health == health and r.charge_state == state
    odd = mav.from_battery_status(wire(battery_status(charge_state=250)))
    assert odd.health == mav.HEALTH_UNKNOWN and odd.charge_state == "UNDEFINED"
    charging = mav.from_battery_status(wire(battery_status(charge_state=mavlink2.MAV_BATTERY_CHARGE_STATE_CHARGING)))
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


def test_heartbeat(wire):
    acm = {name: num for num, name in mavutil.mode_mapping_acm.items()}
    msg = mavlink2.MAVLink_heartbeat_message(type=2, autopilot=3, base_mode=128 | 1, custom_mode=acm["SMART_RTL"],
                                             system_status=mavlink2.MAV_STATE_CRITICAL, mavlink_version=3)
    hb = mv.heartbeat(wire(msg))
    assert hb == v.Heartbeat(armed=True, mode="SMART_RTL", state="CRITICAL", autopilot=v.ARDUPILOT)
    px4 = mavlink2.MAVLink_heartbeat_message(type=2, autopilot=12, base_mode=1, custom_mode=(4 << 16) | (4 << 24),
                                             system_status=3, mavlink_version=3)
    assert mv.heartbeat(wire(px4)) == v.Heartbeat(False, "MISSION", "STANDBY", v.PX4)
    gcs = mavlink2.MAVLink_heartbeat_message(type=mavlink2.MAV_TYPE_GCS, autopilot=mavlink2.MAV_AUTOPILOT_INVALID,
                                             base_mode=0, custom_mode=0, system_status=4, mavlink_version=3)
    assert mv.heartbeat(wire(gcs)) is None
    assert mv.heartbeat(object()) is None


def test_modes_come_from_pymavlink_and_are_checked():
    """Finding 6: SMART_RTL by name; a bad name is a one-line error; PX4 from px4_map."""
    assert mv.canonical_mode("arducopter", "smart_rtl") == "SMART_RTL"
    assert mv.encode(v.Request(v.SET_MODE, ("SMART_RTL",)), "arducopter")[1][:3] == (1.0, 21.0, 0.0)
    assert mv.encode(v.Request(v.SET_MODE, ("RTL",)), "arduplane")[1][:3] == (1.0, 11.0, 0.0)
    assert mv.encode(v.Request(v.SET_MODE, ("AUTO.RTL",)), "px4") == (mavlink2.MAV_CMD_DO_SET_MODE,
                                                                      (1.0, 4.0, 5.0, 0.0, 0.0, 0.0, 0.0))
    for vehicle, name in (("arducopter", "WARP"), ("px4", "GUIDED"), ("arduplane", "ALT_HOLD")):
        with pytest.raises(ValueError, match=f"unknown {vehicle} mode") as err:
            mv.canonical_mode(vehicle, name)
        assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="vehicle must be one of"):
        mv.canonical_mode("helicopter", "RTL")


def test_commands_encode_with_the_dialect():
    enc = mv.encode
    assert enc(v.Request(v.RETURN_TO_LAUNCH), "arducopter") == (mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, (0.0,) * 7)
    assert enc(v.Request(v.BATTERY_RESET, (1, 80.0)), "arducopter")[0] == mavlink2.MAV_CMD_BATTERY_RESET
    cmd, params = enc(v.Request(v.SET_MISSION_CURRENT, (4,)), "arducopter")
    assert cmd == mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT and params[0] == 4.0
    # PX4: the MISSION_SET_CURRENT message of its mission protocol (no ACK; MISSION_CURRENT confirms)
    px4 = v.Request(v.SET_MISSION_CURRENT, (4,))
    assert mv.as_message(px4, "px4") and not mv.as_message(px4, "arducopter")
    msg = mv.message_for(px4, mavlink2.MAVLink(None), 1, 1)
    assert msg.get_type() == "MISSION_SET_CURRENT" and msg.seq == 4 and msg.target_system == 1
    cmd, params = enc(v.Request(v.TAKEOFF, (12.0,)), "arducopter")
    assert cmd == mavlink2.MAV_CMD_NAV_TAKEOFF and params[6] == 12.0 and math.isnan(params[3])
    assert enc(v.Request(v.MESSAGE_INTERVAL, ("MISSION_CURRENT", 4.0)), "arducopter")[1][:2] == (42.0, 250000.0)
    assert mv.ack_kind(mavlink2.MAV_CMD_DO_SET_MISSION_CURRENT) == v.SET_MISSION_CURRENT and mv.ack_kind(9999) == ""
    assert mv.reply_name(mavlink2.MAV_RESULT_TEMPORARILY_REJECTED) == v.TEMPORARILY_REJECTED
    assert mv.reply_name(77) == "RESULT_77"


def test_vehicle_telemetry(wire):
    gpi = mavlink2.MAVLink_global_position_int_message(time_boot_ms=5000, lat=-353632620, lon=1491652370, alt=0,
                                                       relative_alt=0, vx=0, vy=0, vz=0, hdg=0)
    m = wire(gpi)
    assert mv.position(m) == v.Position(-35.363262, 149.165237) and mv.boot_ms(m) == 5000.0
    assert mv.position(object()) is None and math.isnan(mv.boot_ms(object()))
    bit = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
    ss = mavlink2.MAVLink_sys_status_message(bit, bit, 0, 0, 12600, 0, 50, 0, 0, 0, 0, 0, 0)
    assert mv.prearm_ready(wire(ss)) is False
    ss.onboard_control_sensors_health = bit
    assert mv.prearm_ready(wire(ss)) is True
    assert mv.prearm_ready(wire(sys_status())) is None  # not reported
    st = mavlink2.MAVLink_statustext_message(severity=2, text=b"Battery 1 is critical", id=0, chunk_seq=0)
    assert mv.statustext(wire(st)) == (2, "Battery 1 is critical")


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
