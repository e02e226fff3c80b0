"""Gauge resets and battery swaps are not consumption: the fit splits the recording there (issue 24)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from drone_energy.logs.charges import Z_ROBUST, fit_flights, robust_scale
from drone_energy.logs.series import SEC, BatterySeries, flights

#: (step, % points the gauge is set up or down by at that step): what an operator's BATTERY_RESET does.
RESETS = ((50, -20.0), (120, 15.0), (200, -10.0), (260, -12.0), (330, 10.0))
KEYS = ("mean_consumption", "sd_consumption", "sd_observation")


def gauge(seed: int, resets=(), steps: int = 400, dbar: float = 3.0, sd_d: float = 1.0, sd_eta: float = 2.0,
          whole: bool = False) -> np.ndarray:
    """One seeded flight's readings; a charge of 70 % below 15 %; a reset shifts every later reading."""
    rng = np.random.default_rng(seed)
    x, off, y = 90.0, 0.0, []
    shift = dict(resets)
    for t in range(steps):
        off += shift.get(t, 0.0)
        r = x + off + sd_eta * rng.standard_normal()
        y.append(np.round(r) if whole else r)
        x -= dbar + sd_d * rng.standard_normal()
        if x < 15:
            x += 70
    return np.array(y)


def fitted(y: np.ndarray):
    (f,) = flights(BatterySeries("sim", "sim", np.arange(y.size) * 10 * SEC, y), 10.0)
    fit, (found,), _ = fit_flights([f])
    return fit, found


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("gauge_kind", ["noisy", "whole percent"])
def test_resets_up_and_down_leave_the_parameters_of_the_flight_without_them(seed, gauge_kind):
    kw = {} if gauge_kind == "noisy" else {"dbar": 2.4, "sd_d": 0.3, "sd_eta": 0.0, "whole": True}
    clean, _ = fitted(gauge(seed, **kw))
    fit, found = fitted(gauge(seed, RESETS, **kw))
    for k in KEYS:  # the same flight: the estimates agree within their SEs (one reading lost per reset)
        assert abs(fit.estimates[k] - clean.estimates[k]) < clean.stderr[k], (k, fit.estimates, clean.estimates)
    # the resets found at their step (the jump shows in the reading of step t: flagged at t - 1; or at t when
    # that reading's noise hid part of it), in their direction; one may be missed (seed 1: the -12 two steps
    # after a charge, where the restarted filter's predictive SD is larger: its innovation is near the threshold)
    kinds = found.kinds
    hits = [("level drop" if d < 0 else "level jump") in (kinds.get(t - 1), kinds.get(t)) for t, d in RESETS]
    assert sum(hits) >= len(RESETS) - 1 and hits[0], (hits, kinds)
    times = {x["step"]: x["time_s"] for x in found.discontinuities()}
    assert times[49] == pytest.approx(50 * 10.0)  # the time of the reading that shows the new level


def test_the_old_one_sided_detection_took_the_drops_for_consumption():
    """Without the two-sided test (drops never flagged) the same flight's sigma_D is far off: the test can fail."""
    import drone_energy.logs.charges as charges

    y = gauge(0, RESETS)
    clean, _ = fitted(gauge(0))
    saved = charges.Z_ROBUST
    try:
        charges.Z_ROBUST = np.inf
        fit, found = fitted(y)
    finally:
        charges.Z_ROBUST = saved
    assert "level drop" not in found.kinds.values()
    assert abs(fit.estimates["sd_consumption"] - clean.estimates["sd_consumption"]) > 3 * clean.stderr["sd_consumption"]


def test_robust_scale_is_the_sd_for_normal_data_and_ignores_outliers():
    e = np.random.default_rng(3).standard_normal(20000)
    assert robust_scale(e) == pytest.approx(1.0, abs=0.03)
    e[:500] = 40.0  # 2.5 % gross outliers move it by little
    assert robust_scale(e) == pytest.approx(1.0, abs=0.08)
    assert np.isnan(robust_scale(np.array([np.nan])))
    assert Z_ROBUST > 3  # a false alarm costs one reading's information; Z_ROBUST keeps them rare


