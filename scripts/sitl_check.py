"""The MAVLink bridge against a real ArduCopter SITL (outside CI): a recharge cycle mid-mission.

    ARDUPILOT_SITL=/path/to/build/sitl/bin/arducopter .venv/bin/python scripts/sitl_check.py [--failsafe | --pilot]

Skipped (exit 0) when ARDUPILOT_SITL does not name an arducopter binary. It
starts SITL in a scratch directory (`-w --model quad -I0 --defaults
<tree>/Tools/autotest/default_params/copter.parm`, or ARDUPILOT_DEFAULTS), the
bridge on SITL's first port (5760, the one SITL waits for), and its own
ground-station link on 5762; uploads a short AUTO mission, takes off in
GUIDED and switches to AUTO, and at mission item `--at-item` publishes
`recharge_cmd` 40 as the belief node would. It then prints a timeline of what
the bridge and the autopilot did: recharge_state, mode and arming changes,
MISSION_CURRENT, STATUSTEXT, the bridge's log, until the resumed mission has
gone past the interrupted item. Exit 0 when the cycle completed and the
mission resumed at the interrupted item, 1 otherwise.

--failsafe instead sets a typical operator's battery failsafe (BATT_LOW_MAH ->
RTL, BATT_CRT_MAH -> LAND, just below the level in flight), waits for the
autopilot's critical failsafe LAND, commands a recharge during it, and checks
that the bridge sends nothing (no RTL), reports the failsafe and refuses.

--pilot instead starts a cycle at item 2 and, once ArduCopter flies the
bridge's RTL, switches to LOITER from the ground-station link (as a pilot's
mode switch or a ground station would), then commands recharges again: the
check passes when the bridge stopped its cycle (cycles_overridden 1), sent
nothing more, refused the new requests, and the vehicle still loiters in the air.
Never commit ArduPilot's source or build (shared field notes).
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import struct
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))
os.environ.setdefault("MAVLINK20", "1")

from mavlink_harness import Probe, bridge_args  # noqa: E402

from drone_energy.domain import claim_domain  # noqa: E402
from drone_energy.supervisor import Supervisor  # noqa: E402
from msg_adapters import mavlink_vehicle as mv  # noqa: E402
from msg_adapters.mavlink_wire import mavlink2, mavutil  # noqa: E402

M = mavlink2
ACM = {name: num for num, name in mavutil.mode_mapping_acm.items()}


class Timeline:
    def __init__(self) -> None:
        self.t0 = time.monotonic()
        self.rows: list[tuple[float, str, str]] = []
        self.lock = threading.Lock()

    def add(self, source: str, text: str) -> None:
        with self.lock:
            self.rows.append((time.monotonic() - self.t0, source, text))
        print(f"{time.monotonic() - self.t0:8.1f} s  {source:9s} {text}", flush=True)


class Gcs:
    """A ground-station link to SITL (sysid 255): mission upload, arming, and watching (ArduPilot or PX4)."""

    def __init__(self, url: str, timeline: Timeline) -> None:
        # retries: SITL opens this port only once the bridge is on 5760 (1 s apart)
        self.m = mavutil.mavlink_connection(url, source_system=255, source_component=190, retries=120)
        self.m.wait_heartbeat(timeout=120)
        self.tl = timeline
        self.mode = ""
        self.armed: bool | None = None
        self.seq = -1
        self.last: dict[str, object] = {}

    def send(self, msg) -> None:
        self.m.mav.send(msg)

    def pump(self, timeout: float = 0.1):
        msg = self.m.recv_match(blocking=True, timeout=timeout)
        if msg is None or msg.get_type() == "BAD_DATA":
            return None
        kind = msg.get_type()
        self.last[kind] = msg
        hb = mv.heartbeat(msg) if kind == "HEARTBEAT" and msg.get_srcComponent() == 1 else None
        if hb is not None:
            mode, armed = hb.mode or str(msg.custom_mode), hb.armed
            if mode != self.mode or armed != self.armed:
                self.tl.add("autopilot", f"mode {mode}, {'armed' if armed else 'disarmed'}")
            self.mode, self.armed = mode, armed
        elif kind == "MISSION_CURRENT" and msg.seq != self.seq:
            self.seq = msg.seq
            self.tl.add("autopilot", f"MISSION_CURRENT {msg.seq}")
        elif kind == "STATUSTEXT":
            self.tl.add("autopilot", f"STATUSTEXT {msg.text}")
        return msg

    def idle(self, seconds: float) -> None:
        """Keep reading (and noting) for `seconds`."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump()

    def wait(self, cond, timeout: float, what: str):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.pump()
            if msg is not None and cond(msg):
                return msg
            if cond(None):
                return True
        raise TimeoutError(f"SITL: timed out after {timeout:.0f} s waiting for {what}")

    def command(self, cmd: int, *params: float, timeout: float = 5.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.m.mav.command_long_encode(
            target_system=1, target_component=1, command=cmd, confirmation=0, param1=p[0], param2=p[1], param3=p[2],
            param4=p[3], param5=p[4], param6=p[5], param7=p[6]))
        try:
            ack = self.wait(lambda m: m is not None and m.get_type() == "COMMAND_ACK" and m.command == cmd
                            and m.target_system == 255, timeout, f"ACK of {cmd}")
        except TimeoutError:
            return None
        return ack.result

    def set_param(self, name: str, value: float, int32: bool = False) -> None:
        """PARAM_SET; `int32`: PX4's INT32 parameters travel as the int's bytes in the float (field notes)."""
        kind = M.MAV_PARAM_TYPE_INT32 if int32 else M.MAV_PARAM_TYPE_REAL32
        if int32:
            value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        self.send(self.m.mav.param_set_encode(target_system=1, target_component=1, param_id=name.encode(),
                                              param_value=value, param_type=kind))
        self.wait(lambda m: m is not None and m.get_type() == "PARAM_VALUE" and m.param_id == name, 10, name)

    def upload(self, items: list[tuple[int, float, float, float]]) -> None:
        """Items (command, lat, lon, alt; *_INT frames, which PX4 requires); ArduPilot overwrites item 0 with home."""
        self.send(self.m.mav.mission_count_encode(target_system=1, target_component=1, count=len(items),
                                                  mission_type=M.MAV_MISSION_TYPE_MISSION))
        while True:
            msg = self.wait(lambda m: m is not None and m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST",
                                                                          "MISSION_ACK"), 15, "mission upload")
            if msg.get_type() == "MISSION_ACK":
                if msg.type != M.MAV_MISSION_ACCEPTED:
                    raise RuntimeError(f"mission refused: {msg.type}")
                return
            cmd, lat, lon, alt = items[msg.seq]
            frame = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
            self.send(self.m.mav.mission_item_int_encode(
                target_system=1, target_component=1, seq=msg.seq, frame=frame, command=cmd, current=0,
                autocontinue=1, param1=0, param2=0, param3=0, param4=0, x=round(lat * 1e7), y=round(lon * 1e7),
                z=alt, mission_type=M.MAV_MISSION_TYPE_MISSION))


