"""The MAVLink bridge against a real PX4 SITL (v1.15.2, SIH quadrotor, no Gazebo; outside CI): a recharge
cycle mid-mission, and PX4's own battery failsafe.

    PX4_SITL=/path/to/build/px4_sitl_default/bin/px4 .venv/bin/python scripts/sitl_check_px4.py \\
        [--failsafe | --pilot | --link-cut | --restart] [--ulog-dir DIR]

Skipped (exit 0) when PX4_SITL does not name a px4 binary. It starts PX4 in a scratch directory
(`PX4_SIM_MODEL=sihsim_quadx px4 -d -w <dir> <build>/etc`), the bridge on PX4's onboard link
(`udpin:0.0.0.0:14540`, configured as docs/guide/mavlink.md says for PX4) and its own ground-station
link on 14550; uploads a square mission (*_INT frames: PX4 takes no other), switches to AUTO.MISSION,
arms, and at mission item `--at-item` publishes `recharge_cmd` 40 as the belief node would. It prints a
timeline of what the bridge and PX4 did until the resumed mission has gone past the interrupted item.
Exit 0 when the cycle completed (PX4 RTL, landed, the pack's refill on disarm seen by charge_method
wait, re-armed, took off to home AMSL + takeoff_altitude, MISSION_SET_CURRENT confirmed by
MISSION_CURRENT, AUTO.MISSION) and the mission resumed at the interrupted item, 1 otherwise.

--failsafe sets PX4's battery failsafe (COM_LOW_BAT_ACT 3, BAT_LOW_THR 0.30, BAT_CRIT_THR 0.20) with
SIM_BAT_MIN_PCT 0 and a fast drain, waits for PX4's own RTL, commands recharges during it and checks
that the bridge sends nothing and reports the failsafe.

--pilot starts a cycle and, once PX4 flies the bridge's RTL, switches to LOITER (Hold) from the ground
station: the bridge must stop its cycle, send nothing more and refuse new requests.

--restart starts a cycle and, during the return, restarts PX4 (SIGTERM, then the same command): a
reboot is never a landing, so the bridge must hold (HELD) and send nothing until an operator decides.

--link-cut puts a UDP relay between PX4 (14540) and the bridge, starts a cycle and, during the return,
drops every datagram both ways for 12 s (longer than the bridge's link_timeout, 5 s): the bridge must
count a link loss, send nothing meanwhile, and still complete the cycle and resume.

--sim-bat-drain S sets SIM_BAT_DRAIN (s for 100 %; default 600): the ULog files PX4 writes (one per
arming, under <dir>/log/) are copied to --ulog-dir for `drone-energy fit`, each with a copy that holds
only battery_status and vehicle_status (`*_battery.ulg`, about 100 KiB a minute). Never commit PX4's source
or build (shared field notes).
"""

from __future__ import annotations

import argparse
import math
import os
import select
import shutil
import signal
import socket
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))
os.environ.setdefault("MAVLINK20", "1")

from mavlink_harness import Probe, bridge_args  # noqa: E402
from sitl_check import Gcs, Timeline, offset, pilot_override, print_cycle_log, session, watcher  # noqa: E402
from std_srvs.srv import SetBool  # noqa: E402

from drone_energy.supervisor import Supervisor  # noqa: E402
from msg_adapters.mavlink_wire import mavlink2  # noqa: E402

M = mavlink2
MISSION = (1.0, 4.0, 4.0)  # DO_SET_MODE: custom mode enabled, main AUTO, sub MISSION
LOITER = (1.0, 4.0, 3.0)
#: The bridge as docs/guide/mavlink.md configures it for PX4, with the check's timeouts.
BRIDGE = dict(vehicle="px4", charge_method="wait", return_method="rtl", resume="takeoff", resume_mode="LOITER",
              after_takeoff_mode="MISSION", takeoff_altitude=15.0, heartbeat_period=1.0, link_timeout=5.0,
              telemetry_rate=2.0, telemetry_timeout=6.0, ack_timeout=1.5, land_timeout=400.0, charge_timeout=60.0,
              ready_timeout=120.0, climb_timeout=90.0, cooldown=30.0, step_period=1.0)