SITL = Path(__file__).resolve().parent / "data" / "sitl_copter_cut.bin"
#: (time s since boot, % points): in-flight ground-station resets written into the SITL log (flights 51-241 s,
#: 273-462 s, 495-684 s); what ArduCopter's AP_BattMonitor does on MAV_CMD_BATTERY_RESET: RemPct set, CurrTot
#: set to match (consumed = (1 - pct / 100) capacity).
SITL_RESETS = ((120.0, -15.0), (180.0, 10.0), (350.0, -20.0), (560.0, 12.0))


def with_resets(src: Path, dst: Path, resets=SITL_RESETS, logged: bool = True) -> Path:
    """The SITL log with BATTERY_RESET commands (MAVC) injected and its BAT records shifted after each, byte-exact
    records in the log's own formats (FMT), so DFReader reads it as any ArduPilot log. `logged` False: the
    commands are not written (a reset the log does not record: the levels alone must show it)."""
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(src), zero_time_base=True)
    bat, mavc = r.name_to_id["BAT"], r.name_to_id["MAVC"]
    fb, fm = r.formats[bat], r.formats[mavc]
    capacity = 2000.0  # BATT_CAPACITY of the SITL run (the log's PARM)
    col = {c: i for i, c in enumerate(fb.columns)}
    spans = sorted((ofs, mid) for mid, at in enumerate(r.offsets) for ofs in at)
    template = r.data_map[r.offsets[mavc][0]:r.offsets[mavc][0] + fm.len]
    pending = sorted(resets)
    shift = 0.0
    out = bytearray(r.data_map[:spans[0][0]])
    for ofs, mid in spans:
        rec = bytes(r.data_map[ofs:ofs + r.formats[mid].len])
        if mid == bat:
            v = list(struct.unpack(fb.msg_struct, rec[3:]))
            while pending and v[0] >= pending[0][0] * 1e6:
                t, d = pending.pop(0)
                pct = min(100.0, max(0.0, v[col["RemPct"]] + shift + d))
                m = list(struct.unpack(fm.msg_struct, template[3:]))
                m[0], m[6], m[7], m[8] = int(t * 1e6), 42651, 1.0, pct  # TimeUS, Cmd, P1 mask, P2 percent
                if logged:
                    out += template[:3] + struct.pack(fm.msg_struct, *m)
                shift = pct - v[col["RemPct"]]
            if shift:
                v[col["RemPct"]] = int(min(100, max(0, round(v[col["RemPct"]] + shift))))
                v[col["CurrTot"]] = (1 - v[col["RemPct"]] / 100) * capacity
            rec = rec[:3] + struct.pack(fb.msg_struct, *v)
        out += rec
    dst.write_bytes(bytes(out))
    return dst


@pytest.mark.skipif(not SITL.is_file(), reason="no SITL dataflash log committed")
@pytest.mark.parametrize("logged", [True, False])
def test_sitl_log_with_in_flight_resets_fits_as_the_log_without_them(tmp_path, logged):
    from msg_adapters import logs

    opts = logs.ReadOptions(step_seconds=10.0)
    clean = logs.load([SITL], opts)
    found = logs.load([with_resets(SITL, tmp_path / "resets.bin", logged=logged)], opts)
    a, _, _ = fit_flights(clean)
    b, split, _ = fit_flights(found)
    marks = {round(d["time_s"]): d["kind"] for f in split for d in f.discontinuities() if d["time_s"] is not None}
    for t, d in SITL_RESETS:
        if logged:  # the MAVC command, at its time
            assert marks.get(round(t)) == "battery reset", marks
        else:  # the level alone: up, the coulomb counter fell (CurrTot); down, the fitted filter's drop test
            near = [k for s, k in marks.items() if t <= s <= t + 10.5]
            assert near == (["level drop"] if d < 0 else ["gauge reset"]), (t, marks)
    # the autopilot's own coulomb counter: CurrTot's rise over each armed interval / BATT_CAPACITY, per 10 s
    counted = coulomb_rate(SITL)
    lo, hi = b.interval("mean_consumption")
    assert abs(b.estimates["mean_consumption"] / counted - 1) < 0.15 and lo <= counted <= hi, (counted, lo, hi)
    for k in KEYS:  # sigma_eta of this smooth gauge is at its bound 0 (no SE): compared within 0.01 % points
        se = a.stderr[k] if np.isfinite(a.stderr[k]) else 0.01
        assert abs(a.estimates[k] - b.estimates[k]) < se, (k, a.estimates, b.estimates)


