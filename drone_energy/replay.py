"""Offline replay of recorded missions: re-run the onboard controller, diff the decisions.

For every drone mission of a bag (`drone_energy.mission`), a fresh
`onboard.DroneController` with the given parameters and policy takes the
steps again from the recorded inputs: the reading the node used (predict-only
where the node took none). Each decision is compared, exactly, with what the
node published: the belief mean, variance, charge and failsafe flag on
`belief`, and the float32 charge on `recharge_cmd`. Where `battery_state` was
recorded, every accepted reading must also be what `msg_adapters.battery`
decodes from one of the drone's recorded BatteryState messages (the adapter
is re-run too). Where `true_level` was recorded, the mission's discounted
cost is reported, and each step's recorded cost is checked against
`model.step_cost` on the recorded levels and charges.

Steps missing from the recording (lost messages) are counted as gaps; the
controller is re-synchronized on the next recorded belief.

A pad client's mission (its belief messages carry `pad_mode`, docs/guide/pads.md)
is replayed through `pads.onboard.PadController` with the `pads:` parameters given,
the charger's answers taken from the recorded decisions (`PadController.replay`);
after a gap its pad state cannot be re-synchronized and the replay of that
mission stops there (a note says so).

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
            "gaps", "commands_recorded", "readings_checked", "cost", "cost_steps", "cost_mismatches", "examples")}


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def replay_mission(m: Mission, params: ModelParams, policy: Policy, silence_steps: int = 5,
                   percents: set[float] | None = None, pads: PadParams | None = None) -> MissionResult:
    res = MissionResult(m.namespace, m.index, m.steps, commands_recorded=bool(m.commands),
                        readings_checked=percents is not None)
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
        got = (d.mean, d.var, d.charge, float(d.failsafe), float(d.accepted))
        want = (b["mean"], b["variance"], b["charge"], b["failsafe"], b["accepted"])
        if not all(_same(x, y) for x, y in zip(got, want, strict=True)):
            res.decision_mismatches += 1
            res.note(f"step {step}: replay mean/var/charge {d.mean!r}/{d.var!r}/{d.charge!r}, "
                     f"recorded {b['mean']!r}/{b['variance']!r}/{b['charge']!r}")
        if m.commands and np.float32(d.charge) != np.float32(m.commands[k]):
            res.command_mismatches += 1
            res.note(f"step {step}: recharge_cmd {m.commands[k]!r}, replay {np.float32(d.charge)!r}")
        if percents is not None and accepted and reading not in percents:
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