def offset(lat: float, lon: float, north_m: float, east_m: float) -> tuple[float, float]:
    return (lat + math.degrees(north_m / 6378137.0),
            lon + math.degrees(east_m / (6378137.0 * math.cos(math.radians(lat)))))


def free_instance() -> int:
    """A SITL instance (-I N: TCP 5760 + 10 N, 5762 + 10 N) whose ports are free: another SITL may be running."""
    for n in range(1, 30):
        try:
            for port in (5760 + 10 * n, 5762 + 10 * n, 5763 + 10 * n):
                with socket.socket() as s:
                    s.bind(("127.0.0.1", port))
        except OSError:
            continue
        return n
    raise SystemExit("sitl_check: no free SITL instance (ports 5770..6052 busy)")


def sitl_binary() -> Path | None:
    value = os.environ.get("ARDUPILOT_SITL", "")
    path = Path(value) if value else None
    if path is None or not path.is_file() or not os.access(path, os.X_OK) or "arducopter" not in path.name:
        return None
    return path


def defaults_for(binary: Path) -> str:
    if os.environ.get("ARDUPILOT_DEFAULTS"):
        return os.environ["ARDUPILOT_DEFAULTS"]
    tree = binary.resolve().parents[3]  # <tree>/build/sitl/bin/arducopter
    parm = tree / "Tools" / "autotest" / "default_params" / "copter.parm"
    if not parm.is_file():
        raise SystemExit(f"sitl_check: no {parm}; set ARDUPILOT_DEFAULTS")
    return str(parm)