def px4_binary() -> Path | None:
    value = os.environ.get("PX4_SITL", "")
    path = Path(value) if value else None
    if path is None or not path.is_file() or not os.access(path, os.X_OK) or path.name != "px4":
        return None
    return path


def fly(gcs: Gcs, tl: Timeline, square_m: float) -> None:
    """Mission upload (seq 0 is PX4's first item: the takeoff), AUTO.MISSION, arm (retried until PX4 may)."""
    home = gcs.wait(lambda m: m is not None and m.get_type() == "GLOBAL_POSITION_INT" and m.lat != 0, 180,
                    "a position")
    lat, lon = home.lat / 1e7, home.lon / 1e7
    d = square_m
    square = [offset(lat, lon, n, e) for n, e in [(d, 0), (d, d), (0, d), (-d / 2, d / 2), (0, 0)]]
    mission = [(M.MAV_CMD_NAV_TAKEOFF, lat, lon, 15.0)] + [(M.MAV_CMD_NAV_WAYPOINT, a, b, 15.0) for a, b in square]
    gcs.upload(mission)
    tl.add("check", f"mission uploaded: {len(mission)} items (0 takeoff, 1-{len(square)} waypoints, {d:.0f} m square)")
    t0 = time.monotonic()
    while gcs.command(M.MAV_CMD_DO_SET_MODE, *MISSION) != M.MAV_RESULT_ACCEPTED:
        if time.monotonic() - t0 > 60:
            raise TimeoutError("PX4 refused AUTO.MISSION for 60 s")
        gcs.idle(1.0)
    while gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
        if time.monotonic() - t0 > 180:
            raise TimeoutError("PX4 did not arm within 180 s")
        gcs.idle(1.0)
    tl.add("check", f"AUTO.MISSION and armed after {time.monotonic() - t0:.0f} s")


def start_px4(sup: Supervisor, binary: Path, work: Path, tl: Timeline) -> None:
    etc = binary.resolve().parent.parent / "etc"
    env = dict(os.environ, PX4_SIM_MODEL="sihsim_quadx")
    # SIH runs the vehicle's physics in PX4's own threads, in real time: on a loaded machine (load 8-12 on 2
    # cores) it was seen to take off and hover at 0.5 m for minutes, also at nice -10; round-robin real-time
    # scheduling (root only; PX4 sleeps between its loops, about 15 % of a core) keeps it flying.
    nice = ["chrt", "-r", "1"] if os.geteuid() == 0 else []
    sup.start("px4", [*nice, str(binary), "-d", "-w", str(work), str(etc)], cwd=str(work), env=env)
    tl.add("check", f"PX4 SITL started in {work}")


class Relay:
    """UDP between PX4's onboard link (it sends to `port`) and the bridge (on `bridge_port`); `cut` drops all."""

    def __init__(self, port: int) -> None:
        self.px4_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.px4_side.bind(("0.0.0.0", port))
        self.bridge_side = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.bridge_side.bind(("127.0.0.1", 0))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            self.bridge_port = s.getsockname()[1]
        self.px4_addr: tuple[str, int] | None = None
        self._cut, self.cut_at, self.dropped = False, math.inf, 0
        threading.Thread(target=self._run, daemon=True).start()

    @property
    def cut(self) -> bool:
        return self._cut

    @cut.setter
    def cut(self, on: bool) -> None:
        self._cut, self.cut_at = on, time.monotonic() if on else math.inf

    def _run(self) -> None:
        socks = [self.px4_side, self.bridge_side]
        while True:
            for sock in select.select(socks, [], [], 0.5)[0]:
                data, addr = sock.recvfrom(65535)
                if self._cut:
                    self.dropped += 1
                elif sock is self.px4_side:
                    self.px4_addr = addr
                    self.bridge_side.sendto(data, ("127.0.0.1", self.bridge_port))
                elif self.px4_addr is not None:
                    self.px4_side.sendto(data, self.px4_addr)


