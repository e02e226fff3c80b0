"""CPU and memory of a swarm mission: one process per drone vs K drones per process (shared executor).

    .venv/bin/python bench/bench_swarm_modes.py [--drones 20] [--group 10] [--repeats 3]

Runs `drone-energy swarm --json --no-record` (real processes; each mission in a
fresh runner process) `repeats` times per mode and prints the medians of total CPU seconds, total peak PSS
and RSS, wall and mission seconds, and the grouped/ungrouped ratios.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path


def measure(drones: int, group: int, repeats: int, tmp: Path) -> dict[str, float]:
    rows = []
    for r in range(repeats):
        cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--no-record", "--drones", str(drones),
               "--group", str(group), "--run-dir", str(tmp / f"g{group}_{r}")]
        s = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip().splitlines()[-1])
        if not s["ok"]:
            raise SystemExit(f"mission failed: {s['errors']}")
        p = s["processes"]
        rows.append({"cpu_s": p["total_cpu_seconds"] + p["runner"]["cpu_seconds"], "pss_mib": p["total_peak_pss_mib"],
                     "rss_mib": p["total_peak_rss_mib"], "wall_s": s["wall_seconds"], "mission_s": s["mission_seconds"]})
    return {k: statistics.median(r[k] for r in rows) for k in rows[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drones", type=int, default=20)
    ap.add_argument("--group", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        one = measure(args.drones, 1, args.repeats, Path(tmp))
        grouped = measure(args.drones, args.group, args.repeats, Path(tmp))
    print(f"{args.drones} drones, medians of {args.repeats} missions each")
    print(f"{'':<22} {'CPU s':>8} {'PSS MiB':>9} {'RSS MiB':>9} {'wall s':>8} {'mission s':>10}")
    for name, m in (("1 drone/process", one), (f"{args.group} drones/process", grouped)):
        print(f"{name:<22} {m['cpu_s']:>8.1f} {m['pss_mib']:>9.0f} {m['rss_mib']:>9.0f} {m['wall_s']:>8.1f} "
              f"{m['mission_s']:>10.2f}")
    print("grouped / one-per-drone: " + ", ".join(f"{k} {grouped[k] / one[k]:.2f}" for k in one))


if __name__ == "__main__":
    main()
