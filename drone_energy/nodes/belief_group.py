"""belief_group: several drones' belief_nodes in one process, on one shared executor.

    python -m drone_energy.nodes.belief_group --first 10 --count 10 --ros-args -p policy:=table.json ...

hosts BeliefNode instances in namespaces /drone_10 .. /drone_19 (`--prefix`
changes /drone_); the `--ros-args` parameters apply to every one of them. In
one process the nodes share one DDS participant, so a 100-drone swarm grouped
10 per process needs 10 participants instead of 100 (Fast DDS localhost
discovery finds only about 32), and the memory of one Python + rclpy process
is paid once.

`--restore STEP,MEAN,VAR,CHARGE` (with `--count 1`) starts the node from a
known belief instead of step 0: the belief after step STEP-1, i.e. the last
`belief` message its predecessor published (step, mean, variance, charge), via
`onboard.DroneController.restore`. The node then maps reading stamps to steps
with the mission's start stamp (`-p mission_start:=...`), which the restarted
node must be given.

`--lean` leaves out what each hosted node would otherwise add besides its
drone's own topics and reset_mission service: the parameter services (6 per
node: `ros2 param` cannot reach a lean node), the type-description service
and /rosout (its log lines still go to stderr). That is 15 of a node's 22 DDS
endpoints, which every participant of the swarm must discover; the swarm
runner uses it for groups (docs/guide/swarm.md "Scaling"). A drone's real
belief_node keeps all of them.

The nodes spin on rclpy's events executor (`recipe.run_node(events=True)`):
the default executor's per-wake-up wait-set rebuild costs O(nodes).

`--crash-after STEP` is fault injection for the swarm runner's tests: the
process SIGKILLs itself right after publishing its decision for STEP, so a
test knows exactly which decisions left the node before it died.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from rclpy.parameter import Parameter
from rclpy.utilities import remove_ros_args

from drone_energy.errors import DroneEnergyError
from drone_energy.nodes.belief_node import PARAMETERS, BeliefNode
from drone_energy.nodes.recipe import run_node, usage


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="belief_group", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog="Every hosted node takes belief_node's parameters:\n"
                                + usage("belief_node", PARAMETERS).split("\n", 2)[2])
    p.add_argument("--first", type=int, default=0, help="index of the first drone")
    p.add_argument("--count", type=int, default=1, help="number of drones hosted")
    p.add_argument("--prefix", default="/drone_", help="namespace prefix (drone i lives in PREFIXi)")
    p.add_argument("--restore", metavar="STEP,MEAN,VAR,CHARGE",
                   help="resume one drone from its last published belief (see the module doc)")
    p.add_argument("--crash-after", type=int, metavar="STEP", help="fault injection: SIGKILL this process after "
                   "publishing the decision for STEP")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="K",
                   help="ignore readings until the belief topic has K matched subscribers (a restarted node waits for "
                        "the sim and the monitor; the sim re-sends the reading)")
    p.add_argument("--lean", action="store_true", help="no parameter services, type-description service or /rosout "
                   "per hosted node (fewer DDS endpoints; see the module doc)")
    args = p.parse_args(remove_ros_args(argv)[1:])
    if args.count < 1 or args.first < 0:
        p.error("--first must be >= 0 and --count >= 1")
    if args.restore is not None:
        if args.count != 1:
            p.error("--restore hosts exactly one drone (--count 1)")
        try:
            step, mean, var, charge = (float(v) for v in args.restore.split(","))
        except ValueError:
            p.error(f"--restore: expected STEP,MEAN,VAR,CHARGE, got {args.restore!r}")
        args.restore = (int(step), mean, var, charge)
    return args


class CrashingBeliefNode(BeliefNode):
    """A belief node that dies (SIGKILL, no clean-up) once it has published step `crash_after`."""

    crash_after: int = -1

    def publish_decision(self, d) -> None:
        super().publish_decision(d)
        if d.step == self.crash_after:
            os.kill(os.getpid(), signal.SIGKILL)


class WaitingBeliefNode(BeliefNode):
    """Drops readings until its `belief` publisher has `wait_subscribers` matched subscribers."""

    wait_subscribers: int = 0

    def on_battery(self, msg) -> None:
        if self.belief_pub.get_subscription_count() < self.wait_subscribers:
            return  # not heard yet by everyone who checks the decision; the sim sends the reading again
        super().on_battery(msg)


def restore(node: BeliefNode, step: int, mean: float, var: float, charge: float) -> None:
    """Continue from the belief after step-1; the next reading must be for `step`."""
    if node.pad is not None:
        raise DroneEnergyError("--restore: a pad client cannot resume (its pad state is not in the belief message)")
    if node.steps.start_ns is None:
        raise DroneEnergyError("--restore needs the mission's start stamp: -p mission_start:=SECONDS")
    node.controller.restore(step, mean, var, charge)
    node.get_logger().info(f"restored at step {step}: belief mean {mean:.3f}, variance {var:.4f}, last charge {charge:g}")


def node_class(wait_subscribers: int, crash_after: int | None) -> type[BeliefNode]:
    """The hosted nodes' class: BeliefNode with each requested behaviour mixed in (both may be asked at once:
    the MRO chains `on_battery` and `publish_decision` through both subclasses to BeliefNode)."""
    bases: list[type[BeliefNode]] = []
    attrs: dict[str, int] = {}
    if wait_subscribers:
        bases.append(WaitingBeliefNode)
        attrs["wait_subscribers"] = wait_subscribers
    if crash_after is not None:
        bases.append(CrashingBeliefNode)
        attrs["crash_after"] = crash_after
    return type("GroupBeliefNode", tuple(bases), attrs) if bases else BeliefNode


def build(args: argparse.Namespace) -> list[BeliefNode]:
    cls = node_class(args.wait_subscribers, args.crash_after)
    lean = {"start_parameter_services": False, "enable_rosout": False,
            "parameter_overrides": [Parameter("start_type_description_service", value=False)]} if args.lean else {}
    nodes = [cls(namespace=f"{args.prefix}{i}", **lean) for i in range(args.first, args.first + args.count)]
    if args.restore is not None:
        restore(nodes[0], *args.restore)
    return nodes


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    args = parse(argv)  # argparse prints --help itself
    return run_node(lambda: build(args), "belief_group", argv, events=True)


if __name__ == "__main__":
    sys.exit(main())
