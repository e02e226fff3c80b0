"""Offline replay of recorded missions: re-run the onboard controller, diff the decisions.

For every drone mission of a bag (`drone_energy.mission`), a fresh
`onboard.DroneController` with the given parameters and policy takes the
steps again from the recorded inputs: the reading the node used (predict-only
where the node took none). Each decision is compared with what the node
published on `belief` (docs/guide/recording.md "Replay tolerance"):

* discrete parts exactly: the step index, accepted, failsafe, missed_in_a_row,
  and whether the step charges at all (charge > 0);
* recomputed floats (belief mean, variance, charge amount) within `close`:
  |a - b| <= ATOL + RTOL * max(|a|, |b|). The same operations on another CPU
  (another SIMD path in numpy/scipy while the table is solved, another libm)
  differ in the last bits, about 1e-12 here; the largest difference seen is
  reported (`MissionResult.max_difference`).
* A charge/no-charge flip is a cross-machine difference, not a mismatch, only
  when the recorded belief lies within twice the tolerance of the policy's
  threshold: this machine's policy, asked at the recorded belief moved by that
  much, gives both answers (`boundary_steps`, each noted). The replay then
  goes on from the recorded belief, as it does after any mismatch, so that one
  wrong decision is counted once, not along every step it influences.

`recharge_cmd` must be exactly the float32 of the charge its belief message
carries (both recorded, nothing recomputed). Where `battery_state` was
recorded, every accepted reading must also be, within the tolerance, what
`msg_adapters.battery` decodes from one of the drone's recorded BatteryState
messages (the adapter is re-run too). Where `true_level` was recorded, the
mission's discounted cost is reported, and each step's recorded cost is
checked against `model.step_cost` on the recorded levels and charges.

Steps missing from the recording (lost messages) are counted as gaps; the
controller is re-synchronized on the next recorded belief.

A pad client's mission (its belief messages carry `pad_mode`, docs/guide/pads.md)
is replayed through `pads.onboard.PadController` with the `pads:` parameters given,
the charger's answers taken from the recorded decisions (`PadController.replay`);
after a gap its pad state cannot be re-synchronized and the replay of that
mission stops there (a note says so). Its floats are compared within the same
tolerance, but a flipped decision is always a mismatch (no re-synchronization).

On a recording without belief messages (another planner's or a pilot's
flight: missions from readings, `drone_energy.logs`), `what_if` runs our
controller on the recorded readings and sets what it would have done beside
what was recorded. The battery's true levels are estimated by the smoother
(`fit.smooth`, recorded charges, estimated where detected); each step's
consumption D_t and reading error e_t = y_t - x_t are then held fixed, the
same draws for both (common random numbers from the data), and our
controller's flight follows the model's dynamics from our charges
(x_{t+1} = max(0, x_t + a_t - D_t), reading x_t + e_t, missed where the
recording missed one). Both get the model's cost (`model.step_cost`,
discounted), critical steps (level below x_safe after the step) and
failures (below 0).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drone_energy.fit import smooth
from drone_energy.mission import DroneLog, Mission, missions
from drone_energy.model import ModelParams, next_level, step_cost
from drone_energy.onboard import DroneController
from drone_energy.pads.client import HOVER_STEP, PadPlant, PadStep
from drone_energy.pads.onboard import PadController
from drone_energy.pads.params import PadParams
from drone_energy.policies import Policy

#: At most this many mismatch descriptions are kept per mission.
KEEP = 5
#: Tolerance on recomputed floats (% points for the mean and charge, %^2 for the variance), see `close`.
#: Cross-CPU differences seen: at most 1.2e-11 (8.7e-13 relative) replaying bags/sample_4drones_seed1 on
#: an AMD EPYC (AVX2), the bag being recorded on another x86 CPU: the means agree bit for bit up to the
#: first charge, then S_t of the (s, S) table solved here differs in its last bits. 1e-9 + 1e-9 |x| leaves
#: a margin above 1,000x; a real change of the arithmetic (a formula, a parameter, a float32 rounding:
#: 6e-8 relative) is far above it.
RTOL = 1e-9
ATOL = 1e-9


def close(a: float, b: float) -> bool:
    """Equal within ATOL + RTOL * max(|a|, |b|); NaN matches only NaN, an infinity only itself."""
    if not (math.isfinite(a) and math.isfinite(b)):
        return a == b or (math.isnan(a) and math.isnan(b))
    return abs(a - b) <= ATOL + RTOL * max(abs(a), abs(b))


def tolerance(x: float) -> float:
    """The `close` tolerance at x."""
    return ATOL + RTOL * abs(x)


@dataclass
class MissionResult:
    namespace: str
    index: int
    steps: int
    decision_mismatches: int = 0
    command_mismatches: int = 0
    reading_mismatches: int = 0
    gaps: int = 0
    commands_recorded: bool = False
    readings_checked: bool = False
    cost: float | None = None  # recorded discounted cost (ground truth)
    cost_steps: int = 0
    cost_mismatches: int = 0
    boundary_steps: int = 0  # charge/no-charge flipped by a within-tolerance difference at a threshold
    max_difference: float = 0.0  # largest |replayed - recorded| over mean, variance and charge
    max_relative_difference: float = 0.0  # ... relative to max(|replayed|, |recorded|)
    max_difference_at: str = ""  # "step K FIELD" of max_difference
    examples: list[str] = field(default_factory=list)

    @property
    def mismatches(self) -> int:
        return self.decision_mismatches + self.command_mismatches + self.reading_mismatches

    def note(self, text: str) -> None:
        if len(self.examples) < KEEP:
            self.examples.append(text)

    def summary(self) -> dict:
        return {k: getattr(self, k) for k in (
            "namespace", "index", "steps", "decision_mismatches", "command_mismatches", "reading_mismatches",
            "gaps", "commands_recorded", "readings_checked", "cost", "cost_steps", "cost_mismatches", "boundary_steps",
            "max_difference", "max_relative_difference", "max_difference_at", "examples")}

    def measure(self, step: int, name: str, got: float, want: float) -> bool:
        """Compare one recomputed float with its recorded value (`close`), keeping the largest difference."""
        if math.isfinite(got) and math.isfinite(want):
            diff = abs(got - want)
            if diff > self.max_difference:
                self.max_difference, self.max_difference_at = diff, f"step {step} {name}"
            if diff > 0:
                self.max_relative_difference = max(self.max_relative_difference, diff / max(abs(got), abs(want)))
        return close(got, want)


def _near_threshold(ctl: DroneController, step: int, b: dict[str, float], reading: float) -> bool:
    """Whether the policy, asked at the recorded belief moved by up to twice the tolerance (the replayed
    belief's error plus the threshold's own, both recomputed), both charges and does not."""
    mean, var = b["mean"], b["variance"]
    dm, dv = 2 * tolerance(mean), 2 * tolerance(var)
    charges = [ctl.charge_at(step, mean + i * dm, max(0.0, var + j * dv), reading) > 0
               for i in (-1, 0, 1) for j in (-1, 0, 1)]
    return any(charges) and not all(charges)


def _in(x: float, values: list[float]) -> bool:
    """x within tolerance of one of the sorted values."""
    i = bisect.bisect_left(values, x - tolerance(x))
    return i < len(values) and close(values[i], x)


def replay_mission(m: Mission, params: ModelParams, policy: Policy, silence_steps: int = 5,
                   percents: set[float] | None = None, pads: PadParams | None = None) -> MissionResult:
    """Replay one mission (module doc): the mismatches, boundary steps and largest difference found."""
    res = MissionResult(m.namespace, m.index, m.steps, commands_recorded=bool(m.commands),
                        readings_checked=percents is not None)
    percents = sorted(percents) if percents is not None else None
    pad_client = bool(m.beliefs) and math.isfinite(m.beliefs[0].get("pad_mode", math.nan))
    ctl = PadController(params, pads or PadParams(), policy, silence_steps) if pad_client else \
        DroneController(params, policy, silence_steps=silence_steps)
    for k, b in enumerate(m.beliefs):
        step = int(b["step"])
        if step != ctl.step and pad_client:
            res.gaps += step - ctl.step if step > ctl.step else 1
            res.note(f"step {ctl.step}: recording jumps to step {step}; a pad client's replay stops there")
            break
        if step != ctl.step:
            res.gaps += step - ctl.step if step > ctl.step else 1
            res.note(f"step {ctl.step}: recording jumps to step {step}")
            if k > 0:
                prev = m.beliefs[k - 1]
                ctl.restore(step, *_resync(params, prev, step))
            else:
                ctl.step = step
        accepted = bool(b["accepted"])
        reading = float(b["reading"]) if accepted else None
        d = ctl.replay(reading, b["pad_mode"], b["bought"]) if pad_client else ctl.decide(reading)
        discrete = (float(d.failsafe), float(d.accepted), float(d.missed_in_a_row)) == (
            b["failsafe"], b["accepted"], b["missed_in_a_row"])
        floats = [res.measure(step, name, got, b[name])  # every one measured: the largest difference is reported
                  for name, got in (("mean", d.mean), ("variance", d.var), ("charge", d.charge))]
        charges_same = (d.charge > 0) == (b["charge"] > 0)
        matched = discrete and all(floats) and charges_same
        if not matched and discrete and floats[0] and floats[1] and not pad_client and not d.failsafe \
                and _near_threshold(ctl, step, b, d.reading):
            res.boundary_steps += 1
            res.note(f"step {step}: on the threshold within tolerance, charge replayed {d.charge!r}, "
                     f"recorded {b['charge']!r} (a cross-machine difference, not a mismatch)")
        elif not matched:
            res.decision_mismatches += 1
            res.note(f"step {step}: replay mean/var/charge {d.mean!r}/{d.var!r}/{d.charge!r} "
                     f"failsafe/accepted/missed {d.failsafe:d}/{d.accepted:d}/{d.missed_in_a_row}, recorded "
                     f"{b['mean']!r}/{b['variance']!r}/{b['charge']!r} {b['failsafe']:.0f}/{b['accepted']:.0f}/"
                     f"{b['missed_in_a_row']:.0f}")
        if not matched and not pad_client:
            # Go on from the recorded belief: one differing decision is counted once, not along every
            # step it influences (a pad client's pad state cannot be restored: it goes on from its own).
            ctl.restore(step + 1, b["mean"], b["variance"], b["charge"])
            ctl.missed_in_a_row = int(b["missed_in_a_row"])
        if m.commands and np.float32(b["charge"]) != np.float32(m.commands[k]):
            res.command_mismatches += 1
            res.note(f"step {step}: recharge_cmd {m.commands[k]!r}, belief charge {b['charge']!r}")
        if percents is not None and accepted and not _in(reading, percents):
            res.reading_mismatches += 1
            res.note(f"step {step}: reading {reading!r} is no recorded BatteryState's decoded percent")
    if m.truth:
        _cost(m, params, res, pads)
    return res


def _resync(params: ModelParams, prev: dict[str, float], step: int) -> tuple[float, float, float]:
    """The belief just before `step` as far as the recording tells: the last recorded one, predicted on."""
    gap = step - int(prev["step"]) - 1
    mean = prev["mean"] + prev["charge"] - params.mean_consumption * gap
    return mean, prev["variance"] + params.sd_consumption**2 * gap, 0.0 if gap else prev["charge"]


def step_costs(m: Mission, params: ModelParams, pads: PadParams | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per recorded step (the order of m.beliefs): the cost recorded with the ground truth, and
    `model.step_cost` on the recorded level x_t, charge a_t and consumption D_t = x_t + a_t - x_{t+1}
    (a pad client's step: `pads.client.PadPlant` with its pad_mode and purchase, `pads` default PadParams()).

    The second is NaN where D_t cannot be recovered (no next level, or a level floored at 0);
    both are NaN where no ground truth was recorded.
    """
    truth = {int(t["step"]): t for t in m.truth}
    recorded = np.full(m.steps, math.nan)
    model = np.full(m.steps, math.nan)
    for i, b in enumerate(m.beliefs):
        s = int(b["step"])
        t, nxt = truth.get(s), truth.get(s + 1)
        if t is None:
            continue
        recorded[i] = t["cost"]
        if nxt is not None and nxt["level"] > 0:
            x, a = t["level"], b["charge"]
            if math.isfinite(b.get("pad_mode", math.nan)):
                model[i] = _pad_step_cost(params, pads or PadParams(), x, b, nxt["level"])
            else:
                model[i] = float(step_cost(params, x, a, x + a - nxt["level"]))
    return recorded, model


