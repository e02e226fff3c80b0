"""Each belief_node parameter changes what docs/guide/runtime.md says it does, on a real BeliefNode in-process.

Two values of one parameter each, on the node's own input path (`process()` with the arrival time, or the
entity the parameter configures: a timer, a subscription, the controller); the expected decisions are
the core's (drone_energy.belief, the policies, msg_adapters.battery's OCV curve), not the node's output.
Parameters whose effect needs a live ROS graph or wall time are covered end to end elsewhere (see
test_parameter_coverage.py).
"""

from __future__ import annotations

import math
import time

import pytest
from belief_harness import SEC, battery, belief_node
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy

from drone_energy import belief
from drone_energy.config import load_file
from drone_energy.pads.onboard import PadController
from drone_energy.policies import TablePolicy, policy_from_spec
from msg_adapters.battery import OcvCurve

PARAMS, _ = load_file(None)
T0 = 1_000 * SEC
BASE = {"policy": "static:30,80", "max_risk": 0.0}


def node(**params):
    return belief_node(**{**BASE, **params})


def feed(n, readings: list[tuple[float, float]], fraction: float = 0.5, **fields) -> list:
    """(stamp s, arrival s) after T0 for each reading; the decisions, in order."""
    out = []
    for stamp, arrival in readings:
        out += n.process(battery(T0 + int(stamp * SEC), fraction, **fields), T0 + int(arrival * SEC))
    return out


def prompt(k: int, period: float = 1.0) -> list[tuple[float, float]]:
    return [(i * period, i * period) for i in range(k)]


def _set(n, name: str, value) -> bool:
    return n.set_parameters([Parameter(name, value=value)])[0].successful


# ------------------------------------------------------------------ the model and the policy


def test_config_sets_the_model_the_filter_uses(tmp_path):
    cfg = tmp_path / "model.yaml"
    cfg.write_text("model:\n  sd_observation: 9.0\n  initial_mean: 70.0\n")
    params = load_file(cfg)[0]
    with node(config=str(cfg)) as n:
        d, = feed(n, prompt(1))
    assert (d.mean, d.var) == belief.initial_one(params, 50.0) != belief.initial_one(PARAMS, 50.0)


@pytest.mark.parametrize(("policy", "charges"), [("static:30,80", False), ("static:60,90", True)])
def test_policy_decides_and_a_new_one_applies_from_the_next_step(policy, charges):
    with node(policy=policy) as n:
        d, = feed(n, prompt(1))  # about 50 %
        assert d.charge == policy_from_spec(policy, PARAMS, {}).act_one(0, d.mean, d.var) and (d.charge > 0) == charges
        assert _set(n, "policy", "static:95,100")
        d1, = feed(n, [(1.0, 1.0)])
    assert d1.charge == policy_from_spec("static:95,100", PARAMS, {}).act_one(1, d1.mean, d1.var) > 0


# ------------------------------------------------------------------ the step clock


@pytest.mark.parametrize(("period", "step"), [(1.0, 3), (3.0, 1)])
def test_step_period_numbers_the_steps(period, step):
    with node(step_period=period, max_lead_steps=0.0) as n:
        out = feed(n, [(0.0, 0.0), (3.0, 3.0)])
    assert [d.step for d in out] == list(range(step + 1)) and [d.accepted for d in out][-1]


@pytest.mark.parametrize(("start", "steps"), [(-1.0, [0]), (T0 / SEC - 3.0, [0, 1, 2, 3])])
def test_mission_start_fixes_step_0(start, steps):
    with node(mission_start=start, max_lead_steps=0.0) as n:
        out = feed(n, prompt(1))  # stamped T0: 3 periods after a fixed start at T0 - 3 s
    assert [d.step for d in out] == steps and [d.accepted for d in out] == [False] * (len(steps) - 1) + [True]


