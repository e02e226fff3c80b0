"""The pad protocol's messages (charger_node <-> drones), diagnostic_msgs only.

Drone -> `pads/request` (diagnostic_msgs/DiagnosticStatus): `name` is the verb
(`request`, `alive` or `release`), `hardware_id` the drone's id, `values` the
belief as KeyValue `mean` and `var` (% and %^2; not needed for `release`).

charger_node -> `pads/grant` (DiagnosticStatus): `name` is the event (`grant`,
`revoke`, `dropped`, `rejected`), `hardware_id` the drone, `values` `pad` (index,
-1 for none) and `reason`; `level` OK for a grant, WARN otherwise.

charger_node -> `pads/status` (diagnostic_msgs/DiagnosticArray): one status per
pad (`pad_<k>`: OK free or held, ERROR out of service; value `holder`) and one
`queue` (value `order`: the queued drones, comma-separated, in grant order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

VERBS = ("request", "alive", "release")
#: Requests and grants are orders: reliable, never dropped by a busy reader.
PAD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)


@dataclass(frozen=True)
class PadMessage:
    verb: str
    drone: str
    mean: float = math.nan
    var: float = math.nan


def pad_service(pad: int) -> str:
    """The std_srvs/SetBool service that takes pad `pad` out of service (data: false) or back."""
    return f"pads/pad_{pad}/set_in_service"


def request_msg(verb: str, drone: str, mean: float = math.nan, var: float = math.nan) -> DiagnosticStatus:
    values = [] if verb == "release" else [KeyValue(key="mean", value=repr(float(mean))),
                                           KeyValue(key="var", value=repr(float(var)))]
    return DiagnosticStatus(level=DiagnosticStatus.OK, name=verb, hardware_id=drone, values=values)


def parse_request(msg: DiagnosticStatus) -> PadMessage:
    """The verb, drone and belief of a request message; ValueError saying what is wrong."""
    if msg.name not in VERBS:
        raise ValueError(f"unknown verb {msg.name!r} (expected one of {', '.join(VERBS)})")
    if not msg.hardware_id:
        raise ValueError("hardware_id (the drone's id) is empty")
    if msg.name == "release":
        return PadMessage("release", msg.hardware_id)
    kv = {v.key: v.value for v in msg.values}
    try:
        mean, var = float(kv["mean"]), float(kv["var"])
    except KeyError as exc:
        raise ValueError(f"{msg.name} from {msg.hardware_id} lacks the value {exc.args[0]!r}") from None
    except ValueError:
        raise ValueError(f"{msg.name} from {msg.hardware_id}: mean and var must be numbers") from None
    return PadMessage(msg.name, msg.hardware_id, mean, var)


def event_msg(kind: str, drone: str, pad: int = -1, reason: str = "") -> DiagnosticStatus:
    level = DiagnosticStatus.OK if kind == "grant" else DiagnosticStatus.WARN
    return DiagnosticStatus(level=level, name=kind, hardware_id=drone, message=reason,
                            values=[KeyValue(key="pad", value=str(pad)), KeyValue(key="reason", value=reason)])


def parse_event(msg: DiagnosticStatus) -> tuple[str, str, int, str]:
    """(kind, drone, pad, reason) of a `pads/grant` message."""
    kv = {v.key: v.value for v in msg.values}
    return msg.name, msg.hardware_id, int(kv.get("pad", "-1")), kv.get("reason", "")


def status_msg(stamp, pads: list[tuple[str | None, bool]], queue: list[str]) -> DiagnosticArray:
    """One status per pad ((holder or None, in service)) and one for the queue."""
    out = DiagnosticArray()
    out.header.stamp = stamp
    for k, (holder, ok) in enumerate(pads):
        level = DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR
        text = "out of service" if not ok else (f"held by {holder}" if holder else "free")
        out.status.append(DiagnosticStatus(level=level, name=f"pad_{k}", message=text,
                                           values=[KeyValue(key="holder", value=holder or "")]))
    out.status.append(DiagnosticStatus(level=DiagnosticStatus.OK, name="queue", message=f"{len(queue)} waiting",
                                       values=[KeyValue(key="order", value=",".join(queue))]))
    return out
