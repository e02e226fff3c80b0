"""`drone-energy replay BAG`: re-run the onboard controller on a recorded mission and diff the decisions."""

from __future__ import annotations

import argparse
import json
import time

from drone_energy.commands import recordings
from drone_energy.commands.common import add_config_option, load
from drone_energy.errors import ConfigError
from drone_energy.policies import policy_from_spec


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("replay", help="replay a recorded bag: diff decisions offline, or --publish it onto ROS topics")
    p.add_argument("recordings", nargs="+", metavar="RECORDING",
                   help="bag directory (or .mcap/.db3 file); without belief topics also a dataflash .bin or ULog .ulg")
    add_config_option(p)
    p.add_argument("--policy", default="dp", metavar="P",
                   help="the belief_nodes' policy spec: dp, a table file, static:LOW,HIGH, ... (default dp)")
    p.add_argument("--silence-steps", type=int, default=5, help="the belief_nodes' silence_steps (default 5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--publish", action="store_true", help="publish the recorded messages onto ROS topics instead")
    p.add_argument("--rate", type=float, default=1.0, help="--publish: speed factor on the recorded timing")
    p.add_argument("--topics", nargs="*", metavar="T", help="--publish: only these topics")
    p.add_argument("--wait-subscribers", type=float, default=0.0, metavar="S",
                   help="--publish: wait up to S s until every topic has a subscriber")
    recordings.add_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.publish:
        from drone_energy.nodes.bag_player import play

        if not args.rate > 0:
            raise ConfigError(f"--rate must be > 0 (got {args.rate})")
        total = 0
        for path in args.recordings:
            n, seconds = play(path, args.rate, args.topics, args.wait_subscribers, progress=not args.json)
            total += n
            print(f"{path}: published {n} messages in {seconds:.2f} s (rate x{args.rate:g})")
        return 0
    from drone_energy import mission, replay
    from drone_energy.pads.params import load_pads
    from msg_adapters.logs.rosbag import decoded_percents

    if args.silence_steps < 1:
        raise ConfigError(f"--silence-steps must be >= 1 (got {args.silence_steps})")
    params, options = load(args)
    policy = policy_from_spec(args.policy, params, options)
    start = time.perf_counter()
    rec = recordings.load(args)
    if rec.flights:
        return run_what_if(args, rec, params, policy, start)
    logs = mission.load(args.recordings)
    ocv = recordings.read_options(args).ocv
    results = replay.replay(logs, params, policy, args.silence_steps, lambda log: decoded_percents(log, ocv),
                            load_pads(args.config))  # a pad client's mission: the config's pads: section
    seconds = time.perf_counter() - start
    steps = sum(r.steps for r in results)
    bad = sum(r.mismatches for r in results)
    gaps = sum(r.gaps for r in results)
    unparsed = sum(len(log.bad) for log in logs.values())
    boundary = sum(r.boundary_steps for r in results)
    worst = max(results, key=lambda r: r.max_difference, default=None)
    out = {
        "bags": args.recordings, "policy": policy.name, "drones": len(logs), "missions": len(results), "steps": steps,
        "mismatches": bad, "gaps": gaps, "unparsed_messages": unparsed, "seconds": seconds,
        "tolerance": {"rtol": replay.RTOL, "atol": replay.ATOL}, "boundary_steps": boundary,
        "max_difference": worst.max_difference if worst else 0.0,
        "max_relative_difference": max((r.max_relative_difference for r in results), default=0.0),
        "max_difference_at": f"{worst.namespace} mission {worst.index} {worst.max_difference_at}" if worst else "",
        "per_mission": [r.summary() for r in results],
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"{'drone':<12} {'mission':>7} {'steps':>6} {'decision':>9} {'command':>8} {'reading':>8} {'gaps':>5} "
              f"{'disc. cost':>11}")
        for r in results:
            cost = "-" if r.cost is None else f"{r.cost:.4f}"
            cmd = r.command_mismatches if r.commands_recorded else "-"
            rd = r.reading_mismatches if r.readings_checked else "-"
            print(f"{r.namespace:<12} {r.index:>7} {r.steps:>6} {r.decision_mismatches:>9} {cmd!s:>8} {rd!s:>8} "
                  f"{r.gaps:>5} {cost:>11}")
            for e in r.examples:
                print(f"    {e}")
        print(f"replayed {len(results)} missions of {len(logs)} drones, {steps} steps in {seconds:.2f} s "
              f"({steps / max(seconds, 1e-9):.0f} steps/s): {bad} mismatches, {gaps} steps missing from the recording")
        print(f"largest difference of a recomputed float {out['max_difference']:.3g} "
              f"(relative {out['max_relative_difference']:.3g}; {out['max_difference_at'] or '-'}), tolerance "
              f"{replay.ATOL:g} + {replay.RTOL:g} * |x|; {boundary} decisions on a threshold within tolerance")
    if not results:
        print("no belief messages in the bag: nothing to replay")
        return 1
    return 1 if bad or gaps else 0


def run_what_if(args: argparse.Namespace, rec, params, policy, start: float) -> int:
    """Missions from readings: our controller beside what was recorded (replay.what_if)."""
    from drone_energy.logs.charges import redetect
    from drone_energy.replay import what_if

    results = [what_if(redetect(f, params), params, policy, args.silence_steps) for f in rec.flights]
    seconds = time.perf_counter() - start
    if args.json:
        print(json.dumps({"recordings": args.recordings, "policy": policy.name, "missions": len(results),
                          "what_if": [r.summary() for r in results], "seconds": seconds}))
        return 0
    print(f"no belief topics: what {policy.name} would have done on the recorded readings, beside what was recorded "
          f"(levels smoothed under the model; costs discounted, model {args.config or 'defaults'})")
    print(f"{'vehicle':<14} {'#':>2} {'steps':>5} | {'recorded: charges':>17} {'% added':>8} {'critical':>8} "
          f"{'failed':>6} {'cost':>9} | {'ours: charges':>13} {'% added':>8} {'critical':>8} {'failed':>6} {'cost':>9}")
    for r in results:
        a, b = r.recorded, r.ours
        print(f"{r.name:<14} {r.index:>2} {r.steps:>5} | {len(a.charges):>17} {sum(x for _, x in a.charges):>8.1f} "
              f"{a.critical:>8} {a.failures:>6} {a.cost:>9.2f} | {len(b.charges):>13} {sum(x for _, x in b.charges):>8.1f} "
              f"{b.critical:>8} {b.failures:>6} {b.cost:>9.2f}")
    tot = [sum(getattr(r, w).cost for r in results) for w in ("recorded", "ours")]
    print(f"{len(results)} missions in {seconds:.2f} s: discounted cost recorded {tot[0]:.2f}, ours {tot[1]:.2f} "
          f"({(tot[1] / tot[0] - 1) * 100 if tot[0] else 0.0:+.1f} %)")
    return 0