def _pad_step_cost(params: ModelParams, pads: PadParams, x: float, b: dict[str, float], x_next: float) -> float:
    """A pad client's step cost from the recorded levels: the consumption d = x + a - x_next as the D that
    gives it (hovering: d / hover_factor), through the simulator's plant."""
    kind, a = int(b["pad_mode"]), b["charge"]
    d = x + a - x_next
    D = d / pads.hover_factor if kind == HOVER_STEP and pads.hover_factor > 0 else d
    step = PadStep(np.array([a]), np.array([kind], dtype=np.int8), np.array([b["bought"]]))
    cost, _ = PadPlant(params, pads, np.array([x])).apply(step, np.array([D]))
    return float(cost[0])


def _cost(m: Mission, params: ModelParams, res: MissionResult, pads: PadParams | None = None) -> None:
    truth = {int(t["step"]): t for t in m.truth}
    res.cost = float(sum(params.discount**s * t["cost"] for s, t in truth.items()))
    recorded, model = step_costs(m, params, pads)
    for b, want, got in zip(m.beliefs, model, recorded, strict=True):
        if math.isnan(want):
            continue  # the consumption of this step is not recoverable from the levels
        res.cost_steps += 1
        if abs(want - got) > 1e-6 * max(1.0, abs(got)):
            res.cost_mismatches += 1
            res.note(f"step {int(b['step'])}: recorded cost {got!r}, step_cost on the recorded levels {want!r}")


