"""One swarm over simulated hosts (`swarm --hosts H`): where each child runs, the ROS settings that cross
hosts, and the radio faults. The runner's glue around swarm/hosts.py; no ROS.

* Placement: the sim, the monitor, the recorder and the Fast DDS discovery server run on host 0 (the
  ground station); belief process g (drones first..first+count-1) runs on drone host 1 + g % (H-1).
  A restarted drone runs on its old host.
* Environment: every child finds the others through the discovery server at the ground host's address
  (ROS_DISCOVERY_SERVER), with discovery range SUBNET (LOCALHOST would whitelist loopback only), and
  a Fast DDS profile with UDPv4 as the only transport: its shared-memory transport works across
  network namespaces (one /dev/shm), and traffic that skips the veth would make a link fault
  invisible. The profile also asks for 4 MiB socket buffers (a swarm's lockstep burst overflows
  the default ones).
* Link faults (`LinkFault`): when the monitor sees the first decision for the fault's step, the host's
  link goes down (`Topology.set_link`), or starts dropping packets at random (`loss`); `poll()` restores
  it after `seconds`. The sim waits `step_timeout` for the silent drones each step and charges them
  nothing; the drones take the steps they heard nothing of predict-only when the next reading comes;
  swarm/verify.py replays exactly that.
"""

from __future__ import annotations

import re
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from drone_energy.errors import ConfigError
from drone_energy.swarm import hosts
from drone_energy.swarm.options import LinkFault, SwarmOptions, groups
from drone_energy.swarm.transport import profile_xml

#: The names the runner gives belief processes (swarm/children.py): the first number is a drone on them.
_BELIEF_NAME = re.compile(r"^belief(?:_group)?_(\d+)")

#: Socket buffers Fast DDS asks for on every UDP socket: the kernel's rmem_max / wmem_max here (the
#: default, 208 KiB, overflows in a lockstep burst: 500 drones on 5 hosts took 178 s of mission, not 17).
UDP_BUFFER_BYTES = 4 * 2**20

#: UDPv4 as the only transport (no shared memory across the namespaces), with those buffers.
UDP_PROFILE = profile_xml("drone_energy_hosts", [f"""
        <type>UDPv4</type>
        <sendBufferSize>{UDP_BUFFER_BYTES}</sendBufferSize>
        <receiveBufferSize>{UDP_BUFFER_BYTES}</receiveBufferSize>"""], f"""
        <sendSocketBufferSize>{UDP_BUFFER_BYTES}</sendSocketBufferSize>
        <listenSocketBufferSize>{UDP_BUFFER_BYTES}</listenSocketBufferSize>""")


@dataclass
class LinkEvent:
    host: int
    step: int  # the step whose first decision triggered it
    seconds: float
    loss: float
    down_at: float  # seconds into the run (monotonic, from the topology's creation), once `ip`/`tc` had cut it
    up_at: float | None = None
    #: when the command that cut (restored) the link began: the change took effect in between
    down_from: float | None = None
    up_from: float | None = None


@dataclass
class HostsReport:
    """The multi-host part of a run's summary."""

    hosts: int
    subnet: str
    ground_address: str
    drone_host: list[int]  # host of each drone
    transports: str
    link_events: list[LinkEvent] = field(default_factory=list)
    link_bytes: list[dict[str, int]] = field(default_factory=list)  # per host: its veth's counters at the end
    namespaces_removed: list[str] = field(default_factory=list)
    stale_removed: list[str] = field(default_factory=list)


def require_hosts(opts: SwarmOptions) -> None:
    """A one-line ConfigError when this machine cannot make simulated hosts (not root, no iproute2)."""
    reason = hosts.unavailable()
    if reason:
        raise ConfigError(f"--hosts {opts.hosts}: {reason}")


def drone_hosts(opts: SwarmOptions) -> list[int]:
    """The host of every drone: belief process g on drone host 1 + g % (H-1)."""
    out = []
    for g, (_, count) in enumerate(groups(opts.drones, opts.group)):
        out += [1 + g % (opts.hosts - 1)] * count
    return out


