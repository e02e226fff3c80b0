"""drone_energy.step_clock: which step a reading belongs to, for each fault of a real sensor's stamps."""

from __future__ import annotations

import pytest

from drone_energy.step_clock import StepClock

P = 1_000_000_000  # a 1 s step
T0 = 50 * P  # node time of the first reading


def feed(clock: StepClock, skew: int, steps: range, next_step: int, delay: int = 10_000_000, jitter=None):
    """Prompt readings of `steps` (arrival = start + k P + delay, stamp = arrival - delay - skew)."""
    out = []
    for k in steps:
        now = T0 + k * P + delay + (jitter(k) if jitter else 0)
        step, why = clock.place(T0 + k * P - skew, now, next_step)
        out.append((step, why))
        if step is not None:
            next_step = step + 1
    return out, next_step


@pytest.mark.parametrize("skew", [0, 3 * P, -3 * P, 30 * P, -30 * P, 10**18])
def test_a_constant_offset_between_the_stamp_and_node_clocks_costs_nothing(skew):
    clock = StepClock(P)
    got, _ = feed(clock, skew, range(20), 0, jitter=lambda k: (k * 7919 % 13) * 10_000_000)
    assert got == [(k, None) for k in range(20)]
    # The watchdog's deadline is on the node clock: step 20 is missed 1.5 periods after its stamp would arrive
    # (the offset follows the delays up by at most 1 % of the time: within the 130 ms of jitter here).
    assert abs(clock.deadline_ns(20, 1.5) - (T0 + 21 * P + P // 2)) <= 130_000_000


def test_drift_is_tracked_a_stamp_clock_half_a_percent_slow_stays_in_step():
    clock = StepClock(P)
    next_step = 0
    for k in range(2000):
        now = T0 + k * P + 5_000_000
        stamp = T0 + int(k * P * 0.995)  # 0.5 % slow: 10 s behind after 2000 s
        step, why = clock.place(stamp, now, next_step)
        assert why in (None, "extra"), (k, why)
        if step is not None:
            next_step = step + 1
    # Stamps decide steps: the slow clock has counted ~1990 steps; none rejected as past.
    assert 1985 <= next_step <= 1995
    assert abs(clock.deadline_ns(next_step, 1.5) - (T0 + 2000 * P)) < 3 * P


def test_an_isolated_future_or_past_stamp_is_rejected_without_a_jump():
    clock = StepClock(P)
    _, nxt = feed(clock, 0, range(3), 0)
    assert clock.place(T0 + 63 * P, T0 + 3 * P, nxt) == (None, "future_stamp")  # 60 s ahead, once
    assert clock.place(T0 - 57 * P, T0 + 3 * P + 1, nxt) == (None, "past_stamp")  # 60 s behind, once
    got, nxt = feed(clock, 0, range(3, 8), nxt)
    assert got == [(k, None) for k in range(3, 8)] and clock.resyncs == 0


def test_a_jump_of_the_stamp_clock_confirmed_by_readings_in_a_row_re_syncs_on_the_next_step():
    clock = StepClock(P, confirm=3)
    _, nxt = feed(clock, 0, range(5), 0)
    got, nxt = feed(clock, -60 * P, range(5, 10), nxt)  # the autopilot's clock jumped 60 s ahead
    assert got[:2] == [(None, "future_stamp")] * 2 and got[2] == (5, None)  # the third agrees: step 5, not 65
    assert got[3:] == [(6, None), (7, None)] and clock.resyncs == 1 and "+60.000 s" in clock.last_resync
    got, _ = feed(clock, 0, range(10, 14), nxt)  # and back again
    assert got[:2] == [(None, "past_stamp")] * 2 and got[2] == (8, None) and clock.resyncs == 2


def test_outliers_that_do_not_agree_never_re_sync():
    clock = StepClock(P, confirm=2)
    _, nxt = feed(clock, 0, range(3), 0)
    assert clock.place(T0 + 40 * P, T0 + 3 * P, nxt) == (None, "future_stamp")
    assert clock.place(T0 + 90 * P, T0 + 3 * P + 1, nxt) == (None, "future_stamp")  # 50 s apart: not one clock
    assert clock.resyncs == 0


def test_oversampling_gives_one_reading_per_step_and_counts_the_rest_as_extra():
    clock = StepClock(P)
    reasons, steps, nxt = [], [], 0
    for i in range(800 * 5):  # 800 Hz for 5 s
        now = T0 + i * P // 800 + 1_000_000
        step, why = clock.place(T0 + i * P // 800, now, nxt)
        if step is not None:
            steps.append(step)
            nxt = step + 1
        else:
            reasons.append(why)
    assert steps == [0, 1, 2, 3, 4, 5] and set(reasons) == {"extra"}


def test_out_of_order_out_of_range_and_a_gap_explained_by_elapsed_time():
    clock = StepClock(P, max_gap=10)
    _, nxt = feed(clock, 0, range(3), 0)
    assert clock.place(T0 - P, T0 + 3 * P, nxt) == (None, "past_stamp")  # 4 s late: beyond max_lead (3 periods)
    assert clock.place(T0 + 1 * P, T0 + 3 * P + 1, nxt) == (None, "out_of_order")  # 2 s late: its step was taken
    assert clock.place(T0 + 9 * P, T0 + 9 * P + 1, nxt) == (9, None)  # silent for 6 s: a real gap, taken
    assert clock.place(T0 + 30 * P, T0 + 30 * P, 10) == (None, "out_of_range")  # beyond max_gap, even if on time


def test_max_lead_0_lets_stamps_only_number_the_steps():
    clock = StepClock(P, max_lead=0)
    assert clock.place(T0, T0, 0) == (0, None)
    assert clock.place(T0 + 12 * P, T0 + 1, 1) == (12, None)  # a fast replay: 12 steps in 1 ns


def test_a_node_clock_jump_restarts_the_deadlines_and_the_next_reading_takes_the_next_step():
    clock = StepClock(P)
    _, nxt = feed(clock, 0, range(3), 0)
    later = T0 + 3000 * P  # the node clock jumped 3000 s (use_sim_time switched back)
    clock.resync(later, nxt, 1.5)
    assert clock.deadline_ns(nxt, 1.5) == later + int(1.5 * P)
    assert clock.place(T0 + 3 * P, later + 1, nxt) == (nxt, None)
    assert clock.place(T0 + 4 * P, later + P, nxt + 1) == (nxt + 1, None)


def test_a_fixed_start_maps_the_first_reading_by_its_stamp_and_reset_forgets_everything():
    fixed = StepClock(P, start_ns=0)
    assert fixed.deadline_ns(0, 1.5) == int(1.5 * P)  # before any reading: stamps taken to be on the node clock
    assert fixed.place(10 * P, 10 * P + 7, 0) == (10, None)
    clock = StepClock(P)
    feed(clock, 0, range(3), 0)
    clock.reset()
    assert clock.start_ns is None and clock.place(5000 * P, 7, 0) == (0, None)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        StepClock(0)
    with pytest.raises(ValueError):
        StepClock(P, max_gap=0)
