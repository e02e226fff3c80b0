"""The mavlink_bridge process against the autopilot emulator, over loopback, with faults.

The bridge runs as its installed console script (real rclpy, real pymavlink);
the emulator runs in this process (real sockets, real MAVLink 2) so that the
tests can inject faults and read what it received.
"""

from __future__ import annotations

import json
import math
import os
import select
import signal
import socket
import threading
import tty

import pytest
from mavlink_harness import BIN, bridge_args, emulators_fixture, free_port, probe_fixture  # noqa: F401 (fixtures)

from msg_adapters.battery import OcvCurve
from msg_adapters.mavlink_wire import mavlink2


def alive(proc) -> bool:
    return proc.poll() is None


def output(procs, proc) -> str:
    procs.stop(proc)
    return proc.stdout.read() if proc.stdout else ""


def test_telemetry_over_tcp(procs, probe, emulators, wait_until):
    port = free_port()
    bridge = procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}"))
    # The autopilot boots once the bridge and the probe see each other, so no message is missed.
    wait_until(lambda: probe.node.count_publishers(f"{probe.ns}/battery_state") > 0 and probe.diagnostics, what="discovery")
    emu = emulators(tcp_port=port, seed=3, initial_level=70.0, step_period=100.0, boot_unknown=4)
    wait_until(lambda: sum(math.isfinite(m.percentage) for m in probe.battery) >= 10, timeout=20, what="readings")
    first = probe.battery[0]
    assert math.isnan(first.percentage) and math.isnan(first.voltage) and not first.present  # the booting autopilot
    good = [m for m in probe.battery if math.isfinite(m.percentage)]
    for m in good:
        pct = m.percentage * 100
        assert abs(pct - 70.0) < 10 and pct == pytest.approx(round(pct), abs=1e-4)  # whole percent on the wire
        # the voltage is the same noisy reading before rounding, on the OCV curve (mV per cell)
        assert float(OcvCurve().to_voltage(pct + 0.5)) + 0.003 >= m.voltage >= float(OcvCurve().to_voltage(pct - 0.5)) - 0.003
        assert list(m.cell_voltage) == pytest.approx([m.voltage / 4] * 4, abs=0.001)
        assert m.current == pytest.approx(-15.0) and m.temperature == pytest.approx(30.0)
        assert m.power_supply_status == 2 and m.power_supply_health == 1 and m.present
    # the streams were asked for: the emulator sends nothing until then
    intervals = emu.commands_of(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert len(intervals) == 5 and all(c[2] == mavlink2.MAV_RESULT_ACCEPTED for c in intervals)
    streams = "BATTERY_STATUS,GLOBAL_POSITION_INT,HOME_POSITION,MISSION_CURRENT,SYS_STATUS"
    d = wait_until(lambda: probe.diag().get("streams_accepted") == streams and probe.diag(), what="diagnostics")
    assert d["link_state"] == "UP" and d["_level"] == "0" and d["autopilot"] == "1/1"
    assert alive(bridge)
    assert procs.stop(bridge) == 0


def test_recharge_cycle_with_faults_over_udp(procs, probe, emulators, wait_until):
    port = free_port(socket.SOCK_DGRAM)
    emu = emulators(udp_port=port, seed=4, initial_level=35.0, step_period=2.0)
    emu.nack_next(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED)
    emu.delay_acks(mavlink2.MAV_CMD_BATTERY_RESET, 0.5)  # under the ACK timeout: no re-send
    emu.swallow_acks(mavlink2.MAV_CMD_NAV_TAKEOFF)  # lost ACK: re-sent, the emulator then refuses (airborne)
    procs.start(bridge_args(probe.ns, f"udpout:127.0.0.1:{port}", resume="takeoff", takeoff_altitude=5.0))
    wait_until(lambda: any(math.isfinite(m.percentage) for m in probe.battery), timeout=20, what="telemetry")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    seen = len(probe.battery)
    probe.command_until(40.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: "RETURNING" in probe.states, what="RETURNING")
    # the readings from just before the request until the bridge said RETURNING (the one it took, which
    # it published before the cycle began, has reached the probe by then, even on a loaded machine)
    with probe.lock:
        around = {round(m.percentage * 100) for m in probe.battery[max(0, seen - 1):] if math.isfinite(m.percentage)}
    for _ in range(5):
        probe.send(25.0)  # a cycle in progress is never restarted
    wait_until(lambda: probe.states[-1] == "IDLE" and "RESUMING" in probe.states, timeout=30, what="cycle end")
    assert probe.states == ["IDLE", "RETURNING", "LANDING", "CHARGING", "RESUMING", "IDLE"]
    snap = emu.snapshot()
    assert len(snap["battery_resets"]) == 1
    # The target is the bridge's latest reading when the request came, + 40. The emulator's gauge noise
    # (sd 2 %) makes the true level a poor yardstick (4 sd + rounding + drain is about 10 points), so
    # compare with the readings the bridge itself published around the request: whole percents on the
    # wire, so the target is one of them + 40 exactly (BATTERY_RESET carries it rounded to 0.01).
    assert any(abs(snap["battery_resets"][0][1] - (r + 40.0)) < 1e-6 for r in around), (snap["battery_resets"], around)
    rtl = emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    assert [c[2] for c in rtl] == [mavlink2.MAV_RESULT_TEMPORARILY_REJECTED, mavlink2.MAV_RESULT_ACCEPTED]
    assert len(emu.commands_of(mavlink2.MAV_CMD_BATTERY_RESET)) == 1
    takeoffs = emu.commands_of(mavlink2.MAV_CMD_NAV_TAKEOFF)
    assert [c[2] for c in takeoffs] == [mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_FAILED]
    d = wait_until(lambda: probe.diag().get("cycles_failed") == "1" and probe.diag(), what="diagnostics")
    # The re-sent takeoff was refused (already airborne): reported, not retried.
    assert "TAKEOFF FAILED" in d["last_outcome"] and d["_level"] == "2"
    assert d["cycles_started"] == "1" and int(d["recharge_cmd_ignored"]) >= 5
    assert snap["airborne"] and snap["armed"] and snap["mode"] == "GUIDED"


def test_charging_pad_cycle_waits_for_the_autopilots_reading(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=14, initial_level=30.0, step_period=100.0, pad_rate=15.0)
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}", charge_method="wait", resume="takeoff"))
    wait_until(lambda: any(m.present for m in probe.battery), timeout=20, what="telemetry")
    probe.command_until(40.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: "CHARGING" in probe.states, what="CHARGING")
    wait_until(lambda: probe.states[-1] == "IDLE" and "RESUMING" in probe.states, timeout=20, what="cycle end")
    snap = emu.snapshot()
    assert snap["battery_resets"] == [] and emu.commands_of(mavlink2.MAV_CMD_BATTERY_RESET) == []  # the pad charged it
    assert snap["level"] >= 30.0 + 40.0 - 2.0 - 6.0  # target - tolerance - gauge noise (3 sd)
    assert snap["airborne"]


