"""No input from the link raises: seeded random packets, bytes and event sequences.

Fields are drawn over their whole wire types (int8 .. uint32) and go through
real pymavlink packing and decoding; the link gets random datagrams on a real
UDP socket; the state machine gets random ACKs, heartbeats and levels.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
from mavlink_harness import free_port
from rclpy.time import Time

from drone_energy.nodes.mavlink_link import UP, MavlinkLink
from msg_adapters import mavlink as mav
from msg_adapters.mavlink_ros import to_battery_state
from msg_adapters.mavlink_wire import mavlink2
from msg_adapters.recharge_cycle import CycleConfig, RechargeCycle

WIRE = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)


def ints(rng, lo: int, hi: int, n: int | None = None):
    # bias towards the edges, where the markers live
    edges = np.array([lo, lo + 1, -1, 0, 1, hi - 1, hi])
    edges = edges[(edges >= lo) & (edges <= hi)]
    draw = rng.integers(lo, hi, size=n, endpoint=True)
    pick = rng.random(size=n) < 0.3
    return np.where(pick, rng.choice(edges, size=n), draw)


def roundtrip(msg):
    return WIRE.decode(bytearray(msg.pack(WIRE)))


def test_random_battery_packets_convert_within_physical_bounds():
    rng = np.random.default_rng(1)
    stamp = Time(seconds=1).to_msg()
    for _ in range(1500):
        bs = mavlink2.MAVLink_battery_status_message(
            int(ints(rng, 0, 255)), int(ints(rng, 0, 255)), int(ints(rng, 0, 255)), int(ints(rng, -32768, 32767)),
            [int(v) for v in ints(rng, 0, 65535, 10)], int(ints(rng, -32768, 32767)),
            int(ints(rng, -(2**31), 2**31 - 1)), int(ints(rng, -(2**31), 2**31 - 1)), int(ints(rng, -128, 127)),
            int(ints(rng, -(2**31), 2**31 - 1)), int(ints(rng, 0, 255)), [int(v) for v in ints(rng, 0, 65535, 4)],
            int(ints(rng, 0, 255)), int(ints(rng, 0, 2**32 - 1)),
        )
        ss = mavlink2.MAVLink_sys_status_message(
            0, 0, 0, 0, int(ints(rng, 0, 65535)), int(ints(rng, -32768, 32767)), int(ints(rng, -128, 127)),
            0, 0, 0, 0, 0, 0,
        )
        for reading in (mav.from_battery_status(roundtrip(bs), capacity_ah=5.0), mav.from_sys_status(roundtrip(ss))):
            assert math.isnan(reading.percentage) or 0.0 <= reading.percentage <= 1.0
            assert math.isnan(reading.voltage) or 0.0 < reading.voltage <= 14 * 65.535
            assert math.isnan(reading.current) or abs(reading.current) <= 327.68
            assert math.isnan(reading.temperature) or -273.15 <= reading.temperature < 327.67
            assert all(0.0 <= v < 65.535 for v in reading.cell_voltage)
            assert math.isnan(reading.charge) or 0.0 <= reading.charge <= 5.0
            msg = to_battery_state(reading, stamp)
            assert msg.present == reading.present
        merged = mav.merge(mav.from_battery_status(roundtrip(bs)), mav.from_sys_status(roundtrip(ss)))
        assert merged is not None
        hb = mavlink2.MAVLink_heartbeat_message(
            int(ints(rng, 0, 255)), int(ints(rng, 0, 255)), int(ints(rng, 0, 255)), int(ints(rng, 0, 2**32 - 1)),
            int(ints(rng, 0, 255)), int(ints(rng, 0, 255)),
        )
        mav.from_heartbeat(roundtrip(hb))


def test_random_bytes_on_the_link_never_raise_and_real_heartbeats_still_count():
    rng = np.random.default_rng(2)
    port = free_port(socket.SOCK_DGRAM)
    link = MavlinkLink(f"udpin:127.0.0.1:{port}", link_timeout=5.0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mavlink2.MAVLink_heartbeat_message(2, mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4, 4, 3)
    try:
        deadline = time.monotonic() + 10
        while link._conn is None and time.monotonic() < deadline:  # the connection opens in a thread
            link.poll(time.monotonic())
        assert link._conn is not None
        for i in range(400):
            blob = bytearray(rng.integers(0, 256, int(rng.integers(1, 600)), dtype=np.uint8).tobytes())
            k = int(rng.integers(3, 40))
            blob[::k] = b"\xfd" * len(range(0, len(blob), k))  # start markers: the parser tries and fails
            if i % 4 == 0:
                blob += hb.pack(ap)  # a real heartbeat after the garbage
            sender.sendto(bytes(blob), ("127.0.0.1", port))
            link.poll(time.monotonic())
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and link.counters.heartbeats == 0:
            link.poll(time.monotonic())
        assert link.counters.bad_data > 100 and link.counters.heartbeats > 0 and link.state == UP
    finally:
        sender.close()
        link.close()


def test_random_event_sequences_keep_the_cycle_bounded():
    rng = np.random.default_rng(3)
    commands = [mav.CMD_NAV_RETURN_TO_LAUNCH, mav.CMD_NAV_LAND, mav.CMD_DO_SET_MODE, mav.CMD_COMPONENT_ARM_DISARM,
                mav.CMD_NAV_TAKEOFF, mav.CMD_BATTERY_RESET, 0, 65535]
    totals = []
    for trial in range(60):
        cfg = CycleConfig(
            return_method=["rtl", "land", "mode"][trial % 3], charge_method=["battery_reset", "wait"][trial % 2],
            resume=["none", "takeoff"][trial % 2], after_takeoff_mode="AUTO" if trial % 4 == 1 else "",
            ack_timeout=0.5, max_attempts=3, land_timeout=5.0, charge_timeout=5.0,
        )
        m = RechargeCycle(cfg)
        now, sends = 0.0, {}
        for _ in range(400):
            now += float(rng.exponential(0.2))
            event = int(rng.integers(0, 6))
            if event == 0:
                m.request(float(rng.choice([rng.normal(30, 30), math.nan, math.inf, 0.0])), now)
            elif event == 1:  # mostly an answer to the command in flight, often ACCEPTED
                flying = m.in_flight
                cmd_id = flying.command if flying is not None and rng.random() < 0.7 else int(rng.choice(commands))
                result = mav.RESULT_ACCEPTED if rng.random() < 0.6 else int(rng.integers(-1, 10))
                m.on_ack(cmd_id, result, now)
            elif event == 2:
                m.on_heartbeat(mav.Heartbeat(bool(rng.integers(0, 2)), int(rng.integers(0, 20)), 0, 4,
                                             int(rng.choice([3, 12])), 2), now)
            elif event == 3:
                m.on_level(float(rng.choice([rng.uniform(-50, 150), math.nan, math.inf])), now)
            elif event == 4:
                m.on_link(bool(rng.integers(0, 2)), now)
            cmd = m.tick(now)
            if cmd is not None:
                key = (m.counters.started, cmd.label, cmd.command)
                sends[key] = sends.get(key, 0) + 1
                assert cmd.attempt == sends[key] <= cfg.max_attempts  # bounded, in order
                assert len(cmd.params) == 7
            assert m.state in ("IDLE", "RETURNING", "LANDING", "CHARGING", "RESUMING")
        c = m.counters
        assert c.completed + c.failed <= c.started <= c.completed + c.failed + 1
        totals.append((c.started, c.completed, c.failed, c.resends))
    started, completed, failed, resends = (sum(t[i] for t in totals) for i in range(4))
    assert completed > 0 and failed > 0 and resends > 0  # the random walk reached every outcome