@pytest.mark.parametrize("miss_after", [0.0, 0.5, 3.0])
def test_miss_after_sets_the_watchdogs_deadline(miss_after):
    with node(step_period=2.0, miss_after=miss_after) as n:
        now = n.get_clock().now().nanoseconds
        n.on_battery(battery(now, 0.5))  # the callback: decides, then arms the watchdog for step 1
        if miss_after == 0:
            assert n.watchdog.is_canceled()  # 0: no watchdog
        else:  # step 1's deadline: start + offset + (1 + miss_after) * step_period, and start + offset is the
            # node time the reading arrived, from which the watchdog is armed
            assert not n.watchdog.is_canceled()
            assert n.watchdog.timer_period_ns == int(round((1 + miss_after) * 2.0 * SEC))


@pytest.mark.parametrize("catchup", [2, 5])
def test_max_catchup_steps_bounds_the_watchdogs_predict_only_steps(catchup, wait_until):
    with node(step_period=0.01, miss_after=0.5, max_catchup_steps=catchup) as n:
        n.on_battery(battery(n.get_clock().now().nanoseconds, 0.5))
        start = time.monotonic()
        wait_until(lambda: time.monotonic() - start > 0.3, what="30 steps overdue")
        n.on_watchdog()
        assert n.controller.step == 1 + catchup and n.missed_steps == catchup  # then a re-sync, no more
        assert n.steps.resyncs == 1


@pytest.mark.parametrize(("max_age", "accepted"), [(0.0, True), (1.0, False), (5.0, True)])
def test_max_age_rejects_late_readings(max_age, accepted):
    with node(max_age=max_age, step_period=10.0) as n:
        out = feed(n, [(0.0, 0.0), (10.0 - 3.0, 10.0)])  # step 1's reading, 3 s older than a prompt one
    assert out[-1].accepted == accepted and n.rejected["stale"] == (0 if accepted else 1)


@pytest.mark.parametrize(("gap", "taken"), [(4, False), (10, True)])
def test_max_gap_steps_bounds_how_far_ahead_a_reading_may_be(gap, taken):
    with node(max_gap_steps=gap, max_lead_steps=0.0) as n:
        out = feed(n, [(0.0, 0.0), (6.0, 1.0)])  # 5 steps beyond the next one
    assert (len(out) == 7) == taken and n.rejected["out_of_range"] == (0 if taken else 1)


@pytest.mark.parametrize(("lead", "kind"), [(3.0, "future_stamp"), (8.0, None), (0.0, None)])
def test_max_lead_steps_rejects_stamps_ahead_of_the_stamp_clock(lead, kind):
    with node(max_lead_steps=lead) as n:
        out = feed(n, [(0.0, 0.0), (5.0, 0.5)])  # 5 periods ahead of where the stamp clock is
    assert n.rejected["future_stamp"] == (1 if kind else 0) and len(out) == (1 if kind else 6)


@pytest.mark.parametrize("confirm", [2, 4])
def test_resync_after_readings_in_a_row_re_sync(confirm):
    with node(resync_after=confirm) as n:
        feed(n, prompt(3))
        jumped = [(60.0 + k, 3.0 + k) for k in range(5)]  # the stamp clock jumped 57 s ahead
        counts = []
        for r in jumped:
            feed(n, [r])
            counts.append(n.steps.resyncs)
    assert counts.index(1) == confirm - 1 and n.rejected["future_stamp"] == confirm - 1


@pytest.mark.parametrize("silence", [2, 4])
def test_silence_steps_is_when_the_failsafe_starts(silence):
    with node(silence_steps=silence) as n:
        feed(n, prompt(1))
        out = feed(n, [(float(k), float(k)) for k in range(1, 7)], fraction=math.nan)
    assert [d.failsafe for d in out].index(True) == silence - 1
    assert all(d.charge == pytest.approx(100.0 - d.mean) for d in out if d.failsafe)


def test_silence_steps_changes_at_run_time():
    with node(silence_steps=5) as n:
        feed(n, prompt(1))
        assert _set(n, "silence_steps", 1)
        d, = feed(n, [(1.0, 1.0)], fraction=math.nan)
    assert d.failsafe


