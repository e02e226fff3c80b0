"""Which step a battery reading belongs to, for readings from real sensors (no ROS here).

The reading's stamp decides its step: step = round((stamp - start) / period), with
`start` the stamp of step 0 (given, or the first reading's). The node's own clock
is related to the stamp clock by an *offset* (node time - stamp of a prompt
reading), estimated from the readings, so that a constant skew between the
autopilot's and the companion computer's clocks costs nothing:

* offset: the smallest (arrival - stamp) seen; it falls at once when a reading
  comes faster and rises by at most DRIFT (1 %) of the elapsed time otherwise,
  so it tracks a stamp clock running slow or fast without following one late
  reading.
* lead = stamp + offset - arrival: how far a stamp runs ahead of where the
  stamp clock should be. |lead| > max_lead periods marks the reading as an
  outlier: `future_stamp` or `past_stamp`, rejected, no step taken (so one
  bogus stamp never makes the node jump ahead). max_lead 0 turns this off
  (stamps that only number steps: a replay faster than real time with gaps).
* `confirm` outliers in a row that agree with each other (arrival - stamp
  within half a period) mean the stamp clock itself jumped: a *re-sync*.
  Re-syncing anchors the timeline on the reading: it takes the next step
  (start = stamp - next_step * period) and the offset is its own.
* The node clock jumping (use_sim_time switched, a wall-clock step) is the
  caller's to notice (`deadline_ns` far in the past, a jump callback); it calls
  `resync(now)`: the deadlines restart from now and the next reading anchors
  the timeline again.
* Oversampling: another reading for the step just taken is `extra` (counted,
  not a rejection); a reading for an older step is `out_of_order`; one more
  than max_gap steps ahead is `out_of_range`.
"""

from __future__ import annotations

#: How fast the offset may rise (fraction of elapsed time): a stamp clock 1 % slow is still tracked.
DRIFT = 0.01

#: Reasons `place` gives for a reading that takes no step; "extra" is not a rejection.
CLOCK_REASONS = ("future_stamp", "past_stamp", "out_of_order", "out_of_range", "extra")


class StepClock:
    def __init__(self, period_ns: int, start_ns: int | None = None, max_gap: int = 1000, max_lead: float = 3.0,
                 confirm: int = 3) -> None:
        if period_ns <= 0:
            raise ValueError(f"step period must be > 0, got {period_ns} ns")
        if max_gap < 1 or max_lead < 0 or confirm < 1:
            raise ValueError(f"step clock: max_gap >= 1, max_lead >= 0, confirm >= 1 (got {max_gap}, {max_lead}, {confirm})")
        self.period_ns = int(period_ns)
        self.fixed_start = start_ns
        self.max_gap = int(max_gap)
        self.max_lead_ns = int(round(max_lead * period_ns))
        self.confirm = int(confirm)
        self.reset()

    def reset(self) -> None:
        """A new mission: step 0 is the fixed start or the next reading."""
        self.start_ns: int | None = self.fixed_start
        self.offset_ns: int | None = None  # node time - stamp of a prompt reading
        self._offset_at = 0  # node time of the last offset update
        self._anchor = self.fixed_start is None  # the next reading sets start and offset
        self._suspects: list[int] = []  # arrival - stamp of the outliers in a row
        self._suspect_kind = ""
        self.last_resync = ""  # what the last re-sync did, for the log
        self.resyncs = 0

    def resync(self, now_ns: int, next_step: int, after: float) -> bool:
        """The node clock jumped: deadlines restart from now, the next reading anchors the timeline.

        False (nothing to do) before the mission has a start.
        """
        if self.start_ns is None:
            return False
        # deadline_ns(next_step, after) == now + after * period from here on, until a reading anchors.
        self.offset_ns = now_ns - self.start_ns - next_step * self.period_ns
        self._offset_at = now_ns
        self._anchor = True
        self._suspects.clear()
        self.resyncs += 1
        return True

    def place(self, stamp_ns: int, now_ns: int, next_step: int) -> tuple[int | None, str | None]:
        """(step, None) for a usable stamp (step >= next_step), or (None, reason) from CLOCK_REASONS."""
        d = now_ns - stamp_ns
        if self._anchor:
            self._set_anchor(stamp_ns, now_ns, next_step)
            return next_step, None
        if self.offset_ns is None:  # a fixed start, first reading: its stamp decides, its delay is the offset
            self.offset_ns, self._offset_at = d, now_ns
        lead = self.offset_ns - d
        if self.max_lead_ns and abs(lead) > self.max_lead_ns:
            kind = "future_stamp" if lead > 0 else "past_stamp"
            if self._suspects and (kind != self._suspect_kind or abs(d - self._suspects[0]) > self.period_ns // 2):
                self._suspects.clear()
            self._suspect_kind = kind
            self._suspects.append(d)
            if len(self._suspects) < self.confirm:
                return None, kind
            self.last_resync = f"stamps jumped {lead / 1e9:+.3f} s against the node clock"
            self._set_anchor(stamp_ns, now_ns, next_step)
            self.resyncs += 1
            return next_step, None
        self._suspects.clear()
        step, why = self.step_of(stamp_ns, next_step)
        if step is None:
            return None, why
        # Track the offset: down at once (a faster reading), up at most DRIFT of the elapsed time.
        rise = max(0, int((now_ns - self._offset_at) * DRIFT))
        self.offset_ns = min(d, self.offset_ns + rise)
        self._offset_at = now_ns
        return step, None

    def step_of(self, stamp_ns: int, next_step: int) -> tuple[int | None, str | None]:
        """The stamps-only mapping, without the node clock (offline logs): the first stamp starts step 0."""
        if self.start_ns is None:
            self.start_ns, self._anchor = stamp_ns, False
        step = (stamp_ns - self.start_ns + self.period_ns // 2) // self.period_ns
        if step < next_step:
            return None, "extra" if step == next_step - 1 else "out_of_order"
        if step > next_step + self.max_gap:
            return None, "out_of_range"
        return int(step), None

    def _set_anchor(self, stamp_ns: int, now_ns: int, next_step: int) -> None:
        self.start_ns = stamp_ns - next_step * self.period_ns
        self.offset_ns, self._offset_at = now_ns - stamp_ns, now_ns
        self._anchor = False
        self._suspects.clear()

    def excess_delay_ns(self, stamp_ns: int, now_ns: int) -> int:
        """How much later than a prompt reading this one arrived (its age, free of clock skew)."""
        return now_ns - stamp_ns - (self.offset_ns if self.offset_ns is not None else now_ns - stamp_ns)

    def deadline_ns(self, step: int, after: float) -> int | None:
        """Node time at which step `step` counts as missed: start + offset + (step + after) * period.

        Before any reading with a fixed start the stamps are taken to be on the node clock (offset 0).
        """
        if self.start_ns is None:
            return None
        return self.start_ns + (self.offset_ns or 0) + int(round((step + after) * self.period_ns))