def test_denied_return_is_reported_not_retried(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=5, deny={mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH: mavlink2.MAV_RESULT_DENIED})
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}"))
    wait_until(lambda: probe.diag().get("link_state") == "UP", timeout=20, what="link up")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    probe.command_until(30.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH), every=1.0)
    d = wait_until(lambda: int(probe.diag().get("cycles_failed", 0)) >= 1 and probe.diag(), timeout=10, what="failure")
    assert "RETURN_TO_LAUNCH DENIED" in d["last_outcome"] and d["_level"] == "2"
    # one RTL per cycle: a DENIED command is not retried
    assert len(emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == int(d["cycles_started"]) == int(d["cycles_failed"])
    assert emu.snapshot()["battery_resets"] == []


def test_link_loss_and_recovery_without_duplicate_cycles(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=6, initial_level=30.0, step_period=0.5, rtl_duration=1.5)
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}"))
    wait_until(lambda: any(math.isfinite(m.percentage) for m in probe.battery), timeout=20, what="telemetry")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    probe.command_until(50.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: "RETURNING" in probe.states, what="RETURNING")
    emu.drop_link(3.0)  # 2x the bridge's link timeout; the vehicle lands meanwhile
    wait_until(lambda: probe.ever(lambda d: d["link_state"] != "UP" and d["_level"] == "2"), what="loss reported")
    # Meanwhile the belief node goes on commanding at each step: never a second cycle.
    stop = threading.Event()

    def keep_commanding() -> None:
        while not stop.wait(0.2):
            probe.send(50.0)

    sender = threading.Thread(target=keep_commanding, daemon=True)
    sender.start()
    try:
        wait_until(lambda: "CHARGING" in probe.states, timeout=20, what="CHARGING after the outage")
    finally:
        stop.set()
        sender.join()
    wait_until(lambda: probe.states[-1] == "IDLE", timeout=20, what="cycle end")
    d = wait_until(lambda: probe.diag().get("cycles_completed") == "1" and probe.diag(), what="diagnostics")
    assert d["cycles_started"] == "1" and d["link_state"] == "UP" and int(d["link_losses"]) >= 1
    assert int(d["connects"]) >= 2 and int(d["recharge_cmd_ignored"]) >= 1
    assert len(emu.snapshot()["battery_resets"]) == 1
    assert len(emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH)) == 1
    assert probe.states.count("RETURNING") == 1