def test_rosbags_bag_with_pack_swaps_splits_there_and_fits_as_without(tmp_path):
    """A bag written by the rosbags library, with recorded commands; five drones swap to a pack 15 % lower."""
    from logdata import NOT_SENT, simulate, write_rosbags_bag

    from drone_energy.commands.calibrate import discontinuity_lines
    from msg_adapters import logs

    sim = simulate(20, 50, seed=11)
    swaps = {i: (25, -15.0) for i in range(5)}
    opts = logs.ReadOptions(step_seconds=10.0)
    plain = logs.load([write_rosbags_bag(tmp_path / "plain", sim)], opts)
    swapped = logs.load([write_rosbags_bag(tmp_path / "swapped", sim, swaps=swaps)], opts)
    for f in swapped:
        i = int(f.name.rsplit("_", 1)[1])
        # the step of the last message before the new pack's first (anywhere between: the same likelihood)
        first = next(k for k in range(25, 50) if sim.kinds[i, k] != NOT_SENT)
        at = max(k for k in range(first) if sim.kinds[i, k] != NOT_SENT)  # the last reading before it
        want = {at: "battery swap"} if i in swaps else {}
        assert {k: v for k, v in f.kinds.items() if v != "command"} == want, f.name
    (d,) = [d for d in swapped[0].discontinuities() if d["kind"] == "battery swap"]
    assert abs(d["time_s"] - (1_750_000_000 + 25 * 10.0 + 0.002)) < 1e-6  # the message of the new pack
    a, _, _ = fit_flights(plain)
    b, _, _ = fit_flights(swapped)
    for k in KEYS:
        assert abs(a.estimates[k] - b.estimates[k]) < a.stderr[k], (k, a.estimates, b.estimates)
    report = "\n".join(discontinuity_lines(swapped))
    assert "## Where the recordings were split" in report and report.count("| battery swap |") == 5


def test_ulog_and_dataflash_reset_fields():
    """ULog battery_status: connected again, a new serial or capacity, discharged_mah falling; MSG texts."""
    from msg_adapters.logs import dataflash, ulog

    t = np.arange(8, dtype=np.int64) * 1_000_000
    data = {"connected": np.array([1, 1, 0, 1, 1, 1, 1, 1]), "serial_number": np.array([7, 7, 0, 0, 9, 9, 9, 9]),
            "capacity": np.array([5000] * 8), "discharged_mah": np.array([10, 20, 20, 0, 5, 15, 3, 13.0])}
    got = ulog._resets(data, t)
    assert got == [(3_000_000_000 - 1, "battery swap"), (4_000_000_000 - 1, "battery swap"),
                   (6_000_000_000 - 1, "gauge reset")]
    assert ulog._resets({"discharged_mah": np.array([1.0, 2.0, 2.5])}, t[:3]) == []
    assert dataflash.RESET_TEXT.search("Battery 1 reset to 80%") and dataflash.RESET_TEXT.search("batt swapped")
    assert not dataflash.RESET_TEXT.search("Battery failsafe") and not dataflash.RESET_TEXT.search("EKF3 reset yaw")


def coulomb_rate(path: Path, step_seconds: float = 10.0) -> float:
    """% of BATT_CAPACITY the autopilot's CurrTot counted per step while armed (all flights of the log)."""
    from pymavlink import DFReader

    r = DFReader.DFReader_binary(str(path), zero_time_base=True)
    capacity, arm, bat = None, [], []
    while (m := r.recv_match(type=["BAT", "ARM", "PARM"])) is not None:
        if m.get_type() == "PARM" and m.Name == "BATT_CAPACITY":
            capacity = float(m.Value)
        elif m.get_type() == "ARM":
            arm.append((m.TimeUS, bool(m.ArmState)))
        elif m.get_type() == "BAT":
            bat.append((m.TimeUS, float(m.CurrTot)))
    used = seconds = 0.0
    for (a, up), (b, down) in zip(arm[::2], arm[1::2], strict=True):
        assert up and not down
        xs = [x for x in bat if a <= x[0] < b]
        used += xs[-1][1] - xs[0][1]
        seconds += (xs[-1][0] - xs[0][0]) / 1e6
    return used / capacity * 100 / seconds * step_seconds
