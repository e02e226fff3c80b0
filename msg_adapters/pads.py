"""The pad protocol's messages (charger_node <-> drones), diagnostic_msgs only.

Drone -> `pads/request` (diagnostic_msgs/DiagnosticStatus): `name` is the verb
(`request`, `alive`, `release`, or `none`: a lockstep round report of a flying
drone that asks for nothing), `hardware_id` the drone's id, `values` the belief
as KeyValue `mean` and `var` (% and %^2; not needed for `release`) and, in
lockstep, `step` (the step the message is for).

charger_node -> `pads/grant` (DiagnosticStatus): `name` is the event (`grant`,
`revoke`, `dropped`, `rejected`, or in lockstep `queued`: not granted this
round), `hardware_id` the drone, `values` `pad` (index, -1 for none), `reason`
and `step` (lockstep: the round answered; -1 otherwise); `level` OK for a grant
and `queued`, WARN otherwise.

Drones in namespaces reach a charger_node in the root namespace at the absolute
`REQUEST_TOPIC` and `GRANT_TOPIC`.

charger_node -> `pads/status` (diagnostic_msgs/DiagnosticArray): one status per
pad (`pad_<k>`: OK free or held, ERROR out of service; value `holder`) and one
`queue` (value `order`: the queued drones, comma-separated, in grant order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from drone_energy.pads.allocator import Event
from drone_energy.pads.rounds import GRANT_TOPIC, REQUEST_TOPIC, STATUS_TOPIC

__all__ = ["GRANT_TOPIC", "PAD_QOS", "REQUEST_TOPIC", "STATUS_TOPIC", "VERBS", "PadMessage", "event_msg",
           "pad_service", "parse_event", "parse_request", "request_msg", "status_msg"]

VERBS = ("request", "alive", "release", "none")
#: Requests and grants are orders: reliable, never dropped by a busy reader.
PAD_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)


@dataclass(frozen=True)
class PadMessage:
    verb: str
    drone: str
    mean: float = math.nan
    var: float = math.nan
    step: int = -1  # -1: not a lockstep round message


def pad_service(pad: int) -> str:
    """The std_srvs/SetBool service that takes pad `pad` out of service (data: false) or back."""
    return f"pads/pad_{pad}/set_in_service"


def request_msg(verb: str, drone: str, mean: float = math.nan, var: float = math.nan,
                step: int = -1) -> DiagnosticStatus:
    values = [] if verb == "release" else [KeyValue(key="mean", value=repr(float(mean))),
                                           KeyValue(key="var", value=repr(float(var)))]
    if step >= 0:
        values.append(KeyValue(key="step", value=str(int(step))))
    return DiagnosticStatus(level=DiagnosticStatus.OK, name=verb, hardware_id=drone, values=values)


def parse_request(msg: DiagnosticStatus) -> PadMessage:
    """The verb, drone and belief of a request message; ValueError saying what is wrong."""
    if msg.name not in VERBS:
        raise ValueError(f"unknown verb {msg.name!r} (expected one of {', '.join(VERBS)})")
    if not msg.hardware_id:
        raise ValueError("hardware_id (the drone's id) is empty")
    kv = {v.key: v.value for v in msg.values}
    try:
        step = int(kv.get("step", "-1"))
    except ValueError:
        raise ValueError(f"{msg.name} from {msg.hardware_id}: step must be an integer") from None
    if msg.name == "release":
        return PadMessage("release", msg.hardware_id, step=step)
    try:
        mean, var = float(kv["mean"]), float(kv["var"])
    except KeyError as exc:
        raise ValueError(f"{msg.name} from {msg.hardware_id} lacks the value {exc.args[0]!r}") from None
    except ValueError:
        raise ValueError(f"{msg.name} from {msg.hardware_id}: mean and var must be numbers") from None
    return PadMessage(msg.name, msg.hardware_id, mean, var, step)


def event_msg(kind: str, drone: str, pad: int = -1, reason: str = "", step: int = -1) -> DiagnosticStatus:
    level = DiagnosticStatus.OK if kind in ("grant", "queued") else DiagnosticStatus.WARN
    return DiagnosticStatus(level=level, name=kind, hardware_id=drone, message=reason,
                            values=[KeyValue(key="pad", value=str(pad)), KeyValue(key="reason", value=reason),
                                    KeyValue(key="step", value=str(step))])


def parse_event(msg: DiagnosticStatus) -> Event:
    """The `pads/grant` message as the allocator's Event; ValueError if pad or step is not an integer."""
    kv = {v.key: v.value for v in msg.values}
    try:
        return Event(msg.name, msg.hardware_id, int(kv.get("pad", "-1")), kv.get("reason", ""),
                     int(kv.get("step", "-1")))
    except ValueError:
        raise ValueError(f"{msg.name} for {msg.hardware_id}: pad and step must be integers") from None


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