def restart_px4(sup: Supervisor, binary: Path, work: Path, tl: Timeline) -> None:
    sup.stop(sup.get("px4"), signal.SIGTERM)
    tl.add("check", "PX4 stopped (SIGTERM) mid-return")
    start_px4(sup, binary, work, tl)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--failsafe", action="store_true", help="check PX4's own battery failsafe instead")
    ap.add_argument("--pilot", action="store_true", help="check a ground station's mode change during the return")
    ap.add_argument("--link-cut", action="store_true", help="cut the bridge's link for 8 s during the return")
    ap.add_argument("--restart", action="store_true", help="restart PX4 during the return")
    ap.add_argument("--at-item", type=int, default=3, help="mission item at which recharge_cmd is published")
    ap.add_argument("--square", type=float, default=120.0, help="m, the side of the mission's square")
    ap.add_argument("--sim-bat-drain", type=float, default=600.0, help="SIM_BAT_DRAIN, s for 100 %% of the pack")
    ap.add_argument("--ulog-dir", help="copy PX4's .ulg files here at the end")
    ap.add_argument("--timeout", type=float, default=1200.0, help="s for the whole check")
    args = ap.parse_args()
    binary = px4_binary()
    if binary is None:
        print("sitl_check_px4: skipped: PX4_SITL does not name a px4 binary")
        return 0
    work, tl, sup, reservation = session("sitl_check_px4_")
    probe = None
    try:
        start_px4(sup, binary, work, tl)
        probe = Probe("/drone_px4")
        relay = Relay(14540) if args.link_cut else None
        url = f"udpin:127.0.0.1:{relay.bridge_port}" if relay else "udpin:0.0.0.0:14540"
        args.relay = relay
        bridge = sup.start("mavlink_bridge", bridge_args("/drone_px4", url, **BRIDGE))
        gcs = Gcs("udpin:0.0.0.0:14550", tl)
        for name, rate in (("GLOBAL_POSITION_INT", 2.0), ("BATTERY_STATUS", 1.0)):
            gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(M, f"MAVLINK_MSG_ID_{name}"), 1e6 / rate)
        gcs.set_param("SIM_BAT_DRAIN", args.sim_bat_drain)
        tl.add("check", f"SIM_BAT_DRAIN {args.sim_bat_drain:.0f} s")
        watch = watcher(probe, tl)
        deadline = time.monotonic() + args.timeout
        args.restart_px4 = lambda: restart_px4(sup, binary, work, tl)
        check = (check_failsafe if args.failsafe else check_pilot if args.pilot else
                 check_restart if args.restart else check_cycle)
        ok = check(gcs, probe, tl, watch, args, deadline, bridge)
        print_cycle_log(bridge.log_path, extra=("TEMPORARILY", "autopilot:", "link", "SET_MESSAGE_INTERVAL"))
        d = probe.diag()
        print(f"\nbridge: streams accepted {d.get('streams_accepted')}, refused {d.get('streams_refused')}, "
              f"home AMSL {d.get('home_amsl_m')} m, commands sent {d.get('commands_sent')}")
        currents = sorted({round(m.current, 2) if math.isfinite(m.current) else "nan" for m in probe.battery},
                          key=str)
        print(f"battery_state current values seen: {currents}")
        print(f"\nsitl_check_px4: {'OK' if ok else 'FAILED'} (logs: {sup.log_dir})")
        return 0 if ok else 1
    finally:
        print(f"sitl_check_px4: logs in {work}", flush=True)
        if probe is not None:
            probe.close()
        sup.stop_all()
        reservation.close()
        if args.ulog_dir:
            out = Path(args.ulog_dir)
            out.mkdir(parents=True, exist_ok=True)
            for ulg in sorted(work.glob("log/**/*.ulg")):
                shutil.copy2(ulg, out / f"{ulg.parent.name}_{ulg.name}")
                small = out / f"{ulg.parent.name}_{ulg.stem}_battery.ulg"
                battery_only(ulg, small)
                print(f"sitl_check_px4: copied {ulg} to {out} (and {small.name}: battery_status and vehicle_status "
                      f"only, {small.stat().st_size / 1024:.0f} KiB)")


