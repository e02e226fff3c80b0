"""One swarm across simulated hosts, with and without radio faults, against the same swarm on one host.

    .venv/bin/python bench/bench_multihost.py [--drones 100] [--group 10] [--hosts 5] [--steps 50]
        [--down-seconds 10] [--loss 20] [--write results/scaling.md]

Runs `drone-energy swarm --json --no-record` (real processes, each mission in a fresh runner process)
four times on the same seed: on one host; on H hosts (network namespaces, needs root); on H hosts with
host 1's link down for --down-seconds from step 5; on H hosts with --loss % of host 1's packets dropped
for --down-seconds from step 5. Prints wall, graph and mission seconds, CPU, PSS per drone, the steps
the faulted host's drones took predict-only and whether every decision matched offline, and the ratios
to the one-host run. `--write FILE` puts the table into FILE's multi-host section (between its
markers; `drone-energy experiment scaling` keeps that section when it rewrites the file).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from drone_energy.experiments.scaling import MULTIHOST_MARKERS, replace_marked

FAULT_STEP = 5


def mission(args: argparse.Namespace, tmp: Path, name: str, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--no-record", "--drones", str(args.drones),
           "--group", str(args.group), "--steps", str(args.steps), "--seed", str(args.seed), "--run-dir",
           str(tmp / name), *extra]
    print(f"{name}: {' '.join(cmd[3:])}", file=sys.stderr, flush=True)
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    lines = out.stdout.strip().splitlines()
    if not lines:
        raise SystemExit(f"{name}: no summary; {out.stderr[-1500:]}")
    s = json.loads(lines[-1])
    if not s["ok"]:
        raise SystemExit(f"{name}: mission failed: {s['errors']}")
    return s


def row(name: str, s: dict) -> dict:
    p = s["processes"]
    hosts = s.get("hosts") or {}
    faulted = [i for i, h in enumerate(hosts.get("drone_host", [])) if h == 1] if hosts.get("link_events") else []
    missed = [len(r.get("missed_steps", [])) for r in s["per_drone"]]
    return {
        "run": name, "hosts": hosts.get("hosts", 1), "wall_s": s["wall_seconds"], "graph_s": s["graph_seconds"],
        "mission_s": s["mission_seconds"], "cpu_s": p["total_cpu_seconds"] + p["runner"]["cpu_seconds"],
        "pss_per_drone_mib": p["total_peak_pss_mib"] / s["drones"],
        "faulted_drones": len(faulted),
        "missed_per_faulted_drone": (sum(missed[i] for i in faulted) / len(faulted)) if faulted else 0.0,
        "stragglers": s["stragglers"], "missed_elsewhere": sum(m for i, m in enumerate(missed) if i not in faulted),
        "decisions_match": s["decisions_match"], "total_cost": s["total_cost"],
        "offline_total_cost": s["offline_total_cost"],
        "link_bytes_host1": (hosts.get("link_bytes") or [{}, {}])[1].get("tx_bytes", 0) +
                            (hosts.get("link_bytes") or [{}, {}])[1].get("rx_bytes", 0),
    }


def table(rows: list[dict], args: argparse.Namespace) -> str:
    one = rows[0]
    lines = [
        f"`bench/bench_multihost.py --drones {args.drones} --group {args.group} --hosts {args.hosts} --steps "
        f"{args.steps} --down-seconds {args.down_seconds:g} --loss {args.loss:g}`: {args.drones} drones, "
        f"{args.group} per belief process, seed {args.seed}, lockstep, one mission per row on this 2-core "
        f"machine. Hosts are network namespaces on one bridge (swarm/hosts.py), every packet between them "
        f"UDP over the veths; the faults hit host 1 from step {FAULT_STEP} for {args.down_seconds:g} s; with a fault "
        "the sim waits 2 s for a step's decisions (`--step-timeout`), 1 s when only drones silent in the step before "
        "are missing (`--silent-timeout`).",
        "",
        "| run | hosts | wall (s) | graph (s) | mission (s) | CPU (s) | PSS/drone (MiB) | drones on host 1 | "
        "predict-only steps per host-1 drone | predict-only steps elsewhere | stragglers | host 1 link (kB) | "
        "decisions match | total cost | offline total |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['hosts']} | {r['wall_s']:.1f} | {r['graph_s']:.1f} | {r['mission_s']:.1f} | "
            f"{r['cpu_s']:.1f} | {r['pss_per_drone_mib']:.1f} | {r['faulted_drones'] or '-'} | "
            f"{r['missed_per_faulted_drone']:.1f} | {r['missed_elsewhere']} | {r['stragglers']} | "
            f"{r['link_bytes_host1'] / 1000:.0f} | {'yes' if r['decisions_match'] else 'NO'} | "
            f"{r['total_cost']:.3f} | {r['offline_total_cost']:.3f} |")
    lines += ["", "Ratios to the one-host run: " + "; ".join(
        f"{r['run']}: wall {r['wall_s'] / one['wall_s']:.2f}, CPU {r['cpu_s'] / one['cpu_s']:.2f}, PSS/drone "
        f"{r['pss_per_drone_mib'] / one['pss_per_drone_mib']:.2f}" for r in rows[1:]) + "."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--drones", type=int, default=100)
    ap.add_argument("--group", type=int, default=10)
    ap.add_argument("--hosts", type=int, default=5)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--down-seconds", type=float, default=10.0)
    ap.add_argument("--loss", type=float, default=20.0, help="percent of host 1's packets dropped in the loss run")
    ap.add_argument("--write", metavar="FILE", help="put the table into FILE's multi-host section")
    args = ap.parse_args()
    h, fault = str(args.hosts), f"1:{FAULT_STEP}:{args.down_seconds:g}"
    runs = [("one host", []), (f"{h} hosts", ["--hosts", h]),
            (f"{h} hosts, link down", ["--hosts", h, "--link-down", fault]),
            (f"{h} hosts, {args.loss:g} % loss", ["--hosts", h, "--link-loss", f"{fault}:{args.loss:g}"])]
    with tempfile.TemporaryDirectory(prefix="drone_energy_multihost_") as tmp:
        rows = [row(name, mission(args, Path(tmp), f"run{i}", extra)) for i, (name, extra) in enumerate(runs)]
    text = table(rows, args)
    print(text)
    if args.write:
        path = Path(args.write)
        path.write_text(replace_marked(path.read_text() if path.exists() else "", MULTIHOST_MARKERS,
                                       "## One swarm over several hosts (`swarm --hosts`)\n\n" + text))


if __name__ == "__main__":
    main()