def replay(logs: dict[str, DroneLog], params: ModelParams, policy: Policy, silence_steps: int = 5,
           percents_of: Callable[[DroneLog], set[float]] | None = None,
           pads: PadParams | None = None) -> list[MissionResult]:
    """Replay every mission; `percents_of(log)`: the percents the node could have read from the drone's
    recorded BatteryState messages (`msg_adapters.logs.rosbag.decoded_percents`; None: not checked);
    `pads`: the pad parameters of pad clients' missions (default: PadParams())."""
    out: list[MissionResult] = []
    for log in logs.values():
        percents = percents_of(log) if percents_of is not None and log.battery else None
        for m in missions(log):
            out.append(replay_mission(m, params, policy, silence_steps, percents, pads))
    return out


# --------------------------------------------------------------------------- what if (foreign data)


@dataclass
class Outcome:
    """One way of flying a recorded mission, under the model."""

    charges: list[tuple[int, float]]  # (step, % added)
    cost: float  # discounted model cost
    critical: int  # steps ending below x_safe
    failures: int  # steps ending below 0

    def summary(self) -> dict:
        return {"charges": len(self.charges), "charged": float(sum(a for _, a in self.charges)),
                "charge_steps": [k for k, _ in self.charges], "cost": self.cost, "critical": self.critical,
                "failures": self.failures}