def battery_only(ulg: Path, out: Path) -> None:
    """The ULog with only the topics `fit` reads (pyulog's own reader and writer; PX4's full log is ~15 MB/min)."""
    from pyulog import ULog

    ULog(str(ulg), ["battery_status", "vehicle_status"]).write_ulog(str(out))


def start_cycle(gcs: Gcs, probe: Probe, tl: Timeline, args) -> int:
    fly(gcs, tl, args.square)
    gcs.wait(lambda m: gcs.seq >= args.at_item, 400, f"mission item {args.at_item}")
    gcs.idle(1.5)  # the bridge's MISSION_CURRENT has caught up too
    interrupted = gcs.seq
    tl.add("check", f"recharge_cmd 40 at mission item {interrupted}")
    probe.command_until(40.0, lambda: "RETURNING" in probe.states, timeout=20, every=1.0)
    return interrupted


def check_cycle(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float, bridge) -> bool:
    interrupted = start_cycle(gcs, probe, tl, args)
    resumed_at = None
    cut = False
    while time.monotonic() < deadline:
        gcs.pump()
        watch()
        if args.link_cut and not cut and gcs.mode == "RTL" and probe.states and probe.states[-1] == "LANDING":
            cut = True
            sent = int(probe.diag().get("commands_sent", 0))
            tl.add("check", "link cut: the relay drops everything both ways for 12 s during the return")
            args.relay.cut = True
            gcs.wait(lambda m: (watch() or True) and probe.diag().get("link_state") not in ("UP", None), 20,
                     "the bridge to see the link lost")
            gcs.idle(12.0 - (time.monotonic() - args.relay.cut_at))
            args.relay.cut = False
            tl.add("check", f"link back ({args.relay.dropped} datagrams dropped); commands sent during the cut "
                            f"{int(probe.diag().get('commands_sent', 0)) - sent}")
        done = probe.states and probe.states[-1] == "IDLE" and "RESUMING" in probe.states
        if done and resumed_at is None and gcs.mode == "MISSION" and gcs.armed:
            gcs.idle(2.5)  # MISSION_CURRENT comes at 1 Hz: the item the mission flies to
            resumed_at = gcs.seq
            tl.add("check", f"cycle over: {probe.diag().get('last_outcome', '')}; AUTO.MISSION flies to item {gcs.seq}")
        if resumed_at is not None and gcs.seq > resumed_at:
            break
        if probe.states and probe.states[-1] == "IDLE" and probe.diag().get("last_outcome", "").startswith("failed"):
            tl.add("check", f"cycle failed: {probe.diag()['last_outcome']}")
            return False
    d = probe.diag()
    ok = (resumed_at == interrupted and d.get("last_outcome") == "completed"
          and (not args.link_cut or (cut and int(d.get("link_losses", 0)) >= 1)))
    tl.add("check", f"bridge recorded item {d.get('resume_seq')}; ground station saw the interruption at item "
                    f"{interrupted}, AUTO.MISSION resumed at item {resumed_at}, then item {gcs.seq}: "
                    f"{'resumed where it stopped' if ok else 'NOT resumed where it stopped'}; link losses "
                    f"{d.get('link_losses')}")
    return ok


