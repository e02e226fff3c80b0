"""A MAVLink 2 autopilot emulator for testing the bridge (not a flight simulator).

It speaks real MAVLink 2 (pymavlink, ardupilotmega dialect) over UDP and TCP
and behaves like an ArduCopter seen from a companion computer (with
`autopilot="px4"`, `EmulatorConfig.px4()` or `--autopilot px4`: like PX4 v1.15.2
as measured in SITL, sim/emulated_px4.py):

* HEARTBEAT (1 Hz) with the armed flag, the ArduCopter custom mode and
  system_status (CRITICAL while a battery failsafe is latched);
* SYS_STATUS and BATTERY_STATUS only once asked with SET_MESSAGE_INTERVAL
  (as ArduPilot SITL), from the core's battery dynamics
  (drone_energy.model.next_level: one model step of consumption
  D ~ N(mean_consumption, sd_consumption) per `step_period` s while airborne)
  with gauge noise N(0, sd_observation) per message, cell voltages on
  msg_adapters.battery.OcvCurve; the first `boot_unknown`
  battery messages are those of a booting autopilot (0 V, -1 %);
* GLOBAL_POSITION_INT (with time_boot_ms), HOME_POSITION, MISSION_CURRENT
  once asked, STATUSTEXT; a mission upload (MISSION_COUNT, MISSION_ITEM_INT);
* COMMAND_LONG with COMMAND_ACK: NAV_RETURN_TO_LAUNCH, NAV_LAND,
  NAV_TAKEOFF, DO_SET_MODE, COMPONENT_ARM_DISARM, DO_SET_MISSION_CURRENT,
  SET_MESSAGE_INTERVAL, BATTERY_RESET (param1 mask, param2 percent);
  SET_MODE (no ACK); the vehicle's behaviour (missions, battery failsafe,
  pre-arm delay, analog monitor, reboot, charging pad) is sim/emulated_copter.py;
* fault injection: drop the link for N s, garbage bytes, malformed packets,
  NACK a command, delay or swallow an ACK; deny commands for good;
* optional MAVLink 2 signing: everything sent is signed, unsigned or wrongly
  signed messages are ignored and counted.

About 600 lines: the sockets, the fault injection and the command line of
one test double; the vehicle's behaviour is its own module.

Messages are built with pymavlink's `*_encode` (keywords) and sent with
`mav.send`, which numbers and signs them per link. Run it with
`autopilot_emulator --tcp 5760 --udp 14550` (see --help), or in a test as
`Emulator(EmulatorConfig(...)).start()`.

Size (over 450 lines): one MAVLink endpoint (transports, stream intervals, command
handlers with their ACKs); the vehicle's behaviour is already its own module, sim/emulated_copter.py.
"""

from __future__ import annotations

import argparse
import json
import math
import selectors
import signal
import socket
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drone_energy.config import load_params
from drone_energy.model import FULL, ModelParams
from msg_adapters.mavlink_vehicle import command_name, reply_name
from msg_adapters.mavlink_wire import load_signing_key, mavlink2, setup_signing, signing_counts
from sim.emulated_copter import Copter
from sim.emulated_px4 import Px4

VEHICLES = {"ardupilot": Copter, "px4": Px4}


