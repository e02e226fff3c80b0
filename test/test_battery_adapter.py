"""msg_adapters.battery: percent decoding, the OCV fallback, validation (present, health)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sensor_msgs.msg import BatteryState

from msg_adapters.battery import (
    OcvCurve,
    decode_percent,
    fill_battery_state,
    gauge_channel,
    gauge_fraction,
    read_battery_state,
)

OCV = OcvCurve()  # 4 cells, 3.84 V per cell at 50 %


@pytest.mark.parametrize(
    ("percentage", "voltage", "percent", "reason", "source"),
    [
        (0.5, math.nan, 50.0, None, "percentage"),
        (0.0, math.nan, 0.0, None, "percentage"),
        (1.0, math.nan, 100.0, None, "percentage"),
        (math.nan, 4 * 3.84, 50.0, None, "voltage"),
        (-0.01, 4 * 3.84, 50.0, None, "voltage"),  # MAVROS "unknown"
        (-0.01, 4 * 4.25, 100.0, None, "voltage"),  # within the margin above the curve: clamped
        (math.nan, math.nan, None, "nan", "voltage"),
        (-0.01, 0.0, None, "nan", "voltage"),  # ArduPilot before its first measurement
        (math.inf, 15.0, None, "inf", "percentage"),
        (-math.inf, 15.0, None, "inf", "percentage"),
        (math.nan, math.inf, None, "inf", "voltage"),
        (1.2, 15.0, None, "out_of_range", "percentage"),
        (math.nan, 30.0, None, "out_of_range", "voltage"),
        (math.nan, 4 * 3.0, None, "out_of_range", "voltage"),
    ],
)
def test_decode_percent(percentage, voltage, percent, reason, source):
    got, why, src = decode_percent(percentage, voltage, OCV)
    assert (why, src) == (reason, source)
    if percent is None:
        assert got is None
    else:
        assert got == pytest.approx(percent, abs=1e-9)


def test_ocv_curve_is_validated():
    with pytest.raises(ValueError, match="strictly increasing"):
        OcvCurve(4, (0.0, 50.0, 100.0), (3.3, 3.2, 4.2))
    with pytest.raises(ValueError, match="same length"):
        OcvCurve(4, (0.0, 100.0), (3.3, 3.8, 4.2))
    with pytest.raises(ValueError, match="cells"):
        OcvCurve(0)
    v = OCV.to_voltage(np.array([0.0, 50.0, 100.0]))
    assert v.tolist() == pytest.approx([4 * 3.27, 4 * 3.84, 4 * 4.20])


def test_gauge_is_float32_of_the_clipped_fraction():
    y = np.array([-3.0, 0.0, 47.123456789, 100.0, 104.0])
    f = gauge_fraction(y)
    assert f.tolist() == [0.0, 0.0, float(np.float32(0.47123456789)), 1.0, 1.0]
    # the channel is what a node decodes from a message carrying that fraction
    msg = BatteryState()
    fill_battery_state(msg, 5, f[2], 15.0)
    assert decode_percent(msg.percentage, msg.voltage, OCV)[0] == gauge_channel(y)[2]


def test_read_battery_state_stamps_presence_and_health():
    msg = BatteryState()
    fill_battery_state(msg, 10_500_000_000, 0.5, 15.0)
    r = read_battery_state(msg, OCV, now_ns=11_000_000_000)
    assert (r.stamp_ns, r.percent, r.reason) == (10_500_000_000, 50.0, None)
    fill_battery_state(msg, 0, 0.5, 15.0)  # unstamped: the arrival time is the stamp
    assert read_battery_state(msg, OCV, now_ns=7).stamp_ns == 7
    msg.present = False  # the default of a bare BatteryState(): no pack, the numbers mean nothing
    r = read_battery_state(msg, OCV, now_ns=7)
    assert (r.percent, r.reason) == (None, "not_present")
    msg.present = True
    msg.power_supply_health = msg.POWER_SUPPLY_HEALTH_UNKNOWN  # many drivers never set it: usable
    assert read_battery_state(msg, OCV, now_ns=7).percent == 50.0
    for bad in (msg.POWER_SUPPLY_HEALTH_DEAD, msg.POWER_SUPPLY_HEALTH_OVERHEAT, msg.POWER_SUPPLY_HEALTH_UNSPEC_FAILURE):
        msg.power_supply_health = bad
        r = read_battery_state(msg, OCV, now_ns=7)
        assert (r.percent, r.reason, r.health) == (None, "unhealthy", bad)