def fly(gcs: Gcs, tl: Timeline, items: int) -> None:
    """Mission upload, GUIDED, arm (retrying until the pre-arm checks pass), takeoff, AUTO."""
    home = gcs.wait(lambda m: m is not None and m.get_type() == "GLOBAL_POSITION_INT" and m.lat != 0, 120, "a position")
    lat, lon = home.lat / 1e7, home.lon / 1e7
    square = [offset(lat, lon, n, e) for n, e in [(60, 0), (60, 60), (0, 60), (-40, 30), (0, 0)]][: max(1, items - 2)]
    mission = [(M.MAV_CMD_NAV_WAYPOINT, lat, lon, 0.0), (M.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 15.0)]
    mission += [(M.MAV_CMD_NAV_WAYPOINT, a, b, 15.0) for a, b in square]
    gcs.upload(mission)
    tl.add("check", f"mission uploaded: {len(mission) - 1} items (takeoff, {len(square)} waypoints)")
    gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ACM["GUIDED"])
    t0 = time.monotonic()
    while gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) != M.MAV_RESULT_ACCEPTED:
        if time.monotonic() - t0 > 180:
            raise TimeoutError("SITL did not arm within 180 s")
        gcs.idle(1.0)
    tl.add("check", f"armed after {time.monotonic() - t0:.0f} s of pre-arm checks")
    gcs.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, 0, 0, 15.0)
    gcs.wait(lambda m: m is not None and m.get_type() == "GLOBAL_POSITION_INT" and m.relative_alt > 12_000, 60,
             "takeoff to 12 m")
    gcs.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ACM["AUTO"])


def session(prefix: str) -> tuple[Path, Timeline, Supervisor, object]:
    """A ROS domain of our own, a scratch directory (kept: the autopilot's and the bridge's logs, for a look
    after), a timeline and a supervisor for the children; close the returned reservation at the end."""
    domain, reservation = claim_domain()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    work = Path(tempfile.mkdtemp(prefix=prefix))
    return work, Timeline(), Supervisor(work / "logs"), reservation


def watcher(probe: Probe, tl: Timeline):
    """A function that notes every new recharge_state and diagnostics message of the bridge on the timeline."""
    seen_states: list[str] = []
    last_message = [""]

    def watch() -> None:
        d = probe.diag()
        if probe.states and (not seen_states or probe.states[-1] != seen_states[-1]):
            seen_states.append(probe.states[-1])
            tl.add("bridge", f"recharge_state {probe.states[-1]}")
        if d.get("_message") and d["_message"] != last_message[0]:
            last_message[0] = d["_message"]
            tl.add("bridge", f"diagnostics: {d['_message']}")

    return watch