@dataclass
class EmulatorConfig:
    host: str = "127.0.0.1"
    tcp_port: int | None = None  # listen for one TCP client at a time
    udp_port: int | None = None  # listen on UDP; reply to the last sender
    udp_out: tuple[str, int] | None = None  # send UDP to this address (as PX4 does to 14540)
    autopilot: str = "ardupilot"  # ardupilot (ArduCopter 4.6, sim/emulated_copter.py) | px4 (v1.15, sim/emulated_px4.py)
    system_id: int = 1
    component_id: int = 1
    seed: int = 0
    params: ModelParams = field(default_factory=ModelParams)
    initial_level: float | None = None  # None: drawn from N(initial_mean, initial_sd)
    step_period: float = 1.0  # s of wall time per model step of consumption while airborne
    start_flying: bool = True  # armed and airborne in AUTO at start
    heartbeat_period: float = 1.0
    stream_rate: float = 0.0  # Hz of battery messages before anyone asks (ArduPilot: 0)
    boot_unknown: int = 2  # first battery messages with 0 V and -1 %
    cells: int = 4
    capacity_mah: float = 5000.0
    flying_current: float = 15.0  # A while airborne
    rtl_duration: float = 3.0  # s flying home before the landing starts
    land_duration: float = 2.0  # s from the landing start to touchdown (then disarmed)
    takeoff_duration: float = 2.0  # s from the takeoff to cruising
    pad_rate: float = 0.0  # % per s gained while landed and disarmed (a charging pad); 0: none
    home: tuple[float, float] = (-35.363262, 149.165237)  # deg (ArduPilot SITL's default home)
    home_alt: float = 584.0  # m above mean sea level (ArduPilot SITL's default home)
    away_m: float = 120.0  # m east of home while flying the mission
    mission_items: int = 0  # items after home (seq 1..n); 0: no mission
    item_duration: float = 2.0  # s per mission item in AUTO
    arm_delay: float = 0.0  # s after boot before the pre-arm checks pass (SITL at speed 1: 24-43 s)
    low_mah: float = 0.0  # BATT_LOW_MAH: remaining mAh of the low failsafe; 0: off
    crt_mah: float = 0.0  # BATT_CRT_MAH: remaining mAh of the critical failsafe; 0: off
    low_action: str = "RTL"  # BATT_FS_LOW_ACT as a mode name; "": warn only
    crt_action: str = "LAND"  # BATT_FS_CRT_ACT as a mode name; "": warn only
    monitor: str = "smart"  # smart (the gauge follows the pack) | analog (BATT_MONITOR 3/4: mAh since boot)
    deny: dict[int, int] = field(default_factory=dict)  # command -> MAV_RESULT, for good
    signing_key: bytes | None = None
    preflight_disarm: float = 10.0  # PX4: s armed on the ground before it disarms by itself (COM_DISARM_PRFLT)

    @classmethod
    def px4(cls, **kw: Any) -> EmulatorConfig:
        """The PX4 personality (PX4_DEFAULTS) with `kw` on top."""
        return cls(**{**PX4_DEFAULTS, **kw})


#: PX4 SIH's home (SIH_LOC_LAT0 / LON0 / H0) and the failsafe actions of COM_LOW_BAT_ACT 3 (return at
#: critical; low only warns).
PX4_DEFAULTS: dict[str, Any] = dict(autopilot="px4", home=(47.397742, 8.545594), home_alt=32.34, low_action="",
                                    crt_action="RTL")


class _Transport:
    """One byte stream with its own pymavlink parser/encoder."""

    def __init__(self, name: str, cfg: EmulatorConfig) -> None:
        self.name = name
        self.mav = mavlink2.MAVLink(self, srcSystem=cfg.system_id, srcComponent=cfg.component_id)
        self.mav.robust_parsing = True
        if cfg.signing_key is not None:
            setup_signing(self.mav, cfg.signing_key, link_id=0, now=time.time())
        self.out: list[bytes] = []

    def write(self, buf: bytes) -> None:  # pymavlink's MAVLink.send writes here
        self.out.append(bytes(buf))