def test_garbage_and_malformed_do_not_crash_or_stall(procs, probe, emulators, wait_until):
    port = free_port()
    emu = emulators(tcp_port=port, seed=7, initial_level=40.0, step_period=0.5)
    bridge = procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}"))
    wait_until(lambda: any(math.isfinite(m.percentage) for m in probe.battery), timeout=20, what="telemetry")
    for _ in range(15):
        emu.send_garbage(3000)
        emu.send_malformed()
        n = len(probe.battery)
        wait_until(lambda n=n: len(probe.battery) > n, what="telemetry between bursts")
    n = len(probe.battery)
    wait_until(lambda: sum(math.isfinite(m.percentage) for m in probe.battery[n:]) >= 5, what="telemetry after garbage")
    d = wait_until(lambda: int(probe.diag().get("bad_data", 0)) > 15 and probe.diag(), what="bad data counted")
    assert d["link_losses"] == "0" and d["callback_errors"] == "0" and d["link_state"] == "UP"
    # and the bridge still does its job
    probe.command_until(30.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: probe.states[-1] == "IDLE" and "CHARGING" in probe.states, timeout=20, what="cycle")
    assert len(emu.snapshot()["battery_resets"]) == 1 and alive(bridge)


@pytest.fixture
def keys(tmp_path):
    good, wrong = tmp_path / "good.key", tmp_path / "wrong.key"
    good.write_text("drone energy test key\n")
    wrong.write_text("a different key\n")
    return good, wrong


def test_signing_both_sides(procs, probe, emulators, keys, wait_until):
    from msg_adapters.mavlink_wire import load_signing_key

    port = free_port()
    emu = emulators(tcp_port=port, seed=8, initial_level=30.0, signing_key=load_signing_key(keys[0]))
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}", signing_key_file=str(keys[0])))
    wait_until(lambda: any(math.isfinite(m.percentage) for m in probe.battery), timeout=20, what="signed telemetry")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    probe.command_until(20.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: len(emu.snapshot()["battery_resets"]) == 1, timeout=20, what="signed commands executed")
    snap = emu.snapshot()
    assert snap["unsigned_rejected"] == 0 and snap["bad_signature"] == 0


def test_signing_on_the_autopilot_rejects_unsigned_commands(procs, probe, emulators, keys, wait_until):
    from msg_adapters.mavlink_wire import load_signing_key

    port = free_port()
    emu = emulators(tcp_port=port, seed=9, signing_key=load_signing_key(keys[0]))
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}"))  # no key
    wait_until(lambda: probe.diag().get("link_state") == "UP", timeout=20, what="link up")
    wait_until(lambda: probe.cmd.get_subscription_count() > 0, what="bridge subscribed")
    probe.command_until(20.0, lambda: "RETURNING" in probe.states)
    d = wait_until(lambda: probe.diag().get("cycles_failed") == "1" and probe.diag(), timeout=15, what="failure")
    assert "no ACK after 3 attempts" in d["last_outcome"]
    snap = emu.snapshot()
    assert snap["commands"] == [] and snap["unsigned_rejected"] >= 3  # 2 stream requests + 3 RTL, and heartbeats
    assert not any(math.isfinite(m.percentage) for m in probe.battery)  # no stream was ever turned on


@pytest.mark.parametrize("peer", ["unsigned", "wrong key"])
def test_signing_on_the_bridge_ignores_unsigned_and_wrongly_signed(procs, probe, emulators, keys, wait_until, peer):
    from msg_adapters.mavlink_wire import load_signing_key

    port = free_port()
    key = None if peer == "unsigned" else load_signing_key(keys[1])
    emulators(tcp_port=port, seed=10, signing_key=key, stream_rate=10.0)
    procs.start(bridge_args(probe.ns, f"tcp:127.0.0.1:{port}", signing_key_file=str(keys[0])))
    counter = "unsigned_rejected" if peer == "unsigned" else "bad_signature"
    d = wait_until(lambda: int(probe.diag().get(counter, 0)) >= 20 and probe.diag(), timeout=20, what=counter)
    assert d["link_state"] != "UP" and d["messages"] == "0" and d["_level"] == "2"
    assert not any(m.present for m in probe.battery)  # nothing believed from the link


