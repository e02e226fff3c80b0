"""Record a sample mission with the project's own nodes: sim_node, belief_nodes, recorder_node.

    .venv/bin/python bags/make_sample.py [--drones 4] [--seed 1] [--out bags/sample_4drones_seed1]

Every node runs as its own process (lib/drone_energy/<exe>, what `ros2 run`
starts) on a free ROS_DOMAIN_ID with localhost discovery: the recorder
subscribes to every drone's topics before any publisher exists
(`expect_drones`), the belief_nodes (policy `dp` on the embedded defaults)
come up, the recorder's status file shows them matched, then the lockstep
sim_node runs one mission (`extra_subscribers:=1`: it waits for the recorder on its
own topics too). When every step's messages are in the bag, the nodes are
stopped with SIGINT and the recorder finishes the bag. Check it with
`drone-energy replay <out>` (zero mismatches expected).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from drone_energy import bag
from drone_energy.domain import claim_domain
from drone_energy.supervisor import Supervisor

LIB = Path(sys.prefix) / "lib" / "drone_energy"


def record(out: Path, drones: int, seed: int, steps: int = 0) -> dict:
    domain, _lock = claim_domain()
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "AMENT_PREFIX_PATH": os.pathsep.join(p for p in (sys.prefix, os.environ.get("AMENT_PREFIX_PATH")) if p)}
    env.pop("ROS_LOCALHOST_ONLY", None)
    work = Path(tempfile.mkdtemp(prefix="drone_energy_sample_"))
    status, result = work / "recorder.json", work / "result.json"
    with Supervisor(log_dir=work / "logs") as sup:
        rec = sup.start("recorder", [str(LIB / "recorder_node"), "--ros-args", "-p", f"output:={out}",
                                     "-p", f"expect_drones:={drones}", "-p", f"status_file:={status}",
                                     "-p", "poll_period:=0.1"], env=env)
        nodes = [sup.start(f"belief_{i}", [str(LIB / "belief_node"), "--ros-args", "-r", f"__ns:=/drone_{i}"], env=env)
                 for i in range(drones)]
        outputs = {f"/drone_{i}/{t}" for i in range(drones) for t in ("belief", "recharge_cmd")}
        sup.wait_until(lambda: status.is_file() and outputs <= set(json.loads(status.read_text())["matched"]),
                       timeout=120, what="the recorder matched to every belief_node", watch=[rec, *nodes])
        sim = sup.start("sim", [str(LIB / "sim_node"), "--ros-args", "-p", f"drones:={drones}", "-p", f"seed:={seed}",
                                "-p", f"steps:={steps}", "-p", f"result_file:={result}", "-p", "extra_subscribers:=1",
                                "-p", "step_timeout:=30.0"], env=env)
        sup.wait_until(lambda: not sim.alive(), timeout=600, what="the mission", watch=[rec, *nodes])
        if sim.popen.returncode != 0:
            raise RuntimeError(f"sim_node failed:\n{sim.log_tail()}")
        mission = json.loads(result.read_text())
        n = mission["steps"]
        want = {f"/drone_{i}/{t}": n for i in range(drones) for t in ("belief", "recharge_cmd", "true_level")}

        def complete() -> bool:
            counts = bag.BagReader(out).count()
            return all(counts.get(t, 0) >= k for t, k in want.items())

        sup.wait_until(complete, timeout=60, what="every message flushed", watch=[rec])
        sup.stop_all(order=[*nodes, rec])
        if rec.popen.returncode != 0:
            raise RuntimeError(f"recorder_node exited {rec.popen.returncode}:\n{rec.log_tail()}")
    return mission


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drones", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=0, help="0: the model horizon")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    out = args.out or Path(__file__).resolve().parent / f"sample_{args.drones}drones_seed{args.seed}"
    mission = record(out, args.drones, args.seed, args.steps)
    size = sum(f.stat().st_size for f in out.iterdir())
    print(f"{out}: {sum(bag.BagReader(out).count().values())} messages, {size / 1024:.1f} KiB; "
          f"mean discounted cost {mission['mean_discounted_cost']:.4f}")


if __name__ == "__main__":
    main()