def print_cycle_log(log_path: Path, extra: tuple[str, ...] = ()) -> None:
    """The bridge log's cycle events (and lines with any of `extra`)."""
    print("\n--- bridge log (cycle events) ---")
    keys = ("cycle", "accepted", "CHARGED", "landed", "ready", "climbed", "mission item", "yielded", "refused",
            "failsafe", "set mode", "effect seen", "FAILED", "again in", "overridden") + extra
    for line in log_path.read_text(errors="replace").splitlines():
        if any(k in line for k in keys):
            print(line.split("]: ", 1)[-1] if "]: " in line else line)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--failsafe", action="store_true", help="check the autopilot's battery failsafe instead")
    ap.add_argument("--pilot", action="store_true", help="check a ground station's mode change during the return")
    ap.add_argument("--at-item", type=int, default=3, help="mission item at which recharge_cmd is published")
    ap.add_argument("--speedup", type=float, default=1.0, help="SITL --speedup")
    ap.add_argument("--timeout", type=float, default=900.0, help="s for the whole check")
    args = ap.parse_args()
    binary = sitl_binary()
    if binary is None:
        print("sitl_check: skipped: ARDUPILOT_SITL does not name an arducopter binary")
        return 0
    work, tl, sup, reservation = session("sitl_check_")
    probe = None
    try:
        n = free_instance()
        base = 5760 + 10 * n
        sup.start("arducopter", [str(binary), "-w", "--model", "quad", "--speedup", str(args.speedup), f"-I{n}",
                                 "--defaults", defaults_for(binary)], cwd=str(work))
        tl.add("check", f"SITL instance {n}: bridge on tcp:{base}, ground station on tcp:{base + 2}")
        probe = Probe("/drone_sitl")  # the bridge retries until SITL listens on 5760 (no probing: SITL's first client)
        params = dict(heartbeat_period=1.0, link_timeout=5.0, telemetry_rate=2.0, telemetry_timeout=6.0,
                      ack_timeout=1.5, land_timeout=300.0, charge_timeout=60.0, ready_timeout=180.0,
                      resume="takeoff", takeoff_altitude=15.0, after_takeoff_mode="AUTO", cooldown=30.0)
        bridge = sup.start("mavlink_bridge", bridge_args("/drone_sitl", f"tcp:127.0.0.1:{base}", **params))
        gcs = Gcs(f"tcp:127.0.0.1:{base + 2}", tl)
        for name, rate in (("MISSION_CURRENT", 1.0), ("GLOBAL_POSITION_INT", 2.0), ("BATTERY_STATUS", 1.0)):
            gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(M, f"MAVLINK_MSG_ID_{name}"), 1e6 / rate)
        watch = watcher(probe, tl)
        deadline = time.monotonic() + args.timeout
        check = check_failsafe if args.failsafe else check_pilot if args.pilot else check_cycle
        ok = check(gcs, probe, tl, watch, args, deadline)
        print_cycle_log(bridge.log_path)
        print(f"\nsitl_check: {'OK' if ok else 'FAILED'} (logs: {sup.log_dir})")
        return 0 if ok else 1
    finally:
        print(f"sitl_check: logs in {work}", flush=True)
        if probe is not None:
            probe.close()
        sup.stop_all()
        reservation.close()


def check_cycle(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float) -> bool:
    fly(gcs, tl, items=7)
    gcs.wait(lambda m: gcs.seq >= args.at_item, 240, f"mission item {args.at_item}")
    gcs.idle(1.5)  # the bridge's own MISSION_CURRENT (2 Hz) has caught up too
    interrupted = gcs.seq
    tl.add("check", f"recharge_cmd 40 at mission item {interrupted}")
    probe.command_until(40.0, lambda: "RETURNING" in probe.states, timeout=20, every=1.0)
    resumed_at = None
    while time.monotonic() < deadline:
        gcs.pump()
        watch()
        done = probe.states and probe.states[-1] == "IDLE" and "RESUMING" in probe.states
        if done and resumed_at is None and gcs.mode == "AUTO":
            gcs.idle(2.5)  # MISSION_CURRENT comes at 1 Hz: the item AUTO flies to, not the one before
            resumed_at = gcs.seq
            tl.add("check", f"cycle over: {probe.diag().get('last_outcome', '')}; AUTO flies to item {gcs.seq}")
        if resumed_at is not None and gcs.seq > resumed_at:
            break
        if probe.states and probe.states[-1] == "IDLE" and probe.diag().get("last_outcome", "").startswith("failed"):
            tl.add("check", f"cycle failed: {probe.diag()['last_outcome']}")
            return False
    d = probe.diag()
    ok = resumed_at == interrupted and d.get("last_outcome") == "completed"
    tl.add("check", f"bridge recorded item {d.get('resume_seq')}; ground station saw the interruption at item "
                    f"{interrupted}, AUTO resumed at item {resumed_at}, then item {gcs.seq}: "
                    f"{'resumed where it stopped' if ok else 'NOT resumed where it stopped'}")
    return ok