@dataclass
class WhatIf:
    name: str
    index: int
    steps: int
    recorded: Outcome
    ours: Outcome
    levels: np.ndarray = field(repr=False)  # smoothed recorded levels
    ours_levels: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        return {"name": self.name, "index": self.index, "steps": self.steps, "recorded": self.recorded.summary(),
                "ours": self.ours.summary()}


def _fly(params: ModelParams, x0: float, d: np.ndarray, actions: np.ndarray) -> tuple[Outcome, np.ndarray]:
    x, w = float(x0), 1.0
    cost, critical, failures, levels, charges = 0.0, 0, 0, [], []
    for t, (a, dt) in enumerate(zip(actions, d, strict=True)):
        levels.append(x)
        after = x + a - dt
        cost += w * float(step_cost(params, x, a, dt))
        critical += after < params.x_safe
        failures += after < 0
        if a > 0:
            charges.append((t, float(a)))
        x, w = float(next_level(x, a, dt)), w * params.discount
    return Outcome(charges, cost, int(critical), int(failures)), np.array(levels)


def what_if(flight, params: ModelParams, policy: Policy, silence_steps: int = 5) -> WhatIf:
    """Our controller on a recorded mission's readings, beside what was recorded (module doc)."""
    y, a = flight.readings(), flight.estimated
    x = smooth(params, y, a)[0]
    d = np.append(x[:-1] + a[:-1] - x[1:], params.mean_consumption)  # D_t; the last step's is unseen
    e = y - x
    recorded, levels = _fly(params, x[0], d, a)
    ctl = DroneController(params, policy, silence_steps=silence_steps, keep=False)
    ours_a = np.zeros(flight.steps)
    level = float(x[0])
    for t in range(flight.steps):
        ours_a[t] = ctl.decide(level + e[t] if math.isfinite(y[t]) else None).charge
        level = float(next_level(level, ours_a[t], d[t]))
    ours, ours_levels = _fly(params, x[0], d, ours_a)
    return WhatIf(flight.name, flight.index, flight.steps, recorded, ours, levels, ours_levels)
