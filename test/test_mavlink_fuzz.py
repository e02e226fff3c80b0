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

from drone_energy.autopilot import vehicle as v
from drone_energy.autopilot.recharge_cycle import STATES, CycleConfig, RechargeCycle
from drone_energy.nodes.mavlink_link import UP, MavlinkLink
from msg_adapters import mavlink as mav
from msg_adapters import mavlink_vehicle as mv
from msg_adapters.mavlink_ros import to_battery_state
from msg_adapters.mavlink_wire import mavlink2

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
        mv.heartbeat(roundtrip(hb))
        gpi = mavlink2.MAVLink_global_position_int_message(
            int(ints(rng, 0, 2**32 - 1)), int(ints(rng, -(2**31), 2**31 - 1)), int(ints(rng, -(2**31), 2**31 - 1)),
            0, 0, 0, 0, 0, int(ints(rng, 0, 65535)))
        where = mv.position(roundtrip(gpi))
        assert where is None or (-90 <= where.lat <= 90 and -180 <= where.lon <= 180)
        mv.prearm_ready(roundtrip(ss))


def test_random_bytes_on_the_link_never_raise_and_real_heartbeats_still_count():
    rng = np.random.default_rng(2)
    port = free_port(socket.SOCK_DGRAM)
    link = MavlinkLink(f"udpin:127.0.0.1:{port}", link_timeout=5.0)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ap = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mavlink2.MAVLink_heartbeat_message(2, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4, 4, 3)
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
    kinds = [v.RETURN_TO_LAUNCH, v.LAND, v.SET_MODE, v.ARM, v.TAKEOFF, v.BATTERY_RESET, v.SET_MISSION_CURRENT, ""]
    replies = [v.ACCEPTED, v.TEMPORARILY_REJECTED, v.DENIED, v.UNSUPPORTED, v.FAILED, v.IN_PROGRESS, v.CANCELLED, "RESULT_9"]
    charge_states = ["OK", "LOW", "CRITICAL", "UNDEFINED", "EMERGENCY"]
    totals = []
    for trial in range(60):
        cfg = CycleConfig(
            return_method=["rtl", "land", "mode"][trial % 3], charge_method=["reset", "wait", "external"][trial % 3],
            resume=["none", "takeoff"][trial % 2], after_takeoff_mode="AUTO" if trial % 4 == 1 else "",
            ack_timeout=0.5, max_attempts=3, land_timeout=5.0, charge_timeout=5.0, decision_timeout=5.0,
            ready_timeout=5.0, cooldown=float(trial % 3), retry_delay=0.2, backoff_max=1.0,
        )
        m = RechargeCycle(cfg)
        now, sends, boot_ms = 0.0, {}, 0.0
        for _ in range(400):
            now += float(rng.exponential(0.2))
            event = int(rng.integers(0, 10))
            if event == 0:
                m.request(float(rng.choice([rng.normal(30, 30), math.nan, math.inf, 0.0, 1e9, 1e-6])), now)
            elif event == 1:  # mostly an answer to the command in flight, often ACCEPTED
                flying = m.in_flight
                kind = flying.kind if flying is not None and rng.random() < 0.7 else str(rng.choice(kinds))
                reply = v.ACCEPTED if rng.random() < 0.6 else str(rng.choice(replies))
                m.on_ack(kind, reply, now)
            elif event == 2:
                m.on_heartbeat(v.Heartbeat(bool(rng.integers(0, 2)), str(rng.choice(["AUTO", "RTL", "LAND", "GUIDED", ""])),
                                           str(rng.choice(["ACTIVE", "STANDBY", "CRITICAL"], p=[0.45, 0.45, 0.1])),
                                           str(rng.choice([v.ARDUPILOT, v.PX4]))), now)
            elif event == 3:
                m.on_battery(float(rng.choice([rng.uniform(-50, 150), math.nan, math.inf])),
                             str(rng.choice(charge_states, p=[0.6, 0.1, 0.1, 0.15, 0.05])), now)
            elif event == 4:
                m.on_link(bool(rng.integers(0, 2)), now)
            elif event == 5:  # time_boot_ms: mostly forward, sometimes a reboot
                boot_ms = boot_ms + 200.0 if rng.random() < 0.97 else float(rng.uniform(0, 500))
                m.on_boot_ms(boot_ms, now)
            elif event == 6:
                m.on_position(v.Position(float(rng.uniform(-35.3640, -35.3625)), 149.165237))
                m.on_home(v.Position(-35.363262, 149.165237))
            elif event == 7:
                m.on_ready(bool(rng.integers(0, 2)) if rng.random() < 0.8 else None)
                m.on_mission_current(int(rng.integers(0, 8)))
            elif event == 8:
                m.decide(bool(rng.integers(0, 2)), now)
            else:
                m.confirm_charged(now)
            req = m.tick(now)
            if req is not None:
                # a new command starts at attempt 1; a re-send of it counts on by one, never past the bound
                last = sends.get((m.counters.started, req.kind), 0)
                assert req.attempt in (1, last + 1) and req.attempt <= cfg.max_attempts
                sends[(m.counters.started, req.kind)] = req.attempt
                assert req.kind in kinds
            assert m.state in STATES
        c = m.counters
        ended = c.completed + c.failed + c.yielded + c.overridden
        assert ended <= c.started <= ended + 1
        totals.append((c.started, c.completed, c.failed, c.resends, c.yielded, c.overridden))
    started, completed, failed, resends, yielded, overridden = (sum(t[i] for t in totals) for i in range(6))
    # the random walk reached every outcome
    assert completed > 0 and failed > 0 and resends > 0 and yielded > 0 and overridden > 0