@pytest.mark.parametrize("mode", ["policy", "stationary", "idle"])
def test_after_horizon_decides_what_happens_from_step_T(tmp_path, mode):
    cfg = tmp_path / "short.yaml"
    cfg.write_text("model:\n  horizon: 3\n")
    with node(config=str(cfg), after_horizon=mode, policy="dp") as n:  # a table: time-dependent
        out = feed(n, prompt(6))
        after = n.controller.policy_at(4)
        if mode == "idle":  # no more steps: the readings are counted
            assert [d.step for d in out] == [0, 1, 2] and n.after_horizon_readings == 3
        else:
            assert [d.step for d in out] == list(range(6))
            assert after is (n.policy if mode == "policy" else n.stationary)
    if mode == "stationary":
        assert isinstance(after, TablePolicy) and after.name == "stationary"


@pytest.mark.parametrize("eps", [0.001, 0.2])
def test_max_risk_is_the_warning_level(eps):
    with node(max_risk=eps) as n:
        assert n.max_risk == eps
        assert _set(n, "max_risk", 0.05) and n.max_risk == 0.05


# ------------------------------------------------------------------ the subscription


@pytest.mark.parametrize(("qos", "reliability"), [("sensor_data", ReliabilityPolicy.BEST_EFFORT),
                                                  ("default", ReliabilityPolicy.RELIABLE)])
@pytest.mark.parametrize("depth", [1, 25])
def test_battery_qos_and_qos_depth_configure_the_subscription(qos, reliability, depth):
    with node(battery_qos=qos, qos_depth=depth) as n:
        sub, = [s for s in n.subscriptions if s.topic_name == "/battery_state"]
    assert sub.qos_profile.reliability == reliability and sub.qos_profile.depth == depth


# ------------------------------------------------------------------ the voltage fallback


@pytest.mark.parametrize(("cells", "percent", "volts"), [
    (4, None, None), (6, None, None), (3, [0.0, 50.0, 100.0], [3.3, 3.7, 4.2])])
def test_ocv_curve_decodes_a_voltage_only_reading(cells, percent, volts):
    extra = {} if percent is None else {"ocv_percent": percent, "ocv_cell_voltage": volts}
    curve = OcvCurve(cells, *(() if percent is None else (tuple(percent), tuple(volts))))
    voltage = float(curve.to_voltage(42.0))
    with node(ocv_cells=cells, **extra) as n:
        d, = n.process(battery(T0, math.nan, voltage), T0)
    assert d.accepted and d.reading == curve.to_percent(voltage)[0]
    assert abs(d.reading - 42.0) < 1e-6  # the curve's own inverse


@pytest.mark.parametrize(("margin", "accepted"), [(0.0, False), (0.1, True)])
def test_ocv_margin_accepts_voltages_just_beyond_the_curve(margin, accepted):
    curve = OcvCurve()
    voltage = curve.cells * (curve.cell_voltage[-1] + 0.05)  # 50 mV per cell above full
    with node(ocv_margin=margin) as n:
        d, = n.process(battery(T0, math.nan, voltage), T0)
    assert d.accepted == accepted and (d.reading == 100.0 if accepted else n.rejected["out_of_range"] == 1)


# ------------------------------------------------------------------ diagnostics and the pad client


@pytest.mark.parametrize("period", [0.25, 2.0])
def test_diagnostics_period_is_the_status_timers_period_and_changes_at_run_time(period):
    with node(diagnostics_period=period) as n:
        assert n.diag_timer.timer_period_ns == int(period * SEC)
        assert _set(n, "diagnostics_period", 0.5) and n.diag_timer.timer_period_ns == SEC // 2
        assert not _set(n, "diagnostics_period", 0.01)  # below 0.05: refused, the old one stays
        assert n.diag_timer.timer_period_ns == SEC // 2


@pytest.mark.parametrize(("rounds", "decided_at_once"), [(True, False), (False, True)])
def test_pad_client_asks_for_a_pad_and_pad_rounds_makes_the_step_wait_for_its_round(rounds, decided_at_once):
    with node(pad_client=True, pad_rounds=rounds, policy="static:40,90") as n:
        assert isinstance(n.controller, PadController) and n.pad is not None
        out = feed(n, prompt(1), fraction=0.3)  # below 40 %: the policy wants a charge, the drone asks for a pad
        assert bool(out) == decided_at_once and n.pad.busy == (not decided_at_once)
    with node(pad_client=False) as n:
        assert n.pad is None and not isinstance(n.controller, PadController)