def check_failsafe(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float, bridge) -> bool:
    # BAT1_V_LOAD_DROP 0: PX4's gauge then reads the simulated pack's voltage as it is (with the default 0.1 V
    # per cell times the throttle it reads 100 % for the first minutes of a flight), so the ULog of this run is
    # the one `drone-energy fit` recovers SIM_BAT_DRAIN from.
    for name, value, int32 in (("SIM_BAT_MIN_PCT", 0.0, False), ("BAT_LOW_THR", 0.30, False),
                               ("BAT_CRIT_THR", 0.20, False), ("COM_LOW_BAT_ACT", 3, True),
                               ("BAT1_V_LOAD_DROP", 0.0, False)):
        gcs.set_param(name, value, int32)
    tl.add("check", "PX4 battery failsafe: COM_LOW_BAT_ACT 3, BAT_LOW_THR 0.30, BAT_CRIT_THR 0.20, SIM_BAT_MIN_PCT 0, "
                    "BAT1_V_LOAD_DROP 0")
    fly(gcs, tl, args.square)
    gcs.wait(lambda m: gcs.mode == "RTL", 900, "PX4's own failsafe RTL")
    gcs.wait(lambda m: (watch() or True) and probe.diag().get("autopilot_failsafe", ""), 30,
             "the bridge to report the failsafe")
    tl.add("check", "recharge_cmd 40, ten times, during PX4's failsafe RTL")
    sent_before = int(probe.diag().get("commands_sent", 0))
    for _ in range(10):
        probe.send(40.0)
        gcs.idle(0.5)
        watch()
    d = probe.diag()
    ok = (int(d.get("commands_sent", 0)) == sent_before and int(d.get("recharge_cmd_failsafe", 0)) >= 1
          and gcs.mode == "RTL" and d.get("cycles_started") == "0")
    tl.add("check", f"PX4 in {gcs.mode}; bridge: {d.get('_message')}; failsafe '{d.get('autopilot_failsafe')}', "
                    f"refused {d.get('recharge_cmd_failsafe')}, commands sent during it "
                    f"{int(d.get('commands_sent', 0)) - sent_before}, battery_state health "
                    f"{[m.power_supply_health for m in probe.battery[-1:]]}")
    while time.monotonic() < deadline and gcs.armed:
        gcs.pump()
        watch()
    tl.add("check", f"PX4 landed by itself: mode {gcs.mode}, armed {gcs.armed}")
    return ok


def check_pilot(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float, bridge) -> bool:
    start_cycle(gcs, probe, tl, args)
    return pilot_override(gcs, probe, tl, watch, LOITER)


def check_restart(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float, bridge) -> bool:
    """PX4 restarts during the bridge's return (SIH boots again on the ground at home): a reboot is never a
    landing, so the bridge holds for an operator decision and sends nothing; the decision "abort" ends it."""
    start_cycle(gcs, probe, tl, args)
    gcs.wait(lambda m: gcs.mode == "RTL" and (watch() or True) and probe.states[-1] == "LANDING", 60, "the return")
    gcs.idle(5.0)
    args.restart_px4()
    gcs.wait(lambda m: (watch() or True) and probe.diag().get("cycle_state") == "HELD", 120, "HELD after the restart")
    sent = int(probe.diag().get("commands_sent", 0))
    gcs.idle(15.0)
    watch()
    d = probe.diag()
    tl.add("check", f"bridge: {d.get('_message')}; reboots {d.get('autopilot_reboots')}, commands sent since HELD "
                    f"{int(d.get('commands_sent', 0)) - sent}")
    ok = (d.get("cycle_state") == "HELD" and int(d.get("autopilot_reboots", 0)) >= 1
          and int(d.get("commands_sent", 0)) == sent and "rebooted" in d.get("_message", ""))
    response = probe.call(SetBool, "charge_site_decision", SetBool.Request(data=False))
    gcs.wait(lambda m: (watch() or True) and "aborted" in probe.diag().get("last_outcome", ""), 30, "the abort")
    tl.add("check", f"operator decision abort: {response.message}; last outcome {probe.diag().get('last_outcome')}")
    return ok and response.success


if __name__ == "__main__":
    sys.exit(main())
