"""The shipped DDPG actors against the exact DP: `drone-energy evaluate --against dp` for each, into results/.

    .venv/bin/python bench/shipped_actors.py [--episodes 100000] [--seed 1] [--out results]

Runs `drone-energy evaluate --policy actor:config/policies/NAME --against dp --episodes E --seed S --json`
for every actor directory under config/policies/ (about 30 s each at 100,000 episodes) and writes
OUT/shipped_actors.json (the command's JSON per actor) and OUT/shipped_actors.md (the paired gaps). The
numbers the docs quote for the shipped actors (docs/results/index.md) are read from that file.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

POLICIES = Path(__file__).resolve().parents[1] / "config" / "policies"


def evaluate(actor: Path, episodes: int, seed: int) -> dict:
    cmd = [sys.executable, "-m", "drone_energy.cli", "evaluate", "--policy", f"actor:config/policies/{actor.name}",
           "--against", "dp", "--episodes", str(episodes), "--seed", str(seed), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=POLICIES.parents[1])
    return json.loads(proc.stdout.strip().splitlines()[-1])


def markdown(doc: dict) -> str:
    e, s = doc["episodes"], doc["seed"]
    rows = ["| actor | cost (SE) | exact DP (SE) | gap (paired SE) | gap % | E critical / mission |",
            "|---|---|---|---|---|---|"]
    for name, r in doc["actors"].items():
        d, dp = r["difference"], r["against"]
        rows.append(f"| `{name}` | {r['mean']:.3f} ({r['stderr']:.3f}) | {dp['mean']:.3f} ({dp['stderr']:.3f}) "
                    f"| {d['mean']:.3f} ({d['stderr']:.3f}) | {100 * d['mean'] / dp['mean']:.2f} "
                    f"| {r['risk']['critical_per_mission']:.3f} |")
    return f"""# The shipped DDPG actors against the exact optimum

Made by `bench/shipped_actors.py --episodes {e} --seed {s}`: `drone-energy evaluate --policy
actor:config/policies/NAME --against dp --episodes {e} --seed {s}` for each actor under config/policies/,
{e:,} episodes of common random numbers (the gap is paired). Test: test/test_shipped_actors.py.

{chr(10).join(rows)}
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("results"))
    args = ap.parse_args()
    actors = sorted(d for d in POLICIES.iterdir() if (d / "actor.json").is_file())
    doc = {"episodes": args.episodes, "seed": args.seed,
           "actors": {d.name: evaluate(d, args.episodes, args.seed) for d in actors}}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "shipped_actors.json").write_text(json.dumps(doc, indent=1) + "\n")
    (args.out / "shipped_actors.md").write_text(markdown(doc))
    print(markdown(doc))


if __name__ == "__main__":
    main()
