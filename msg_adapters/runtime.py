"""The runtime's standard-message layouts: belief, true level, diagnostics.

`belief` and `true_level` are std_msgs/Float64MultiArray with one dimension
whose label lists the fields, so any tool can parse them by name:

    belief:      step|mean|variance|charge|accepted|reading|missed_in_a_row|failsafe|... (drone_energy.layouts)
    true_level:  step|level|reading|cost

These layouts are a published interface (docs/guide/runtime.md): append new
fields at the end, never reorder.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

# The layouts are plain data in the core (offline readers parse bags without ROS).
from drone_energy.layouts import BELIEF_FIELDS, TRUE_LEVEL_FIELDS, parse_belief, parse_true_level

__all__ = ["BELIEF_FIELDS", "TRUE_LEVEL_FIELDS", "belief_msg", "diagnostic_status", "parse_belief",
           "parse_true_level", "true_level_msg"]


@functools.cache
def _layout(fields: tuple[str, ...]) -> MultiArrayLayout:
    # One shared, never-mutated layout per field list: building it per message costs microseconds.
    return MultiArrayLayout(dim=[MultiArrayDimension(label="|".join(fields), size=len(fields), stride=len(fields))])


def _pack(fields: tuple[str, ...], values: Sequence[float]) -> Float64MultiArray:
    return Float64MultiArray(layout=_layout(fields), data=[float(v) for v in values])


def belief_msg(decision, risk_critical: float = math.nan, risk_failure: float = math.nan) -> Float64MultiArray:
    """An onboard.Decision as the `belief` topic's message, with the step's risk (risk.step_risk_one)."""
    d = decision
    # a pad client's decision (pads.onboard.PadDecision) says what the drone does and what it bought
    kind, bought = getattr(d, "kind", math.nan), getattr(d, "bought", math.nan)
    return _pack(BELIEF_FIELDS, (d.step, d.mean, d.var, d.charge, 1.0 if d.accepted else 0.0,
                                 d.reading, d.missed_in_a_row, 1.0 if d.failsafe else 0.0, risk_critical, risk_failure,
                                 kind, bought))


def true_level_msg(step: int, level: float, reading: float, cost: float) -> Float64MultiArray:
    return _pack(TRUE_LEVEL_FIELDS, (step, level, reading, cost))


LEVELS = {"OK": DiagnosticStatus.OK, "WARN": DiagnosticStatus.WARN, "ERROR": DiagnosticStatus.ERROR}


def diagnostic_status(name: str, hardware_id: str, level: str, message: str,
                      values: Mapping[str, object]) -> DiagnosticStatus:
    """A DiagnosticStatus with `values` as key/value strings (floats with repr precision)."""

    def text(v: object) -> str:
        if isinstance(v, float):
            return "nan" if math.isnan(v) else repr(v)
        return str(v)

    return DiagnosticStatus(level=LEVELS[level], name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=text(v)) for k, v in values.items()])
