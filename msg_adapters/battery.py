"""sensor_msgs/BatteryState <-> battery percent, with validation.

Rules (docs/guide/runtime.md, "Steps, bad readings and the failsafe"):
* `percentage` is a fraction in [0, 1]. When it is NaN or negative (MAVROS
  sends -0.01 for "unknown") the voltage is used instead, through an
  open-circuit-voltage curve (cells in series, a per-cell table).
* A reading is rejected, with a reason from READING_REASONS, when neither field
  gives a usable value (`nan`), a field is infinite (`inf`), the percentage is
  above 1 or the per-cell voltage lies outside the curve by more than its
  margin (`out_of_range`), `present` is false (`not_present`: no pack, the
  numbers mean nothing) or `power_supply_health` is neither UNKNOWN nor GOOD
  (`unhealthy`: DEAD, OVERHEAT, OVERVOLTAGE, COLD, UNSPEC_FAILURE, a charger
  timer; the belief node then commands the failsafe at once). The step clock's
  reasons (stamps) are drone_energy.step_clock's.

The sim_node's gauge is `gauge_fraction`: the reading clipped to [0, 100] %
and rounded to float32, as the message field is. `gauge_channel` is that gauge
followed by the belief node's decoding, vectorized, so that the offline
evaluator (`evaluate.simulate(..., channel=gauge_channel)`) sees exactly the
numbers the nodes see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Why a reading's content was not used; counted per reason in the node's diagnostics.
READING_REASONS = ("nan", "inf", "out_of_range", "not_present", "unhealthy")

#: power_supply_health values that leave the reading usable: UNKNOWN (many drivers never set it) and GOOD.
HEALTHY = (0, 1)

#: A 1S LiPo open-circuit voltage curve (percent -> volts per cell), typical
#: of published discharge curves at rest; configurable per node.
DEFAULT_OCV_PERCENT = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0,
                       55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 100.0)
DEFAULT_OCV_CELL_VOLTAGE = (3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.80, 3.82, 3.84,
                            3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.20)
DEFAULT_CELLS = 4


@dataclass(frozen=True)
class OcvCurve:
    """Open-circuit voltage of `cells` cells in series as a function of charge."""

    cells: int = DEFAULT_CELLS
    percent: tuple[float, ...] = DEFAULT_OCV_PERCENT
    cell_voltage: tuple[float, ...] = DEFAULT_OCV_CELL_VOLTAGE
    margin: float = 0.1  # volts per cell beyond the table still accepted (clamped to 0 / 100 %)

    def __post_init__(self) -> None:
        p = np.asarray(self.percent, dtype=float)
        v = np.asarray(self.cell_voltage, dtype=float)
        if int(self.cells) != self.cells or self.cells < 1:
            raise ValueError(f"ocv: cells must be an integer >= 1, got {self.cells!r}")
        if p.ndim != 1 or p.shape != v.shape or p.size < 2:
            raise ValueError(f"ocv: percent and cell_voltage need the same length >= 2 (got {p.size} and {v.size})")
        if not (np.isfinite(p).all() and np.isfinite(v).all()):
            raise ValueError("ocv: the curve must be finite")
        if not (np.diff(p) > 0).all() or not (np.diff(v) > 0).all():
            raise ValueError("ocv: percent and cell_voltage must both be strictly increasing")
        if p[0] < 0 or p[-1] > 100:
            raise ValueError(f"ocv: percent must lie in [0, 100], got {p[0]}..{p[-1]}")
        if not (math.isfinite(self.margin) and self.margin >= 0):
            raise ValueError(f"ocv: margin must be >= 0, got {self.margin!r}")

    def to_percent(self, voltage: float) -> tuple[float | None, str | None]:
        """Pack voltage -> (percent, None), or (None, reason) when unusable."""
        if math.isnan(voltage) or voltage <= 0.0:  # 0 V: "unknown" (ArduPilot before the first measurement)
            return None, "nan"
        if math.isinf(voltage):
            return None, "inf"
        per_cell = voltage / self.cells
        if per_cell < self.cell_voltage[0] - self.margin or per_cell > self.cell_voltage[-1] + self.margin:
            return None, "out_of_range"
        return float(np.interp(per_cell, self.cell_voltage, self.percent)), None

    def to_voltage(self, percent: np.ndarray | float) -> np.ndarray:
        """Percent -> pack voltage (clamped to the table's ends)."""
        return self.cells * np.interp(np.asarray(percent, dtype=float), self.percent, self.cell_voltage)


def fraction_to_percent(fraction: np.ndarray | float) -> np.ndarray | float:
    """The node's decoding of `percentage`: fraction (float32 widened to float64) * 100."""
    return fraction * 100.0


def gauge_fraction(level: np.ndarray) -> np.ndarray:
    """The sim's gauge: percent -> BatteryState.percentage, clipped to [0, 1], float32."""
    return np.clip(np.asarray(level, dtype=float) / 100.0, 0.0, 1.0).astype(np.float32).astype(np.float64)


def gauge_channel(level: np.ndarray) -> np.ndarray:
    """What a belief node reads from the sim's gauge for true readings `level`."""
    return fraction_to_percent(gauge_fraction(level))


def decode_percent(percentage: float, voltage: float, ocv: OcvCurve) -> tuple[float | None, str | None, str]:
    """(percent, reject reason, source) from BatteryState's percentage and voltage."""
    if math.isnan(percentage) or (math.isfinite(percentage) and percentage < 0.0):
        value, reason = ocv.to_percent(voltage)
        return value, reason, "voltage"
    if math.isinf(percentage):
        return None, "inf", "percentage"
    if percentage > 1.0:
        return None, "out_of_range", "percentage"
    return float(fraction_to_percent(percentage)), None, "percentage"


@dataclass(frozen=True)
class Reading:
    """One BatteryState turned into plain numbers."""

    stamp_ns: int  # header.stamp (the receive time when the stamp is zero)
    percent: float | None  # None: rejected
    reason: str | None  # one of READING_REASONS, or None
    source: str  # "percentage" or "voltage"
    health: int = 1  # power_supply_health as sent


def read_battery_state(msg, ocv: OcvCurve, now_ns: int) -> Reading:
    """Decode and validate a sensor_msgs/BatteryState received at `now_ns`.

    Stamps (which step, stale, out of order) are the step clock's business (drone_energy.step_clock).
    """
    stamp = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
    if stamp == 0:
        stamp = now_ns  # an unstamped driver: take the arrival time
    health = int(msg.power_supply_health)
    if not msg.present:
        return Reading(stamp, None, "not_present", "present", health)
    if health not in HEALTHY:
        return Reading(stamp, None, "unhealthy", "power_supply_health", health)
    percent, reason, source = decode_percent(float(msg.percentage), float(msg.voltage), ocv)
    return Reading(stamp, percent, reason, source, health)


def fill_battery_state(msg, stamp_ns: int, fraction: float, voltage: float, frame_id: str = "") -> None:
    """Fill a sensor_msgs/BatteryState as the sim's gauge publishes it (unmeasured fields NaN)."""
    update_battery_state(msg, stamp_ns, fraction, voltage)
    msg.header.frame_id = frame_id
    for name in ("temperature", "current", "charge", "capacity", "design_capacity"):
        setattr(msg, name, math.nan)
    msg.power_supply_status = msg.POWER_SUPPLY_STATUS_DISCHARGING
    msg.power_supply_health = msg.POWER_SUPPLY_HEALTH_GOOD
    msg.power_supply_technology = msg.POWER_SUPPLY_TECHNOLOGY_LIPO
    msg.present = True


def update_battery_state(msg, stamp_ns: int, fraction: float, voltage: float) -> None:
    """The fields of a filled BatteryState that change from one reading to the next: stamp, percentage, voltage.

    The sim fills one message per drone once and updates it each step: setting every field of 1,000 new
    messages a step was a fifth of a 500-drone sim's time (docs/guide/swarm.md "Scaling")."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.percentage = float(fraction)
    msg.voltage = float(voltage)
