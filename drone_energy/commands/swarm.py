"""`drone-energy swarm`: a simulated swarm mission over ROS 2, checked against the offline evaluator."""

from __future__ import annotations

import argparse
import json
import sys
from datetime import UTC, datetime

from drone_energy.errors import ConfigError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("swarm", help="run sim_node + N belief_nodes + recorder_node as processes; check vs offline")
    p.add_argument("--drones", type=int, default=10, help="number of drones (default 10)")
    p.add_argument("--policy", default="dp", help="dp (solved once), a table file, static:LOW,HIGH, failsafe:PCT, actor:DIR")
    p.add_argument("--config", metavar="F", help="YAML config with a model: section (default: embedded defaults)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws; drone i is episode i (default 0)")
    p.add_argument("--steps", type=int, default=0, help="mission length in steps (default: the model horizon T)")
    p.add_argument("--mode", choices=("lockstep", "free"), default="lockstep")
    p.add_argument("--rate", type=float, default=10.0,
                   help="free mode: steps per second on the wall clock (default 10); the belief nodes' watchdog and "
                        "stamp lead check are on")
    p.add_argument("--group", type=int, default=1, metavar="K",
                   help="drones per belief process, on one shared executor (default 1: one process per drone)")
    p.add_argument("--discovery", choices=("auto", "localhost", "server"), default="auto",
                   help="auto: a Fast DDS discovery server above 30 participants, else localhost (default auto)")
    rec = p.add_mutually_exclusive_group()
    rec.add_argument("--record-dir", metavar="DIR", help="bag directory (default bags/swarm_<N>_<UTC time>)")
    rec.add_argument("--no-record", action="store_true", help="run without the recorder_node")
    p.add_argument("--baseline", metavar="P", action="append", default=[],
                   help="also evaluate policy P offline on the same draws (e.g. failsafe:30; repeatable)")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds for start-up plus mission (default 900)")
    p.add_argument("--step-timeout", type=float, default=None,
                   help="lockstep: seconds the sim waits for a drone's decision before it charges it nothing "
                        "(default 60; 2 with --link-down/--link-loss)")
    p.add_argument("--silent-timeout", type=float, default=None,
                   help="lockstep: the same wait when every drone still missing was silent in the step before too "
                        "(default: --step-timeout; 1 with --link-down/--link-loss, so a cut-off host slows each "
                        "step by 1 s)")
    p.add_argument("--run-dir", metavar="DIR", help="logs, policy table, sim result, summary (default: a temp dir)")
    p.add_argument("--kill-drone", action="append", default=[], metavar="I@STEP",
                   help="fault injection: SIGKILL drone I's process after it decided STEP (repeatable)")
    p.add_argument("--restart-drone", action="append", default=[], metavar="I@STEP",
                   help="fault injection: SIGKILL drone I after STEP and restart it from its last belief")
    p.add_argument("--kill-recorder-at", type=int, metavar="STEP", help="fault injection: SIGKILL the recorder after STEP")
    p.add_argument("--hosts", type=int, default=1, metavar="H",
                   help="spread the run over H simulated hosts (network namespaces on a private bridge; needs root): "
                        "sim, monitor, recorder and discovery server on host 0, the belief processes on hosts 1..H-1")
    p.add_argument("--link-down", action="append", default=[], metavar="HOST:STEP:SECONDS",
                   help="radio fault: drone host HOST's link down for SECONDS from step STEP (with --hosts; repeatable)")
    p.add_argument("--link-loss", action="append", default=[], metavar="HOST:STEP:SECONDS:PCT",
                   help="radio fault: drop PCT %% of drone host HOST's packets at random for SECONDS from step STEP")
    p.add_argument("--pads", type=int, default=0, metavar="C",
                   help="share C charging pads through a charger_node (docs/guide/pads.md; default 0: instant charging)")
    p.add_argument("--charge-rate", type=float, metavar="R", help="with --pads: %% per step on a pad (default: the "
                   "config's pads.charge_rate)")
    p.add_argument("--wait-mode", choices=("air", "ground"), help="with --pads: queued drones hover (air) or land "
                   "(ground) (default: the config's)")
    p.add_argument("--allocator", choices=("fifo", "priority"), default="fifo",
                   help="with --pads: first come first served, or the highest risk of falling below x_safe first")
    p.add_argument("--pad-timeout", type=float, default=30.0, metavar="S",
                   help="with --pads: seconds a queued drone waits for the charger's answer before it lands (default 30)")
    p.add_argument("--kill-charger-at", type=int, metavar="STEP",
                   help="fault injection (with --pads): SIGKILL the charger_node after STEP")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _faults(args: argparse.Namespace):
    from drone_energy.swarm import Fault

    out = []
    for spec, restart in [(s, False) for s in args.kill_drone] + [(s, True) for s in args.restart_drone]:
        try:
            drone, step = (int(v) for v in spec.split("@"))
        except ValueError:
            raise ConfigError(f"expected I@STEP, got {spec!r}") from None
        out.append(Fault(drone, step, restart=restart))
    if args.kill_recorder_at is not None:
        out.append(Fault(0, args.kill_recorder_at, target="recorder"))
    if args.kill_charger_at is not None:
        out.append(Fault(0, args.kill_charger_at, target="charger"))
    return out


def _link_faults(args: argparse.Namespace):
    from drone_energy.swarm.options import LinkFault

    out = []
    for spec, loss in [(s, False) for s in args.link_down] + [(s, True) for s in args.link_loss]:
        parts = spec.split(":")
        try:
            if len(parts) != (4 if loss else 3):
                raise ValueError
            host, step, seconds = int(parts[0]), int(parts[1]), float(parts[2])
            pct = float(parts[3]) if loss else 0.0
        except ValueError:
            raise ConfigError(f"expected {'HOST:STEP:SECONDS:PCT' if loss else 'HOST:STEP:SECONDS'}, "
                              f"got {spec!r}") from None
        if loss and not 0 < pct < 100:
            raise ConfigError(f"--link-loss {spec}: PCT must be in (0, 100)")
        out.append(LinkFault(host, step, seconds, pct / 100))
    return out


def run(args: argparse.Namespace) -> int:
    from drone_energy.supervisor import terminate_raises
    from drone_energy.swarm import SwarmOptions, format_table, run_swarm

    links = _link_faults(args)
    record = None
    if not args.no_record:
        record = args.record_dir or f"bags/swarm_{args.drones}_{datetime.now(UTC):%Y%m%d-%H%M%S}"
    opts = SwarmOptions(
        drones=args.drones, policy=args.policy, seed=args.seed, steps=args.steps, mode=args.mode, rate=args.rate,
        group=args.group, discovery=args.discovery, record_dir=record, config=args.config, timeout=args.timeout,
        step_timeout=args.step_timeout if args.step_timeout is not None else (2.0 if links else 60.0),
        silent_timeout=args.silent_timeout if args.silent_timeout is not None else (1.0 if links else 0.0),
        hosts=args.hosts, link_faults=links, run_dir=args.run_dir, baseline=(args.baseline or [None])[0],
        other_baselines=args.baseline[1:], faults=_faults(args), pads=args.pads, charge_rate=args.charge_rate,
        wait_mode=args.wait_mode, allocator=args.allocator, pad_timeout=args.pad_timeout,
        progress=None if args.json else (lambda msg: print(f"swarm: {msg}", file=sys.stderr, flush=True)),
    )
    with terminate_raises():
        s = run_swarm(opts)
    print(json.dumps(s.to_dict()) if args.json else format_table(s))
    if s.interrupted:
        return 130
    return 0 if s.ok else 1