def check_failsafe(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float) -> bool:
    fly(gcs, tl, items=7)
    gcs.wait(lambda m: gcs.seq >= 2, 240, "mission item 2")
    battery = gcs.wait(lambda m: m is not None and m.get_type() == "BATTERY_STATUS", 30, "BATTERY_STATUS")
    capacity = 3300.0
    remaining = battery.battery_remaining / 100.0 * capacity
    low, crt = remaining - 40.0, remaining - 80.0  # a few tens of seconds of hover away
    for name, value in (("BATT_LOW_MAH", low), ("BATT_CRT_MAH", crt), ("BATT_FS_LOW_ACT", 2), ("BATT_FS_CRT_ACT", 1)):
        gcs.set_param(name, value)
    tl.add("check", f"battery failsafe set: BATT_LOW_MAH {low:.0f} -> RTL, BATT_CRT_MAH {crt:.0f} -> LAND "
                    f"({battery.battery_remaining} % = {remaining:.0f} mAh now)")
    gcs.wait(lambda m: gcs.mode == "LAND", 600, "the autopilot's failsafe LAND")
    gcs.wait(lambda m: probe.diag().get("autopilot_failsafe", ""), 30, "the bridge to report the failsafe")
    tl.add("check", "recharge_cmd 40 during the autopilot's failsafe LAND")
    sent_before = int(probe.diag().get("commands_sent", 0))
    for _ in range(10):
        probe.send(40.0)
        gcs.idle(0.5)
        watch()
    while time.monotonic() < deadline and gcs.armed:
        gcs.pump()
        watch()
    d = probe.diag()
    ok = (int(d.get("commands_sent", 0)) == sent_before and int(d.get("recharge_cmd_failsafe", 0)) >= 1
          and gcs.mode == "LAND")
    tl.add("check", f"landed by the autopilot in {gcs.mode}; bridge: {d.get('_message')}, failsafe "
                    f"'{d.get('autopilot_failsafe')}', refused {d.get('recharge_cmd_failsafe')}, commands sent during "
                    f"it {int(d.get('commands_sent', 0)) - sent_before}, battery_state health "
                    f"{[m.power_supply_health for m in probe.battery[-1:]]}")
    return ok



def check_pilot(gcs: Gcs, probe: Probe, tl: Timeline, watch, args, deadline: float) -> bool:
    fly(gcs, tl, items=7)
    gcs.wait(lambda m: gcs.seq >= 2, 240, "mission item 2")
    tl.add("check", f"recharge_cmd 40 at mission item {gcs.seq}")
    probe.command_until(40.0, lambda: "RETURNING" in probe.states, timeout=20, every=1.0)
    return pilot_override(gcs, probe, tl, watch, (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ACM["LOITER"]))


def pilot_override(gcs: Gcs, probe: Probe, tl: Timeline, watch, loiter: tuple[float, ...]) -> bool:
    """Once the autopilot flies the bridge's RTL, the ground station switches to LOITER (DO_SET_MODE `loiter`):
    the bridge must stop its cycle, send nothing more and refuse new requests."""
    gcs.wait(lambda m: gcs.mode == "RTL", 30, "RTL")
    gcs.idle(3.0)
    tl.add("check", "the ground station switches to LOITER during the bridge's return")
    result = gcs.command(M.MAV_CMD_DO_SET_MODE, *loiter)
    tl.add("check", f"DO_SET_MODE LOITER -> {result}")
    gcs.wait(lambda m: (watch() or True) and probe.diag().get("cycles_overridden") == "1", 30,
             "the bridge to see the override")
    sent_before = int(probe.diag().get("commands_sent", 0))
    tl.add("check", "recharge_cmd 40, ten times, while the ground station has the vehicle")
    for _ in range(10):
        probe.send(40.0)
        gcs.idle(1.0)
        watch()
    d = probe.diag()
    ok = (int(d.get("commands_sent", 0)) == sent_before and int(d.get("recharge_cmd_pilot", 0)) >= 1
          and gcs.mode == "LOITER" and bool(gcs.armed) and d.get("cycles_started") == "1")
    tl.add("check", f"vehicle in {gcs.mode}, armed {gcs.armed}; bridge: {d.get('last_outcome')}; refused "
                    f"{d.get('recharge_cmd_pilot')} requests, commands sent after the override "
                    f"{int(d.get('commands_sent', 0)) - sent_before}, cycles started {d.get('cycles_started')}")
    return ok


if __name__ == "__main__":
    sys.exit(main())
