"""Accuracy of the fit from recordings without belief topics, against the array (belief-topic) fit.

    .venv/bin/python bench/bench_fit_logs.py [--missions 10] [--drones 50] [--steps 50]

Each mission: `drones` x `steps` steps of 10 s under the optimal table of the
default model (true 3, 1, 2, 50, 4), with 5 % of the readings not sent, 5 %
"unknown" and 5 % voltage-only (test/logdata.py). Written by the `rosbags`
library as a bag with only battery_state (charges detected) and fitted with
`drone_energy.logs.charges.fit_flights`, and compared with the fit of the
arrays the controller saw with the recorded charges (what a bag with
recharge_cmd gives: test_logs shows it is the same fit). Prints per
parameter and source the median absolute relative error, the mean error
(bias), the empirical sd, the median reported SE and the 95 % coverage, and
the charges missed and falsely detected.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "test"))
from logdata import TRUE, simulate, write_rosbags_bag  # noqa: E402

from drone_energy import fit, mission  # noqa: E402
from drone_energy.logs.charges import fit_flights  # noqa: E402
from msg_adapters import logs  # noqa: E402


def _charge_errors(y: np.ndarray, a: np.ndarray, action: np.ndarray) -> tuple[int, int]:
    true, det = action > 0, np.isnan(a)
    missed = false = 0
    for i, j in np.argwhere(true):
        nxt = next((k for k in range(j + 1, y.shape[1]) if math.isfinite(y[i, k])), None)
        if nxt is not None and not det[i, j:nxt].any():
            missed += 1
    for i, j in np.argwhere(det):
        prv = max([k for k in range(j + 1) if math.isfinite(y[i, k])], default=0)
        if not true[i, prv:j + 1].any():
            false += 1
    return missed, false


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=10)
    ap.add_argument("--drones", type=int, default=50)
    ap.add_argument("--steps", type=int, default=50)
    args = ap.parse_args()
    want = {f: getattr(TRUE, f) for f, _ in fit.FIELDS}
    rows: dict[str, dict[str, list]] = {s: {k: [] for k in want} for s in ("arrays", "battery only")}
    ses: dict[str, dict[str, list]] = {s: {k: [] for k in want} for s in rows}
    seconds: dict[str, list] = {s: [] for s in rows}
    charges = [0, 0, 0]
    with tempfile.TemporaryDirectory() as tmp:
        for m in tqdm(range(args.missions), desc="missions"):
            sim = simulate(args.drones, args.steps, seed=1000 + m)
            tr = sim.trajectory
            t = time.perf_counter()
            fa = fit.fit(tr.reading, np.float32(tr.action).astype(float))
            seconds["arrays"].append(time.perf_counter() - t)
            path = write_rosbags_bag(Path(tmp) / f"m{m}", sim, commands=False)
            t = time.perf_counter()
            fb, found, _ = fit_flights(logs.load([path], logs.ReadOptions(step_seconds=10.0)))
            seconds["battery only"].append(time.perf_counter() - t)
            y, a = mission.arrays(found)
            miss, false = _charge_errors(y, a, tr.action)
            charges = [charges[0] + int((tr.action > 0).sum()), charges[1] + miss, charges[2] + false]
            for src, f in (("arrays", fa), ("battery only", fb)):
                for k in want:
                    rows[src][k].append(f.estimates[k])
                    ses[src][k].append(f.stderr[k])
    print(f"\n{args.missions} missions of {args.drones} drones x {args.steps} steps; charges {charges[0]}, "
          f"missed {charges[1]}, false alarms {charges[2]} (battery only)")
    print(f"{'parameter':<10} {'source':<13} {'med |rel err|':>13} {'mean err':>9} {'emp. sd':>8} {'med SE':>8} "
          f"{'95% cover':>9} {'fit s':>6}")
    for k, sym in fit.FIELDS:
        for src in rows:
            e, s = np.array(rows[src][k]), np.array(ses[src][k])
            cover = np.mean(np.abs(e - want[k]) <= 1.96 * s)
            print(f"{sym:<10} {src:<13} {np.median(np.abs(e / want[k] - 1)):>12.2%} {np.mean(e) - want[k]:>+9.4f} "
                  f"{e.std(ddof=1):>8.4f} {np.median(s):>8.4f} {cover:>9.0%} {statistics.median(seconds[src]):>6.1f}")


if __name__ == "__main__":
    main()
