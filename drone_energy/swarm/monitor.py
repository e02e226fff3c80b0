"""The swarm runner's rclpy participant, as a child process with the run's own environment.

    python -m drone_energy.swarm.monitor --drones N --fd FD --want JSON [--announce]

It subscribes to every drone's `belief` and `true_level` (and drone 0's `battery_state`, for the
time of the first reading), waits until its own `belief` readers have matched every drone's
publisher (matched counts, O(drones)), watches the ROS graph for the endpoints `--want` names (the
recorder's, when there is one: none without), and (`--announce`) before the sim starts announces
the sim's topics (publishing nothing), so the recorder is subscribed to them before step 0.

Being a child, it takes ROS_DOMAIN_ID, the discovery range and the discovery server from the
environment the runner gives it, like every other child: the runner never changes its own
`os.environ`. What it sees goes back over the socket `--fd` (a socketpair end), one JSON
array a line, in arrival order:

    ["belief", drone, {field: value}]      every belief message (parsed, msg_adapters.runtime)
    ["truth", drone, {field: value}]       every true_level message
    ["first_reading", monotonic_s]         arrival of the first battery_state (CLOCK_MONOTONIC is system-wide)
    ["missing", count, [endpoint, ...]]    how many endpoints the graph still lacks and the first 20, whenever
                                           the count changes
    ["bad", text]                          a message that did not parse

The runner writes `drop_announcers` and `start` lines to the socket (`start`: publish the go on
START_TOPIC that the sim waits for before step 0); at end of file the monitor exits.
The parent side is `swarm.monitor_link.MonitorLink`.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import socket
import sys
import threading
import time
from functools import partial
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Empty, Float64MultiArray

from drone_energy.swarm.options import PREFIX, START_TOPIC
from msg_adapters.qos import BELIEF_QOS, SIM_BATTERY_QOS, START_QOS, TRUTH_QOS
from msg_adapters.runtime import parse_belief, parse_true_level

#: How often the graph is checked while the runner waits for it (s).
GRAPH_PERIOD = 0.1
#: Most seconds a line waits in the buffer before it goes to the runner.
FLUSH_PERIOD = 0.01


class MonitorNode(Node):
    def __init__(self, n: int, announce: bool, want: dict[str, tuple[int, int]], send) -> None:
        super().__init__("swarm_runner")
        self.n = n
        self.want = want
        self.send = send
        self.first_reading_sent = False
        self.drop_requested = threading.Event()
        self.start_requested = threading.Event()  # publish the go, from the spin loop (start_mission)
        self.start_pub = self.create_publisher(Empty, START_TOPIC, START_QOS)
        self.started = False
        self.last_missing: int | None = None
        # (drone, topic) pairs not seen yet; "" is our own belief reader's match. Only these are
        # checked again: polling every drone x topic every GRAPH_PERIOD was most of this process's
        # CPU at 500 drones (docs/guide/swarm.md "Scaling").
        # An absolute topic (the charger's /pads/*) is the swarm's: one entry, drone -1.
        self.pending: list[tuple[int, str]] = [(-1, t) for t in want if t.startswith("/")] + [
            (i, t) for i in range(n) for t in (*(t for t in want if not t.startswith("/")), "")]
        # transient local: a belief published before its writer matched us still arrives (msg_adapters/qos.py)
        deep = QoSProfile(depth=1000, durability=BELIEF_QOS.durability)
        self.announcers = []
        self.belief_subs = []
        for i in range(n):
            ns = f"{PREFIX}{i}"
            self.belief_subs.append(
                self.create_subscription(Float64MultiArray, f"{ns}/belief", partial(self._on_belief, i), deep))
            # transient local: the sim's first true_level reaches us even if we match its writer late
            self.create_subscription(Float64MultiArray, f"{ns}/true_level", partial(self._on_truth, i),
                                     QoSProfile(depth=1000, durability=TRUTH_QOS.durability))
            if i == 0:
                # Only the first reading's arrival matters here: one drone's, raw (no BatteryState is built).
                self.create_subscription(BatteryState, f"{ns}/battery_state", partial(self._on_battery, i),
                                         qos_profile_sensor_data, raw=True)
            if announce:
                # the sim's own QoS, so the recorder subscribes exactly as it would to the sim
                self.announcers.append(self.create_publisher(BatteryState, f"{ns}/battery_state", SIM_BATTERY_QOS))
                self.announcers.append(self.create_publisher(Float64MultiArray, f"{ns}/true_level", TRUTH_QOS))
        self.graph_timer = self.create_timer(GRAPH_PERIOD, self._check_graph)

    def _on_belief(self, i: int, msg: Float64MultiArray) -> None:
        try:
            self.send(["belief", i, parse_belief(msg)])
        except ValueError as exc:
            self.send(["bad", f"drone {i} belief: {exc}"])

    def _on_truth(self, i: int, msg: Float64MultiArray) -> None:
        try:
            self.send(["truth", i, parse_true_level(msg)])
        except ValueError as exc:
            self.send(["bad", f"drone {i} true_level: {exc}"])

    def _on_battery(self, i: int, msg: bytes) -> None:
        if not self.first_reading_sent:
            self.first_reading_sent = True
            self.send(["first_reading", time.monotonic()])

    def _present(self, i: int, topic: str) -> bool:
        if not topic:
            # The graph lists a publisher before our reader has matched it; a belief sent in between is lost to us.
            return self.belief_subs[i].get_publisher_count() >= 1
        pubs, subs = self.want[topic]
        name = topic if topic.startswith("/") else f"{PREFIX}{i}/{topic}"
        return self.count_publishers(name) >= pubs and self.count_subscribers(name) >= subs

    def missing_endpoints(self) -> list[str]:
        """Drones' topics that lack publishers or subscribers (want[topic] = (min publishers, min subscribers); an
        absolute topic (leading /) is counted once, for the whole swarm), or whose belief our reader has not
        matched. An endpoint once there stays there while the graph is awaited."""
        self.pending = [(i, t) for i, t in self.pending if not self._present(i, t)]
        return [t if t.startswith("/") else f"{PREFIX}{i}/{t}" if t else f"{PREFIX}{i}/belief (not matched by the monitor)"
                for i, t in self.pending]

    def _check_graph(self) -> None:
        if self.drop_requested.is_set():  # the graph is complete: stop checking, stop announcing
            self.destroy_timer(self.graph_timer)
            for pub in self.announcers:
                self.destroy_publisher(pub)
            self.announcers = []
            return
        missing = self.missing_endpoints()
        if len(missing) != self.last_missing:
            self.last_missing = len(missing)
            self.send(["missing", len(missing), missing[:20]])


def _read_commands(sock: socket.socket, node: MonitorNode, done: threading.Event) -> None:
    with contextlib.suppress(OSError), sock.makefile("r") as commands:
        for line in commands:
            if line.strip() == "drop_announcers":
                node.drop_requested.set()
            elif line.strip() == "start":
                node.start_requested.set()
    done.set()  # end of file: the runner is finished with us


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm_monitor", description=__doc__.split("\n\n")[0])
    ap.add_argument("--drones", type=int, required=True)
    ap.add_argument("--fd", type=int, required=True, help="socket to the runner (a socketpair end)")
    ap.add_argument("--want", required=True, help='JSON {topic: [min publishers, min subscribers]}')
    ap.add_argument("--announce", action="store_true")
    args = ap.parse_args(argv)
    sock = socket.socket(fileno=args.fd)
    out = sock.makefile("w")
    lock = threading.Lock()

    flushed = [time.monotonic()]

    def send(item: list[Any]) -> None:
        with lock:
            out.write(json.dumps(item) + "\n")

    def flush() -> None:
        # Lines go out at most FLUSH_PERIOD after they are written: one write per message (1,500 a step at
        # 500 drones) was a tenth of this process's CPU.
        if time.monotonic() - flushed[0] >= FLUSH_PERIOD:
            with lock:
                out.flush()
            flushed[0] = time.monotonic()

    want = {k: (int(v[0]), int(v[1])) for k, v in json.loads(args.want).items()}
    rclpy.init()
    node = MonitorNode(args.drones, args.announce, want, send)
    executor = EventsExecutor()  # 3 subscriptions per drone: no per-wake-up wait-set rebuild (recipe.run_node)
    executor.add_node(node)
    done = threading.Event()
    threading.Thread(target=_read_commands, args=(sock, node, done), daemon=True).start()
    try:
        while not done.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=FLUSH_PERIOD)
            flush()
            if node.start_requested.is_set() and not node.started:
                node.started = True
                node.start_pub.publish(Empty())
    except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        with contextlib.suppress(OSError):
            out.close()
            sock.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