class Emulator:
    def __init__(self, config: EmulatorConfig) -> None:
        if config.autopilot not in VEHICLES:
            raise ValueError(f"autopilot must be one of {tuple(VEHICLES)}, got {config.autopilot!r}")
        vehicle = VEHICLES[config.autopilot]
        if config.monitor not in ("smart", "analog"):
            raise ValueError(f"monitor must be smart or analog, got {config.monitor!r}")
        for action in (config.low_action, config.crt_action):
            if action and action not in vehicle.MODES:
                raise ValueError(f"unknown failsafe action {action!r} (a {config.autopilot} mode name)")
        self.cfg = config
        self.faults = np.random.default_rng([config.seed, 2])
        self.lock = threading.RLock()
        self.tcp = _Transport("tcp", config)
        self.udp = _Transport("udp", config)
        self.events: list[tuple[float, str]] = []
        self.t0 = time.monotonic()
        encoder = mavlink2.MAVLink(None, srcSystem=config.system_id, srcComponent=config.component_id)  # builds, never sends
        self.vehicle = vehicle(config, encoder, self._send, self._event)
        # fault injection
        self.drop_until = -math.inf
        self.nacks: dict[int, list[int]] = {}  # command -> results to answer next (one each)
        self.swallow: dict[int, int] = {}  # command -> ACKs to swallow
        self.ack_delays: dict[int, list[float]] = {}  # command -> delays for the next ACKs
        self.pending_acks: list[tuple[float, Any]] = []  # (due, message)
        # records for tests
        self.commands: list[tuple[float, int, int]] = []  # (time, command, result)
        self.counters = {"bad_data": 0, "errors": 0, "set_mode": 0, "received": 0}
        self._sig_base = [0, 0]
        # sockets
        self.sel = selectors.DefaultSelector()
        self.tcp_listen: socket.socket | None = None
        self.tcp_client: socket.socket | None = None
        self.udp_sock: socket.socket | None = None
        self.udp_peer: tuple[str, int] | None = config.udp_out
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> None:
        c = self.cfg
        if c.tcp_port is not None:
            self._listen_tcp()
        if c.udp_port is not None or c.udp_out is not None:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((c.host, c.udp_port or 0))
            s.setblocking(False)
            self.udp_sock = s
            self.sel.register(s, selectors.EVENT_READ, "udp")

    def _listen_tcp(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind((self.cfg.host, self.cfg.tcp_port))
        s.listen(1)
        s.setblocking(False)
        self.tcp_listen = s
        self.sel.register(s, selectors.EVENT_READ, "accept")

    def start(self) -> Emulator:
        self.open()
        self._thread = threading.Thread(target=self.run, name="autopilot-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        self.close()

    def close(self) -> None:
        for s in (self.tcp_client, self.tcp_listen, self.udp_sock):
            if s is not None:
                try:
                    self.sel.unregister(s)
                except (KeyError, ValueError):
                    pass
                s.close()
        self.tcp_client = self.tcp_listen = self.udp_sock = None

    def run(self) -> None:
        while not self._stop.is_set():
            try:
                self._once(0.01)
            except Exception as exc:  # noqa: BLE001 - the emulator keeps serving, and says so
                self.counters["errors"] += 1
                self._event(f"error: {type(exc).__name__}: {exc}")

    def _once(self, timeout: float) -> None:
        for key, _ in self.sel.select(timeout):
            self._readable(key.data, key.fileobj)
        with self.lock:
            now = time.monotonic()
            self.vehicle.advance(now)
            self.vehicle.telemetry(now)
            self._flush_acks(now)
            self._flush()

    # ------------------------------------------------------------------ fault injection (thread-safe)

    def drop_link(self, seconds: float) -> None:
        """Silence both ways for `seconds`; a TCP client is disconnected and refused meanwhile."""
        with self.lock:
            self.drop_until = time.monotonic() + seconds
            self._event(f"link dropped for {seconds:.1f} s")
            self._close_tcp_client()

    def send_garbage(self, nbytes: int = 256) -> None:
        """Random bytes, some of them MAVLink start markers, on every open link."""
        with self.lock:
            data = bytearray(self.faults.integers(0, 256, nbytes, dtype=np.uint8).tobytes())
            for i in range(0, len(data), 17):
                data[i] = 0xFD  # start-of-frame markers, so the parser tries and fails
            self._raw(bytes(data))
            self._event(f"sent {nbytes} garbage bytes")

    def send_malformed(self) -> None:
        """Framed packets that are wrong: bad CRC, truncated, unknown id, absurd battery fields."""
        with self.lock:
            for t in self._transports():
                good = self.vehicle.battery_status().pack(t.mav)
                bad_crc = bytearray(good)
                bad_crc[-1] ^= 0xFF
                t.out.append(bytes(bad_crc))
                t.out.append(good[: len(good) // 2])
                t.out.append(bytes([0xFD, 4, 0, 0, 7, self.cfg.system_id, 1, 0xAB, 0xCD, 0xEF, 1, 2, 3, 4, 0, 0]))
                absurd = t.mav.battery_status_encode(
                    id=0, battery_function=0, type=99, temperature=-32768, voltages=[0] * 10, current_battery=-32768,
                    current_consumed=-5, energy_consumed=-7, battery_remaining=-100, time_remaining=-1, charge_state=250,
                    voltages_ext=[0, 0, 0, 0], mode=99, fault_bitmask=0xFFFFFFFF)
                t.out.append(absurd.pack(t.mav))
                hb = t.mav.heartbeat_encode(type=250, autopilot=250, base_mode=255, custom_mode=0xFFFFFFFF,
                                            system_status=250, mavlink_version=3)
                t.out.append(hb.pack(t.mav))
            self._event("sent malformed packets")

    def nack_next(self, command: int, result: int = mavlink2.MAV_RESULT_DENIED, count: int = 1) -> None:
        with self.lock:
            self.nacks.setdefault(command, []).extend([result] * count)

    def swallow_acks(self, command: int, count: int = 1) -> None:
        with self.lock:
            self.swallow[command] = self.swallow.get(command, 0) + count

    def delay_acks(self, command: int, seconds: float, count: int = 1) -> None:
        with self.lock:
            self.ack_delays.setdefault(command, []).extend([seconds] * count)

    def set_level(self, percent: float) -> None:
        """The pack's true level; an analog monitor's gauge follows (as after a BATTERY_RESET)."""
        with self.lock:
            v = self.vehicle
            v.level = float(np.clip(percent, 0.0, FULL))
            v.consumed_mah = (FULL - v.level) / FULL * self.cfg.capacity_mah

    def pilot_mode(self, name: str) -> None:
        """The pilot's RC mode switch: a mode change that no MAVLink command made."""
        with self.lock:
            self.vehicle.set_mode(name, time.monotonic())

    def reboot(self, level: float | None = None) -> None:
        """A new boot of the autopilot (as SITL's, the TCP client is dropped); `level`: a swapped pack's %."""
        with self.lock:
            self.vehicle.reboot(level)
            self._close_tcp_client()
            self.pending_acks.clear()

    # ------------------------------------------------------------------ state for tests

    def snapshot(self) -> dict[str, Any]:
        with self.lock:
            bad, unsigned = self.signing_rejects()
            v = self.vehicle
            return {
                "level": v.level,
                "gauge": v.gauge,
                "armed": v.armed,
                "airborne": v.airborne,
                "mode": v.mode_name,
                "phase": v.phase,
                "steps": v.steps,
                "position": v.position,
                "at_home": v.position == v.home,
                "mission_seq": v.mission_seq,
                "mission_sets": list(v.mission_sets),
                "failsafe": v.failsafe,
                "boots": v.boots,
                "battery_resets": list(v.battery_resets),
                "commands": list(self.commands),
                "bad_signature": bad,
                "unsigned_rejected": unsigned,
                **self.counters,
            }

    def signing_rejects(self) -> tuple[int, int]:
        bad, unsigned = self._sig_base
        for t in (self.tcp, self.udp):
            b, u = signing_counts(t.mav)
            bad, unsigned = bad + b, unsigned + u
        return bad, unsigned

    def commands_of(self, command: int) -> list[tuple[float, int, int]]:
        with self.lock:
            return [c for c in self.commands if c[1] == command]

    # ------------------------------------------------------------------ sockets

    def _dropped(self) -> bool:
        return time.monotonic() < self.drop_until

    def _readable(self, kind: str, sock: Any) -> None:
        if kind == "accept":
            try:
                client, _ = sock.accept()
            except OSError:
                return
            if self._dropped():
                client.close()  # the link is down: refuse
                return
            self._close_tcp_client()
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.tcp_client = client
            self._reset_transport("tcp")
            self.sel.register(client, selectors.EVENT_READ, "tcp")
            self._event("tcp client connected")
        elif kind == "tcp":
            try:
                data = sock.recv(4096)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                self._close_tcp_client()
                return
            if not self._dropped():
                self._parse(self.tcp, data)
        elif kind == "udp":
            try:
                data, addr = sock.recvfrom(65535)
            except OSError:
                return
            if self._dropped():
                return
            if self.cfg.udp_out is None:
                self.udp_peer = addr
            self._parse(self.udp, data)

    def _reset_transport(self, name: str) -> None:
        # A new TCP client is a new stream: a fresh parser (and signing stream state).
        old = self.tcp
        b, u = signing_counts(old.mav)
        self._sig_base = [self._sig_base[0] + b, self._sig_base[1] + u]
        self.tcp = _Transport(name, self.cfg)

    def _close_tcp_client(self) -> None:
        if self.tcp_client is not None:
            try:
                self.sel.unregister(self.tcp_client)
            except (KeyError, ValueError):
                pass
            self.tcp_client.close()
            self.tcp_client = None
            self._event("tcp client disconnected")

    def _transports(self) -> list[_Transport]:
        out = []
        if self.tcp_client is not None:
            out.append(self.tcp)
        if self.udp_sock is not None and self.udp_peer is not None:
            out.append(self.udp)
        return out

    def _send(self, msg: Any) -> None:
        if self._dropped():
            return
        for t in self._transports():
            t.mav.send(msg)  # packs with this link's sequence number and signing, writes to t.out

    def _raw(self, data: bytes) -> None:
        for t in self._transports():
            t.out.append(data)

    def _flush(self) -> None:
        if self._dropped():
            self.tcp.out.clear()
            self.udp.out.clear()
            return
        if self.tcp.out and self.tcp_client is not None:
            data = b"".join(self.tcp.out)
            self.tcp.out.clear()
            try:
                self.tcp_client.sendall(data)
            except OSError:
                self._close_tcp_client()
        self.tcp.out.clear()
        if self.udp.out and self.udp_sock is not None and self.udp_peer is not None:
            for packet in self.udp.out:
                try:
                    self.udp_sock.sendto(packet, self.udp_peer)
                except OSError:
                    pass
        self.udp.out.clear()

    def _parse(self, t: _Transport, data: bytes) -> None:
        try:
            msgs = t.mav.parse_buffer(data) or []
        except Exception:  # noqa: BLE001
            self.counters["bad_data"] += 1
            return
        for msg in msgs:
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.counters["bad_data"] += 1
                continue
            self.counters["received"] += 1
            try:
                self._handle(msg)
            except Exception as exc:  # noqa: BLE001
                self.counters["errors"] += 1
                self._event(f"error handling {kind}: {exc}")

    # ------------------------------------------------------------------ vehicle

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "COMMAND_LONG":
            if msg.target_system not in (0, self.cfg.system_id):
                return
            self._command(msg)
        elif kind == "SET_MODE":
            if msg.target_system in (0, self.cfg.system_id):
                self.counters["set_mode"] += 1
                mode = self.vehicle.mode_of(int(msg.custom_mode))
                if mode:
                    self.vehicle.set_mode(mode, time.monotonic())
        elif kind == "MISSION_SET_CURRENT":
            if msg.target_system in (0, self.cfg.system_id):
                self.vehicle.set_mission_current(int(msg.seq), time.monotonic())
        elif kind in ("MISSION_COUNT", "MISSION_ITEM_INT"):
            if msg.target_system in (0, self.cfg.system_id):
                self.vehicle.on_mission_upload(msg)
        elif kind == "PARAM_REQUEST_READ":
            if msg.target_system in (0, self.cfg.system_id):
                self._send(self.vehicle.param(msg.param_id))

    def _command(self, msg: Any) -> None:
        now = time.monotonic()
        cmd = int(msg.command)
        if self.nacks.get(cmd):
            result = self.nacks[cmd].pop(0)
        elif cmd in self.cfg.deny:
            result = self.cfg.deny[cmd]
        else:
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
            result = self.vehicle.execute(cmd, params, now)
        self.commands.append((now, cmd, result))
        self._event(f"{command_name(cmd)} -> {reply_name(result)}")
        if self.swallow.get(cmd, 0) > 0:
            self.swallow[cmd] -= 1
            return
        ack = self.vehicle.mav.command_ack_encode(command=cmd, result=result, progress=0, result_param2=0,
                                              target_system=msg.get_srcSystem(), target_component=msg.get_srcComponent())
        delay = self.ack_delays[cmd].pop(0) if self.ack_delays.get(cmd) else 0.0
        self.pending_acks.append((now + delay, ack))

    def _flush_acks(self, now: float) -> None:
        due = [a for a in self.pending_acks if a[0] <= now]
        if due:
            self.pending_acks = [a for a in self.pending_acks if a[0] > now]
            for _, ack in due:
                self._send(ack)

    def _event(self, text: str) -> None:
        self.events.append((time.monotonic() - self.t0, text))
        del self.events[:-500]


# ---------------------------------------------------------------------- command line


def _result(text: str) -> int:
    value = getattr(mavlink2, f"MAV_RESULT_{text.upper()}", None)
    return int(value) if value is not None else int(text)


def _fault(text: str) -> dict[str, str]:
    kind, _, rest = text.partition(":")
    spec = dict(kv.split("=", 1) for kv in rest.split(",") if kv)
    spec["kind"] = kind
    return spec


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="autopilot_emulator", description=__doc__.split("\n\n")[0])
    ap.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    ap.add_argument("--autopilot", choices=tuple(VEHICLES), default="ardupilot",
                    help="ardupilot (ArduCopter 4.6) or px4 (PX4 v1.15 as measured in SITL; PX4 SIH home)")
    ap.add_argument("--tcp", type=int, help="TCP port to serve (one client at a time), e.g. 5760")
    ap.add_argument("--udp", type=int, help="UDP port to listen on; replies go to the last sender")
    ap.add_argument("--udp-out", help="HOST:PORT to send UDP to (PX4-style, e.g. 127.0.0.1:14540)")
    ap.add_argument("--config", help="config YAML whose model: section drives the battery (default: embedded)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--initial-level", type=float, help="start level in %% (default: drawn from the model)")
    ap.add_argument("--step-period", type=float, default=1.0, help="s of wall time per model step while airborne")
    ap.add_argument("--on-ground", action="store_true", help="start landed and disarmed (default: flying in AUTO)")
    ap.add_argument("--stream-rate", type=float, default=0.0, help="Hz of battery messages before any request")
    ap.add_argument("--boot-unknown", type=int, default=2, help="first battery messages that read 0 V, -1 %%")
    ap.add_argument("--rtl-duration", type=float, default=3.0)
    ap.add_argument("--land-duration", type=float, default=2.0)
    ap.add_argument("--takeoff-duration", type=float, default=2.0)
    ap.add_argument("--pad-rate", type=float, default=0.0, help="%%/s gained on a charging pad while landed and disarmed")
    ap.add_argument("--mission-items", type=int, default=0, help="mission items flown in AUTO (0: no mission)")
    ap.add_argument("--item-duration", type=float, default=2.0, help="s per mission item")
    ap.add_argument("--away-m", type=float, default=120.0, help="m from home while flying the mission")
    ap.add_argument("--arm-delay", type=float, default=0.0, help="s after boot before the pre-arm checks pass")
    ap.add_argument("--low-mah", type=float, default=0.0, help="BATT_LOW_MAH (remaining mAh; 0: off)")
    ap.add_argument("--crt-mah", type=float, default=0.0, help="BATT_CRT_MAH (remaining mAh; 0: off)")
    ap.add_argument("--monitor", choices=("smart", "analog"), default="smart", help="analog: mAh since boot (BATT_MONITOR 4)")
    ap.add_argument("--deny", action="append", default=[], metavar="CMD[=RESULT]", help="always refuse a command id")
    ap.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="drop:at=S,for=S | garbage:at=S,bytes=N | malformed:at=S | nack:cmd=N,result=DENIED[,count=N] | "
        "delay:cmd=N,s=S[,count=N] | swallow:cmd=N[,count=N]",
    )
    ap.add_argument("--signing-key-file", help="MAVLink 2 signing key (64 hex digits or a passphrase)")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.tcp is None and args.udp is None and args.udp_out is None:
        print("autopilot_emulator: error: give --tcp, --udp or --udp-out", file=sys.stderr)
        return 2
    try:
        params = load_params(args.config) if args.config else ModelParams()
        key = load_signing_key(args.signing_key_file) if args.signing_key_file else None
        deny = {}
        for d in args.deny:
            cmd, _, res = d.partition("=")
            deny[int(cmd)] = _result(res) if res else mavlink2.MAV_RESULT_DENIED
        faults = [_fault(f) for f in args.fault]
        udp_out = None
        if args.udp_out:
            host, _, port = args.udp_out.rpartition(":")
            udp_out = (host, int(port))
    except (ValueError, KeyError, OSError) as exc:
        print(f"autopilot_emulator: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a ConfigError
        print(f"autopilot_emulator: error: {exc}", file=sys.stderr)
        return 2
    make = EmulatorConfig.px4 if args.autopilot == "px4" else EmulatorConfig
    cfg = make(
        host=args.host, tcp_port=args.tcp, udp_port=args.udp, udp_out=udp_out, seed=args.seed, params=params,
        initial_level=args.initial_level, step_period=args.step_period, start_flying=not args.on_ground,
        stream_rate=args.stream_rate, boot_unknown=args.boot_unknown, rtl_duration=args.rtl_duration,
        land_duration=args.land_duration, takeoff_duration=args.takeoff_duration, pad_rate=args.pad_rate, deny=deny,
        signing_key=key, mission_items=args.mission_items, item_duration=args.item_duration, away_m=args.away_m,
        arm_delay=args.arm_delay, low_mah=args.low_mah, crt_mah=args.crt_mah, monitor=args.monitor,
    )
    try:
        emu = Emulator(cfg)
        emu.open()
    except (OSError, ValueError) as exc:
        print(f"autopilot_emulator: error: cannot start: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    print(f"autopilot_emulator: serving tcp={args.tcp} udp={args.udp} udp_out={args.udp_out} "
          f"level={emu.vehicle.level:.1f} %", flush=True)
    start = time.monotonic()
    todo = sorted(faults, key=lambda f: float(f.get("at", 0)))
    while not stop.is_set():
        emu._once(0.01)
        elapsed = time.monotonic() - start
        while todo and float(todo[0].get("at", 0)) <= elapsed:
            _apply(emu, todo.pop(0))
    emu.close()
    print(json.dumps({k: v for k, v in emu.snapshot().items() if k != "commands"}), flush=True)
    return 0


def _apply(emu: Emulator, f: dict[str, str]) -> None:
    kind = f["kind"]
    if kind == "drop":
        emu.drop_link(float(f.get("for", 3)))
    elif kind == "garbage":
        emu.send_garbage(int(f.get("bytes", 256)))
    elif kind == "malformed":
        emu.send_malformed()
    elif kind == "nack":
        emu.nack_next(int(f["cmd"]), _result(f.get("result", "DENIED")), int(f.get("count", 1)))
    elif kind == "delay":
        emu.delay_acks(int(f["cmd"]), float(f.get("s", 2)), int(f.get("count", 1)))
    elif kind == "swallow":
        emu.swallow_acks(int(f["cmd"]), int(f.get("count", 1)))


if __name__ == "__main__":
    sys.exit(main())

