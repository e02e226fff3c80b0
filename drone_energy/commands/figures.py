"""`drone-energy figures`: policy structure (exact DP and DDPG) and a mission trajectory, PNGs in results/."""

from __future__ import annotations

import argparse
from pathlib import Path

from drone_energy.commands.common import add_config_option, load
from drone_energy.config import share_dir
from drone_energy.errors import ConfigError, DroneEnergyError
from drone_energy.policies import TablePolicy, policy_from_spec
from drone_energy.solver import solve_exact


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("figures", help="policy structure at t=0,25,45 and a mission trajectory (PNGs in results/)")
    add_config_option(p)
    p.add_argument("--actor", action="append", metavar="DIR",
                   help="DDPG actor artifact directory (repeatable; default: every directory under config/policies/)")
    p.add_argument("--mission", metavar="FILE",
                   help="mission record of a swarm run (default: the newest bags/*/mission.json)")
    p.add_argument("--drone", type=int, default=0, help="which drone of the mission to plot (default 0)")
    p.add_argument("--out", default="results", help="output directory (default results/)")
    p.set_defaults(func=run)


def find_actors(explicit: list[str] | None) -> tuple[list[Path], str]:
    """Actor directories to plot and a note on where they came from."""
    if explicit:
        return [Path(d) for d in explicit], "given"
    root = share_dir() / "config" / "policies"
    dirs = sorted(d for d in root.iterdir() if d.is_dir()) if root.is_dir() else []
    return dirs, f"found under {root}" if dirs else f"none under {root}"


def newest_mission() -> Path | None:
    found = sorted(Path("bags").glob("*/mission.json"), key=lambda p: p.stat().st_mtime)
    return found[-1] if found else None


def run(args: argparse.Namespace) -> int:
    from drone_energy.experiments.paper_comparison import PAPER_THRESHOLDS
    from drone_energy.figures import STEPS, load_mission, mission_trajectory, policy_structure

    params, options = load(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    dp = TablePolicy.from_solution(solve_exact(params, **options), name="exact DP")
    actor_dirs, where = find_actors(args.actor)
    actors, skipped = [], []
    for d in actor_dirs:
        try:
            actors.append((f"DDPG {d.name}", policy_from_spec(f"actor:{d}", params)))
        except DroneEnergyError as exc:
            if args.actor:
                raise
            skipped.append(f"{d.name}: {exc}")
    note = "" if actors else "DDPG actor absent (no actor artifacts under config/policies/)"
    if actors:
        print(f"DDPG actors ({where}): {', '.join(n for n, _ in actors)}")
    else:
        print(f"DDPG actors: {where}; the structure figure shows the exact DP only")
    for s in skipped:
        print(f"  skipped {s}")
    path = out / "policy_structure.png"
    shown = policy_structure(params, dp, actors, path, STEPS, PAPER_THRESHOLDS, note)
    print(f"wrote {path}: exact DP (s_t, S_t) " + ", ".join(
        f"t={t}: ({'never' if s is None else f'{s:.2f}'}, {S:.2f})" for t, (s, S) in shown.items()))

    mission = Path(args.mission) if args.mission else newest_mission()
    if mission is None:
        print("no mission record (run `drone-energy swarm --record-dir bags/NAME` first): trajectory figure skipped")
        return 0
    try:
        doc = load_mission(mission)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"--mission {mission}: {exc}") from None
    if not 0 <= args.drone < len(doc["drones"]):
        raise ConfigError(f"--drone {args.drone}: the mission has drones 0..{len(doc['drones']) - 1}")
    path = out / "mission_trajectory.png"
    mission_trajectory(doc, path, args.drone, dp)
    print(f"wrote {path} from {mission} (drone {args.drone})")
    return 0
