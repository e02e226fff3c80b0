"""CPU and memory of a swarm mission: one process per drone vs K drones per process (shared executor).

    .venv/bin/python bench/bench_swarm_modes.py [--drones 20] [--group 10] [--repeats 3] [--out results]

Runs `drone-energy swarm --json --no-record` (real processes; each mission in a
fresh runner process) `repeats` times per mode and prints the medians of total CPU seconds, total peak PSS
and RSS, wall and mission seconds, and the grouped/ungrouped ratios. Writes them to OUT/swarm_modes.md
(the table, with the command and the machine's load), OUT/swarm_modes.csv (every mission) and
OUT/swarm_modes.png (the medians of both modes side by side).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

#: (key, column title, format) of the measured quantities, in table order.
COLUMNS = (("cpu_s", "CPU s", "{:.1f}"), ("pss_mib", "PSS MiB", "{:.0f}"), ("rss_mib", "RSS MiB", "{:.0f}"),
           ("wall_s", "wall s", "{:.1f}"), ("mission_s", "mission s", "{:.2f}"))


def measure(drones: int, group: int, repeats: int, tmp: Path) -> list[dict]:
    """One row per mission of `drones` drones, `group` per process."""
    rows = []
    for r in range(repeats):
        cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--no-record", "--drones", str(drones),
               "--group", str(group), "--run-dir", str(tmp / f"g{group}_{r}")]
        s = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=False).stdout.strip().splitlines()[-1])
        if not s["ok"]:
            raise SystemExit(f"mission failed: {s['errors']}")
        p = s["processes"]
        rows.append({"group": group, "repeat": r, "cpu_s": round(p["total_cpu_seconds"] + p["runner"]["cpu_seconds"], 2),
                     "pss_mib": round(p["total_peak_pss_mib"], 1), "rss_mib": round(p["total_peak_rss_mib"], 1),
                     "wall_s": round(s["wall_seconds"], 2), "mission_s": round(s["mission_seconds"], 3),
                     "decisions_match": s["decisions_match"], "load_1min": round(os.getloadavg()[0], 2)})
    return rows


def medians(rows: list[dict]) -> dict[str, float]:
    return {k: statistics.median(r[k] for r in rows) for k, *_ in COLUMNS}


def markdown(args: argparse.Namespace, one: dict, grouped: dict, loads: list[float]) -> str:
    cmd = f"bench/bench_swarm_modes.py --drones {args.drones} --group {args.group} --repeats {args.repeats}"
    head = "| mode | " + " | ".join(t for _, t, _ in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 1)]
    for name, m in (("1 drone per process", one), (f"{args.group} drones per process", grouped)):
        lines.append(f"| {name} | " + " | ".join(f.format(m[k]) for k, _, f in COLUMNS) + " |")
    lines.append("| ratio grouped / one per drone | " + " | ".join(f"{grouped[k] / one[k]:.2f}" for k, *_ in COLUMNS)
                 + " |")
    return f"""# One process per drone against {args.group} per process

Made by `{cmd}` (the files are rewritten by each run). {args.drones} drones, lockstep `drone-energy swarm
--json --no-record`, policy dp, seed 0; medians of {args.repeats} missions per mode, each in a fresh runner
process, on this 2-core machine shared with other jobs (1-minute load average {min(loads):.1f}-{max(loads):.1f}
over the missions). CPU: user + system seconds of every process; PSS and RSS: the sum of each process's
peak. Every mission in `swarm_modes.csv`.

<!-- swarm-modes:begin -->
{chr(10).join(lines)}
<!-- swarm-modes:end -->

![medians of both modes](swarm_modes.png)
"""


def plot(args: argparse.Namespace, one: dict, grouped: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(COLUMNS), figsize=(3 * len(COLUMNS), 3.4))
    for ax, (k, title, _) in zip(axes, COLUMNS, strict=True):
        ax.bar([0, 1], [one[k], grouped[k]], color=["C0", "C1"])
        ax.set_xticks([0, 1], ["1 / process", f"{args.group} / process"])
        ax.set_title(title)
    fig.suptitle(f"{args.drones} drones: medians of {args.repeats} missions per mode", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drones", type=int, default=20)
    ap.add_argument("--group", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("results"), help="where swarm_modes.{md,csv,png} go")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = measure(args.drones, 1, args.repeats, Path(tmp)) + measure(args.drones, args.group, args.repeats,
                                                                          Path(tmp))
    one, grouped = medians([r for r in rows if r["group"] == 1]), medians([r for r in rows if r["group"] != 1])
    print(f"{args.drones} drones, medians of {args.repeats} missions each")
    print(f"{'':<22} {'CPU s':>8} {'PSS MiB':>9} {'RSS MiB':>9} {'wall s':>8} {'mission s':>10}")
    for name, m in (("1 drone/process", one), (f"{args.group} drones/process", grouped)):
        print(f"{name:<22} {m['cpu_s']:>8.1f} {m['pss_mib']:>9.0f} {m['rss_mib']:>9.0f} {m['wall_s']:>8.1f} "
              f"{m['mission_s']:>10.2f}")
    print("grouped / one-per-drone: " + ", ".join(f"{k} {grouped[k] / one[k]:.2f}" for k in one))
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "swarm_modes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (args.out / "swarm_modes.md").write_text(markdown(args, one, grouped, [r["load_1min"] for r in rows]))
    plot(args, one, grouped, args.out / "swarm_modes.png")
    print(f"wrote {args.out}/swarm_modes.md, .csv, .png")


if __name__ == "__main__":
    main()
