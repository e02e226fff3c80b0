"""One MAVLink connection for the bridge: connect, heartbeat, link loss, reconnect, signing.

No ROS: the node calls `poll(now)` from a timer. Nothing here blocks the
caller: connecting (which can take long on a dead TCP host or a serial port)
runs in a short-lived thread, reads are non-blocking and bounded per poll, and
every exception from pymavlink or the socket is caught and counted, never
raised to the caller.

Link states:
    CONNECTING  no open connection yet (retried every reconnect_period)
    WAITING     connection open, no autopilot HEARTBEAT yet
    UP          an autopilot HEARTBEAT within link_timeout
    LOST        no HEARTBEAT for link_timeout: the connection is closed and reopened
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from msg_adapters import mavlink_vehicle
from msg_adapters.mavlink_wire import mavlink2, mavutil, setup_signing, signing_counts


def _known(enum: str) -> frozenset[int]:
    return frozenset(k for k, e in mavlink2.enums[enum].items() if not e.name.endswith("_ENUM_END"))


#: A HEARTBEAT whose fields are outside the protocol's enums is garbled, whatever its CRC says.
_AUTOPILOTS, _TYPES, _STATES = _known("MAV_AUTOPILOT"), _known("MAV_TYPE"), _known("MAV_STATE")

CONNECTING = "CONNECTING"
WAITING = "WAITING"
UP = "UP"
LOST = "LOST"


@dataclass
class LinkCounters:
    messages: int = 0
    bad_data: int = 0
    errors: int = 0  # exceptions from pymavlink or the socket, caught
    connects: int = 0
    connect_failures: int = 0
    link_losses: int = 0
    foreign: int = 0  # messages from other systems, ignored
    heartbeats: int = 0  # the autopilot's, accepted


class MavlinkLink:
    def __init__(
        self,
        connection: str,
        baud: int = 115200,
        source_system: int = 1,
        source_component: int = 191,
        target_system: int = 0,
        heartbeat_period: float = 1.0,
        link_timeout: float = 3.0,
        reconnect_period: float = 1.0,
        signing_key: bytes | None = None,
        signing_link_id: int = 1,
        max_messages_per_poll: int = 200,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.connection = connection
        self._udp = connection.startswith(("udp:", "udpin:", "udpout:", "udpbcast:"))
        self.baud = baud
        self.source_system = source_system
        self.source_component = source_component
        self.want_target_system = target_system
        self.heartbeat_period = heartbeat_period
        self.link_timeout = link_timeout
        self.reconnect_period = reconnect_period
        self.signing_key = signing_key
        self.signing_link_id = signing_link_id
        self.max_messages_per_poll = max_messages_per_poll
        self.log = log or (lambda _text: None)
        self.counters = LinkCounters()
        self.state = CONNECTING
        self.target_system = 0
        self.target_component = 0
        self.last_heartbeat = -float("inf")
        self.last_error = ""
        self._conn: Any = None
        self._closed_by_peer = False
        self._next_connect = -float("inf")
        self._next_heartbeat = -float("inf")
        self._connector: threading.Thread | None = None
        self._connected: Any = None
        self._connect_error = ""
        self._sig_base = (0, 0)  # signing counts of closed connections
        self._autopilot_kind: tuple[int, int] | None = None  # (autopilot, type) of its first HEARTBEAT

    # ------------------------------------------------------------------ public

    @property
    def up(self) -> bool:
        return self.state == UP

    def poll(self, now: float) -> tuple[list[Any], str | None]:
        """Read what arrived; (messages from the autopilot, new link state or None)."""
        before = self.state
        try:
            self._maintain(now)
            msgs = self._read(now) if self._conn is not None else []
            self._check_timeout(now)
            self._heartbeat(now)
        except Exception as exc:  # noqa: BLE001 - nothing from the link may escape
            self._error(f"link: {type(exc).__name__}: {exc}")
            msgs = []
        return msgs, (self.state if self.state != before else None)

    def send_command_long(self, command: int, params: tuple[float, ...], confirmation: int = 0) -> bool:
        p = tuple(float(v) for v in params[:7]) + (0.0,) * (7 - min(7, len(params)))
        return self._send(lambda m: m.send(m.command_long_encode(
            target_system=self.target_system, target_component=self.target_component, command=command,
            confirmation=confirmation & 0xFF, param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4],
            param6=p[5], param7=p[6])))

    def send_message(self, build: Callable[[Any, int, int], Any]) -> bool:
        """Send build(mav, target_system, target_component), a message that is not a COMMAND_LONG."""
        return self._send(lambda m: m.send(build(m, self.target_system, self.target_component)))

    def close(self) -> None:
        self._close()

    @property
    def signing_rejects(self) -> tuple[int, int]:
        bad, unsigned = self._sig_base
        if self._conn is not None:
            b, u = signing_counts(self._conn.mav)
            bad, unsigned = bad + b, unsigned + u
        return bad, unsigned

    # ------------------------------------------------------------------ connect

    def _maintain(self, now: float) -> None:
        if self._closed_by_peer and self._conn is not None:
            self._error("connection closed by the peer")
            self._close()
            self._set_state(LOST if self.state == UP else CONNECTING, now)
        if self._conn is not None:
            return
        if self._connector is not None:
            if self._connector.is_alive():
                return
            self._connector = None
            conn, self._connected = self._connected, None
            if conn is None:
                self.counters.connect_failures += 1
                self._error(f"cannot open {self.connection}: {self._connect_error}")
                self._next_connect = now + self.reconnect_period
                return
            self._adopt(conn, now)
            return
        if now >= self._next_connect:
            self._next_connect = now + self.reconnect_period
            self._connector = threading.Thread(target=self._open, name="mavlink-connect", daemon=True)
            self._connector.start()

    def _open(self) -> None:
        try:
            self._connected = mavutil.mavlink_connection(
                self.connection,
                baud=self.baud,
                source_system=self.source_system,
                source_component=self.source_component,
                retries=0,
                autoreconnect=False,
                robust_parsing=True,
            )
        except Exception as exc:  # noqa: BLE001 - reported by the next poll
            self._connected = None
            self._connect_error = f"{type(exc).__name__}: {exc}"

    def _adopt(self, conn: Any, now: float) -> None:
        # pymavlink's TCP class prints and carries on at EOF; note it instead and reconnect.
        conn.handle_eof = self._peer_closed
        conn.handle_disconnect = self._peer_closed
        if self.signing_key is not None:
            setup_signing(conn.mav, self.signing_key, self.signing_link_id, time.time())
        self._conn = conn
        self._closed_by_peer = False
        self.counters.connects += 1
        self.log(f"opened {self.connection}")
        self._set_state(WAITING, now)
        self._next_heartbeat = now  # introduce ourselves at once (UDP peers learn our address)
        self.last_heartbeat = now  # the link timeout runs from the open

    def _peer_closed(self) -> None:
        self._closed_by_peer = True

    def _close(self) -> None:
        conn, self._conn = self._conn, None
        if conn is None:
            return
        try:
            b, u = signing_counts(conn.mav)
            self._sig_base = (self._sig_base[0] + b, self._sig_base[1] + u)
            conn.close()
        except Exception as exc:  # noqa: BLE001
            self._error(f"close: {exc}")

    # ------------------------------------------------------------------ read

    def _read(self, now: float) -> list[Any]:
        out: list[Any] = []
        for _ in range(self.max_messages_per_poll):
            if self._conn is None or self._closed_by_peer:
                break
            try:
                msg = self._conn.recv_msg()
            except Exception as exc:  # noqa: BLE001 - a garbled stream or a dead socket
                self._error(f"receive: {type(exc).__name__}: {exc}")
                if isinstance(exc, OSError):
                    self._closed_by_peer = True
                break
            if msg is None:
                break
            try:
                kind = msg.get_type()
            except Exception:  # noqa: BLE001
                self.counters.bad_data += 1
                continue
            if kind == "BAD_DATA":
                self.counters.bad_data += 1
                continue
            self.counters.messages += 1
            if self._accept(msg, kind, now):
                out.append(msg)
        return out

    def _accept(self, msg: Any, kind: str, now: float) -> bool:
        try:
            src_system, src_component = msg.get_srcSystem(), msg.get_srcComponent()
        except Exception:  # noqa: BLE001
            return False
        if kind == "HEARTBEAT":
            if (getattr(msg, "autopilot", None) not in _AUTOPILOTS or getattr(msg, "type", None) not in _TYPES
                    or getattr(msg, "system_status", None) not in _STATES):
                self.counters.bad_data += 1
                return False
            hb = mavlink_vehicle.heartbeat(msg)
            if hb is None:
                return False  # a GCS or another onboard computer
            if self.target_system == 0 and self.want_target_system in (0, src_system):
                self.target_system, self.target_component = src_system, src_component
                self.log(f"autopilot found: system {src_system}, component {src_component}")
            if (src_system, src_component) == (self.target_system, self.target_component):
                kind_of = (msg.autopilot, msg.type)
                if self._autopilot_kind is None:
                    self._autopilot_kind = kind_of
                elif kind_of != self._autopilot_kind:
                    self.counters.bad_data += 1  # a garbled HEARTBEAT: not the autopilot we know
                    return False
                self.last_heartbeat = now
                self.counters.heartbeats += 1
                if self.state != UP:
                    self._set_state(UP, now)
                return True
        if self.target_system and src_system == self.target_system:
            return True
        self.counters.foreign += 1
        return False

    def _check_timeout(self, now: float) -> None:
        if self._conn is None or now - self.last_heartbeat <= self.link_timeout:
            return
        was_up = self.state == UP
        if self._udp:
            # UDP has no connection to rebuild, and a closed socket would only lose datagrams.
            if was_up:
                self.log(f"no autopilot HEARTBEAT for {self.link_timeout:.1f} s: link lost, listening on")
                self._set_state(LOST, now)
            return
        self.log(f"no autopilot HEARTBEAT for {self.link_timeout:.1f} s: reopening {self.connection}")
        self._close()
        self._set_state(LOST if was_up else CONNECTING, now)
        self._next_connect = now + (0.0 if was_up else self.reconnect_period)

    # ------------------------------------------------------------------ send

    def _heartbeat(self, now: float) -> None:
        if self._conn is None or now < self._next_heartbeat:
            return
        self._next_heartbeat = now + self.heartbeat_period
        self._send(lambda m: m.send(m.heartbeat_encode(
            type=mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, autopilot=mavlink2.MAV_AUTOPILOT_INVALID, base_mode=0,
            custom_mode=0, system_status=mavlink2.MAV_STATE_ACTIVE)))

    def _send(self, fn: Callable[[Any], None]) -> bool:
        if self._conn is None:
            return False
        try:
            fn(self._conn.mav)
            return True
        except Exception as exc:  # noqa: BLE001
            self._error(f"send: {type(exc).__name__}: {exc}")
            if isinstance(exc, OSError):
                self._closed_by_peer = True
            return False

    # ------------------------------------------------------------------ misc

    def _set_state(self, state: str, now: float) -> None:
        if state == LOST and self.state != LOST:
            self.counters.link_losses += 1
        if state == CONNECTING and self.state == UP:
            self.counters.link_losses += 1
        self.state = state

    def _error(self, text: str) -> None:
        self.counters.errors += 1
        if text != self.last_error:
            self.log(text)
        self.last_error = text