class MultiHost:
    """The topology of one run; `create()` in the runner's try, `close()` in its finally (always)."""

    def __init__(self, opts: SwarmOptions, octet: int, say: Callable[[str], None], run_dir: Path) -> None:
        self.say = say
        self.profile = run_dir / "fastdds_hosts_transport.xml"
        #: ROS / Fast DDS settings of every child (besides the discovery server address): discovery range
        #: SUBNET (LOCALHOST whitelists loopback), the UDP-only transport profile.
        self.env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTRTPS_DEFAULT_PROFILES_FILE": str(self.profile)}
        self.topology = hosts.Topology(opts.hosts, octet=octet % 256)
        self.drone_host = drone_hosts(opts)
        self.report = HostsReport(opts.hosts, self.topology.subnet, self.topology.ground.address, self.drone_host,
                                  f"UDPv4 only, socket buffers {UDP_BUFFER_BYTES // 2**20} MiB")
        self.pending = sorted(opts.link_faults, key=lambda f: f.step)
        self.active: list[tuple[LinkFault, LinkEvent]] = []
        self.lock = threading.Lock()
        self.t0 = time.monotonic()

    def create(self) -> None:
        self.report.stale_removed = hosts.remove_stale()
        if self.report.stale_removed:
            self.say(f"removed {len(self.report.stale_removed)} namespaces left by crashed runs")
        self.topology.create()
        self.profile.write_text(UDP_PROFILE)
        self.t0 = time.monotonic()
        self.say(f"{self.topology.hosts.__len__()} hosts on {self.topology.subnet}: ground "
                 f"{self.topology.ground.address}, drones on hosts 1..{len(self.topology.hosts) - 1}")

    @property
    def ground_address(self) -> str:
        return self.topology.ground.address

    def place(self, name: str) -> list[str]:
        """Supervisor placement: the command prefix of the child `name`."""
        m = _BELIEF_NAME.match(name)
        return self.topology.prefix(self.drone_host[int(m.group(1))] if m else 0)

    # ------------------------------------------------------------ faults

    def on_decision(self, drone: int, step: int) -> None:
        """From the monitor's reader thread: the faults due at this step start now."""
        with self.lock:
            while self.pending and step >= self.pending[0].step:
                f = self.pending.pop(0)
                began = time.monotonic() - self.t0
                self._set(f, down=True)
                event = LinkEvent(f.host, step, f.seconds, f.loss, time.monotonic() - self.t0, down_from=began)
                self.report.link_events.append(event)
                self.active.append((f, event))
                what = f"drops {f.loss:.0%} of its packets" if f.loss else "down"
                self.say(f"fault: host {f.host}'s link {what} for {f.seconds:g} s (at step {step})")

    def poll(self) -> None:
        """From the runner's loop: restore the links whose time is up."""
        with self.lock:
            now = time.monotonic() - self.t0
            for f, event in list(self.active):
                if now >= event.down_at + f.seconds:
                    event.up_from = now
                    self._set(f, down=False)
                    event.up_at = time.monotonic() - self.t0
                    self.active.remove((f, event))
                    self.say(f"host {f.host}'s link restored after {now - event.down_at:.1f} s")

    def finish(self) -> list[str]:
        """At the mission's end: the faults still active or never started, as errors (their drones' last
        decisions, or the fault itself, are missing); the links are restored."""
        with self.lock:
            out = [f"host {f.host}'s link was still {'lossy' if f.loss else 'down'} when the mission ended: its "
                   "drones never took the steps they missed (a longer --steps, or an earlier or shorter fault)"
                   for f, _ in self.active]
            out += [f"link fault {f} never started: the mission ended before step {f.step}" for f in self.pending]
            for f, event in self.active:
                event.up_from = time.monotonic() - self.t0
                self._set(f, down=False)
                event.up_at = time.monotonic() - self.t0
            self.active, self.pending = [], []
        return out

    def _set(self, f: LinkFault, down: bool) -> None:
        if f.loss:
            self.topology.set_loss(f.host, f.loss if down else 0.0)
        else:
            self.topology.set_link(f.host, up=not down)

    def close(self) -> HostsReport:
        """Counters, then remove every namespace (idempotent; errors while removing are reported, not raised)."""
        for h in range(len(self.topology.hosts)):
            try:
                self.report.link_bytes.append(self.topology.counters(h))
            except (hosts.HostsError, KeyError, ValueError, subprocess.SubprocessError):
                self.report.link_bytes.append({})
        self.report.namespaces_removed = self.topology.remove()
        return self.report