def test_emulator_cli_udp_px4_style_with_scheduled_faults(procs, probe, wait_until):
    port = free_port(socket.SOCK_DGRAM)
    emu = procs.start(
        [str(BIN / "autopilot_emulator"), "--udp-out", f"127.0.0.1:{port}", "--seed", "11", "--initial-level", "60",
         "--fault", "garbage:at=4,bytes=4000", "--fault", "drop:at=6,for=3", "--fault", "malformed:at=10"],
    )
    bridge = procs.start(bridge_args(probe.ns, f"udpin:127.0.0.1:{port}"))
    wait_until(lambda: probe.diag().get("link_state") == "UP", timeout=20, what="link up")  # before the faults
    wait_until(lambda: probe.ever(lambda d: int(d["link_losses"]) >= 1), timeout=25, what="link loss")
    wait_until(lambda: probe.ever(lambda d: int(d["link_losses"]) >= 1 and d["link_state"] == "UP"), timeout=25,
               what="recovery")
    n = len(probe.battery)
    wait_until(lambda: sum(math.isfinite(m.percentage) for m in probe.battery[n:]) >= 3, what="telemetry again")
    assert alive(bridge)
    assert procs.stop(emu, signal.SIGINT) == 0
    summary = json.loads(emu.stdout.read().strip().splitlines()[-1])
    assert summary["received"] > 0 and summary["errors"] == 0
    assert procs.stop(bridge) == 0


@pytest.fixture
def pty_relay():
    """A pseudo-terminal whose far end is relayed to a UDP address: a serial link to the emulator."""
    master, slave = os.openpty()
    tty.setraw(slave)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    stop = threading.Event()
    target: list[tuple[str, int]] = []

    def relay() -> None:
        while not stop.is_set():
            ready, _, _ = select.select([master, sock], [], [], 0.05)
            try:
                if master in ready and target:
                    sock.sendto(os.read(master, 4096), target[0])
                if sock in ready:
                    os.write(master, sock.recv(65535))
            except OSError:
                pass  # the bridge closed or reopened its end

    thread = threading.Thread(target=relay, daemon=True)
    thread.start()

    def connect(port: int) -> str:
        target.append(("127.0.0.1", port))
        return os.ttyname(slave)

    yield connect
    stop.set()
    thread.join(timeout=5)
    sock.close()
    os.close(master)
    os.close(slave)


def test_serial_link_over_a_pty(procs, probe, emulators, pty_relay, wait_until):
    port = free_port(socket.SOCK_DGRAM)
    emu = emulators(udp_port=port, seed=12, initial_level=40.0, step_period=2.0)
    device = pty_relay(port)
    procs.start(bridge_args(probe.ns, device, baud=57600))
    wait_until(lambda: sum(m.present for m in probe.battery) >= 3, timeout=20, what="telemetry over the serial link")
    probe.command_until(30.0, lambda: emu.commands_of(mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH))
    wait_until(lambda: len(emu.snapshot()["battery_resets"]) == 1, timeout=20, what="a cycle over the serial link")
    assert probe.diag()["link_state"] == "UP"


def test_params_file(procs, probe, emulators, wait_until, tmp_path):
    import yaml
    from mavlink_harness import REPO

    port = free_port()
    emulators(tcp_port=port, seed=13)
    doc = yaml.safe_load((REPO / "config" / "mavlink_bridge.yaml").read_text())
    doc["/**"]["ros__parameters"]["connection"] = f"tcp:127.0.0.1:{port}"
    params = tmp_path / "bridge.yaml"
    params.write_text(yaml.safe_dump(doc))
    procs.start([str(BIN / "mavlink_bridge"), "--ros-args", "-r", f"__ns:={probe.ns}", "--params-file", str(params)])
    d = wait_until(lambda: probe.diag().get("link_state") == "UP" and probe.diag(), timeout=20, what="link up")
    assert d["connection"] == f"tcp:127.0.0.1:{port}"


def test_bridge_rejects_bad_parameters(procs):
    proc = procs.start(bridge_args("/drone_bad", "tcp:127.0.0.1:1", return_method="teleport"))
    assert proc.wait(timeout=30) == 2
    assert "return_method" in proc.stdout.read()

