"""One swarm across simulated hosts, with and without radio faults, against the same swarm on one host.

    .venv/bin/python bench/bench_multihost.py [--sizes 200:20,500:50] [--hosts 5] [--steps 50]
        [--down-seconds 12] [--loss 20] [--step-timeout 5] [--silent-timeout 1] [--write results/scaling.md]

For each size N:K (N drones, K per belief process) runs `drone-energy swarm --json --no-record`
(real processes, each mission in a fresh runner process) four times on the same seed: on one host;
on H hosts (network namespaces, needs root); on H hosts with host 1's link down for --down-seconds
from step 5; on H hosts with --loss % of host 1's packets dropped for --down-seconds from step 5.
Prints wall, graph and mission seconds, CPU, PSS per drone, the steps
the faulted host's drones took predict-only and whether every decision matched offline, and the ratios
to the one-host run. `--write FILE` puts the tables into FILE's multi-host section (between its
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


def mission(args: argparse.Namespace, size: tuple[int, int], tmp: Path, name: str, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "drone_energy.cli", "swarm", "--json", "--no-record", "--drones", str(size[0]),
           "--group", str(size[1]), "--steps", str(args.steps), "--seed", str(args.seed), "--run-dir",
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
        "late_elsewhere": sum(r["stragglers"] for r in s["per_drone"] if r["drone"] not in faulted),
        "decisions_match": s["decisions_match"], "total_cost": s["total_cost"],
        "offline_total_cost": s["offline_total_cost"],
        "link_bytes_host1": (hosts.get("link_bytes") or [{}, {}])[1].get("tx_bytes", 0) +
                            (hosts.get("link_bytes") or [{}, {}])[1].get("rx_bytes", 0),
    }


def intro(args: argparse.Namespace) -> str:
    return (f"`bench/bench_multihost.py --sizes {args.sizes} --hosts {args.hosts} --steps {args.steps} --down-seconds "
            f"{args.down_seconds:g} --loss {args.loss:g} --step-timeout {args.step_timeout:g} --silent-timeout "
            f"{args.silent_timeout:g}`: seed {args.seed}, lockstep, one mission per row on this "
            "2-core machine (shared with other jobs: times are indicative). Hosts are network namespaces on one "
            "bridge (swarm/hosts.py), every packet between them UDP over the veths; the faults hit host 1 from step "
            f"{FAULT_STEP} for {args.down_seconds:g} s. In every run the sim waits {args.step_timeout:g} s for a step's "
            f"decisions (`--step-timeout`), {args.silent_timeout:g} s when only drones silent in the step before are "
            "missing (`--silent-timeout`); a decision later than that is a straggler (charged nothing, "
            "replayed so offline). Stragglers elsewhere than host 1 are drones slowed by the machine's load, "
            "not by the fault: they had every reading (no predict-only step).")


def table(rows: list[dict], size: tuple[int, int]) -> str:
    one = rows[0]
    lines = [
        f"**{size[0]} drones, {size[1]} per belief process:**",
        "",
        "| run | hosts | wall (s) | graph (s) | mission (s) | CPU (s) | PSS/drone (MiB) | drones on host 1 | "
        "predict-only steps per host-1 drone | predict-only steps elsewhere | stragglers | of them elsewhere | "
        "host 1 link (kB) | "
        "decisions match | total cost | offline total |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['run']} | {r['hosts']} | {r['wall_s']:.1f} | {r['graph_s']:.1f} | {r['mission_s']:.1f} | "
            f"{r['cpu_s']:.1f} | {r['pss_per_drone_mib']:.1f} | {r['faulted_drones'] or '-'} | "
            f"{r['missed_per_faulted_drone']:.1f} | {r['missed_elsewhere']} | {r['stragglers']} | {r['late_elsewhere']} | "
            f"{r['link_bytes_host1'] / 1000:.0f} | {'yes' if r['decisions_match'] else 'NO'} | "
            f"{r['total_cost']:.3f} | {r['offline_total_cost']:.3f} |")
    lines += ["", "Ratios to the one-host run: " + "; ".join(
        f"{r['run']}: wall {r['wall_s'] / one['wall_s']:.2f}, CPU {r['cpu_s'] / one['cpu_s']:.2f}, PSS/drone "
        f"{r['pss_per_drone_mib'] / one['pss_per_drone_mib']:.2f}" for r in rows[1:]) + "."]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="200:20,500:50", help="N:K,... (N drones, K per belief process)")
    ap.add_argument("--hosts", type=int, default=5)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--down-seconds", type=float, default=12.0)
    ap.add_argument("--step-timeout", type=float, default=5.0)
    ap.add_argument("--silent-timeout", type=float, default=1.0)
    ap.add_argument("--loss", type=float, default=20.0, help="percent of host 1's packets dropped in the loss run")
    ap.add_argument("--write", metavar="FILE", help="put the table into FILE's multi-host section")
    args = ap.parse_args()
    try:
        sizes = [(int(n), int(k)) for n, k in (spec.split(":") for spec in args.sizes.split(","))]
    except ValueError:
        raise SystemExit(f"--sizes: expected N:K,..., got {args.sizes!r}") from None
    h, fault = str(args.hosts), f"1:{FAULT_STEP}:{args.down_seconds:g}"
    timeouts = ["--step-timeout", f"{args.step_timeout:g}", "--silent-timeout", f"{args.silent_timeout:g}"]
    runs = [("one host", []), (f"{h} hosts", ["--hosts", h]),
            (f"{h} hosts, link down", ["--hosts", h, "--link-down", fault]),
            (f"{h} hosts, {args.loss:g} % loss", ["--hosts", h, "--link-loss", f"{fault}:{args.loss:g}"])]
    tables = [intro(args)]
    with tempfile.TemporaryDirectory(prefix="drone_energy_multihost_") as tmp:
        for size in sizes:
            rows = [row(name, mission(args, size, Path(tmp), f"n{size[0]}_run{i}", extra + timeouts))
                    for i, (name, extra) in enumerate(runs)]
            tables.append(table(rows, size))
            print(tables[-1], flush=True)
    text = "\n\n".join(tables)
    if args.write:
        path = Path(args.write)
        path.write_text(replace_marked(path.read_text() if path.exists() else "", MULTIHOST_MARKERS,
                                       "## One swarm over several hosts (`swarm --hosts`)\n\n" + text))


if __name__ == "__main__":
    main()
