"""The bridge's /diagnostics status: one level and message, and every counter as a value.

Level, worst first: ERROR when the link is not UP, when the autopilot reports
a failsafe (autopilot.failsafe: critical battery or a CRITICAL system state),
when the autopilot is not the configured vehicle, or when the last cycle
failed or yielded; WARN when the battery is LOW, when a cycle is HELD for an
operator decision, when battery telemetry is missing or a start-up warning
stands (charge_method reset on a vehicle not marked as a simulator); else OK.
"""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from drone_energy.autopilot.failsafe import ERROR, WARN
from drone_energy.autopilot.recharge_cycle import HELD


def _level_and_text(node: Any, now: float) -> tuple[bytes, str]:
    link, cycle, fs = node.link, node.cycle, node.cycle.failsafe
    if not link.up:
        return DiagnosticStatus.ERROR, f"link {link.state}: {link.last_error or 'no autopilot heartbeat'}"
    if fs.level == ERROR:
        return DiagnosticStatus.ERROR, f"autopilot failsafe: {fs.describe()}; the bridge only observes"
    if node.mismatch:
        return DiagnosticStatus.ERROR, node.mismatch
    if cycle.last_outcome.startswith(("failed", "yielded", "overridden")) and not cycle.busy:
        return DiagnosticStatus.ERROR, f"last recharge cycle {cycle.last_outcome}"
    if fs.level == WARN:
        return DiagnosticStatus.WARN, f"autopilot battery {fs.charge_state}, cycle {cycle.state}"
    if cycle.state == HELD:
        why = cycle.hold_reason or f"landed away from a charging site ({cycle.site_text})"
        return DiagnosticStatus.WARN, f"{why}: waiting for charge_site_decision"
    if now - node.last_telemetry > node.p["telemetry_timeout"]:
        return DiagnosticStatus.WARN, "link up, no battery telemetry"
    if node.warnings:
        return DiagnosticStatus.WARN, node.warnings[0]
    return DiagnosticStatus.OK, f"link up, cycle {cycle.state}"


def diagnostic_status(node: Any, now: float) -> DiagnosticStatus:
    """The status of a MavlinkBridge node (its link, cycle, streams and counters)."""
    link, cycle, c = node.link, node.cycle, node.cycle.counters
    fs, r = cycle.failsafe, c.requests
    bad_sig, unsigned = link.signing_rejects
    hb = cycle.heartbeat
    level, text = _level_and_text(node, now)
    values = {
        "connection": node.p["connection"],
        "link_state": link.state,
        "autopilot": f"{link.target_system}/{link.target_component}",
        "heartbeat_age_s": f"{now - link.last_heartbeat:.2f}",
        "link_losses": link.counters.link_losses,
        "connects": link.counters.connects,
        "connect_failures": link.counters.connect_failures,
        "messages": link.counters.messages,
        "heartbeats": link.counters.heartbeats,
        "foreign": link.counters.foreign,
        "bad_data": link.counters.bad_data,
        "link_errors": link.counters.errors,
        "bad_signature": bad_sig,
        "unsigned_rejected": unsigned,
        "streams_accepted": ",".join(sorted(node.streams.accepted)),
        "streams_refused": ",".join(f"{i}:{w}" for i, w in sorted(node.streams.refused.items())),
        "battery_published": node.published,
        "battery_unknown_published": node.unknown_published,
        "autopilot_mode": hb.mode if hb else "",
        "autopilot_armed": hb.armed if hb else "",
        "autopilot_system_status": fs.system_state,
        "autopilot_charge_state": fs.charge_state,
        "autopilot_failsafe": fs.describe() if fs.active else "",
        "failsafe_activations": fs.activations,
        "autopilot_last_warning": fs.last_text,
        "autopilot_reboots": cycle.boot.reboots,
        "ready_to_arm": "" if cycle.ready is None else cycle.ready,
        "mission_seq": "" if cycle.mission_seq is None else cycle.mission_seq,
        "resume_seq": "" if cycle.resume_seq is None else cycle.resume_seq,
        "charging_site": cycle.site_text,
        "home_amsl_m": f"{cycle.home_amsl:.2f}",
        "autopilot_level_pct": f"{cycle.level:.1f}",
        "cycle_state": cycle.state,
        "cycle_target_pct": f"{cycle.target:.1f}",
        "cycles_started": c.started,
        "cycles_completed": c.completed,
        "cycles_failed": c.failed,
        "cycles_yielded": c.yielded,
        "cycles_overridden": c.overridden,
        "cycles_held": c.held,
        "recharge_cmd_ignored": r.ignored,
        "recharge_cmd_busy": r.busy,
        "recharge_cmd_cooldown": r.cooldown,
        "recharge_cmd_below_minimum": r.below_minimum,
        "recharge_cmd_failsafe": r.failsafe,
        "recharge_cmd_pilot": r.pilot,
        "recharge_cmd_invalid": r.invalid,
        "recharge_cmd_clipped": r.clipped,
        "cooldown_left_s": f"{max(0.0, cycle.config.cooldown - (now - cycle.completed_at)):.1f}"
        if math.isfinite(cycle.completed_at) else "0.0",
        "commands_sent": c.commands_sent,
        "command_resends": c.resends,
        "unexpected_acks": c.unexpected_acks,
        "last_outcome": cycle.last_outcome,
        "callback_errors": node.callback_errors,
    }
    return DiagnosticStatus(
        level=level,
        name=f"{node.get_namespace().rstrip('/')}/mavlink_bridge",
        message=text,
        hardware_id=node.p["connection"],
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
