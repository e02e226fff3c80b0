"""Simulated hosts for one swarm run: Linux network namespaces joined by veth pairs to a bridge. No ROS.

    air (namespace)            host 0 (ground)   host 1 (drones)  ...  host H-1
    br0 ─┬─ h0  ══ veth ══  eth0 10.213.X.1
         ├─ h1  ══ veth ══                    eth0 10.213.X.2
         └─ ...

Every name lives inside namespaces the run creates, so nothing is added to the machine's own
network namespace and nothing can leave the machine: the bridge and the host-side veth ends are
in a private "air" namespace with no route anywhere else. The namespace names carry the runner's
pid and its start time (`de-<pid>-<start>-h<i>`), so two runs never collide and a crashed run's
namespaces are recognised (`remove_stale`: their process is gone) and removed by the next run.

A host's radio link is the host-side end of its veth on the bridge (`set_link`): down takes it off
the bridge, so the drone keeps its address and interface and sends into a dead link, as a drone
out of radio range does; what it sends meanwhile is lost, not delivered later.

Children start on a host with `prefix(host)` (`ip netns exec <ns>`, which execs the program:
the child keeps its pid, so the supervisor's signals and process-group kills reach it as before).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import psutil

#: Every namespace a run creates starts with this (the stale clean-up removes only such names).
NS_PREFIX = "de-"
#: The private test subnet: 10.213.<octet>.0/24 (one octet per run, from its ROS domain).
SUBNET = "10.213"
NETNS_DIR = Path("/run/netns")
_NAME_RE = re.compile(rf"^{NS_PREFIX}(\d+)-(\d+)-(air|h\d+)$")


class HostsError(RuntimeError):
    """A namespace, link or address operation failed (the message says which command)."""


def _run(program: str, *args: str, check: bool = True) -> str:
    """An iproute2 command (`ip`, `tc`): its output; a failure raises HostsError naming the command."""
    try:
        out = subprocess.run([program, *args], capture_output=True, text=True, timeout=10)
    except FileNotFoundError:
        raise HostsError(f"the `{program}` command (iproute2) is not installed") from None
    if check and out.returncode != 0:
        raise HostsError(f"{program} {' '.join(args)}: {out.stderr.strip() or f'exit code {out.returncode}'}")
    return out.stdout


def _ip(*args: str, check: bool = True) -> str:
    return _run("ip", *args, check=check)


def _tc(*args: str, check: bool = True) -> None:
    _run("tc", *args, check=check)


def loss_program(loss: float) -> str:
    """Classic BPF (tc `bytecode` form) that matches a share `loss` of packets at random (the kernel's
    prandom, SKF_AD_RANDOM): load a random word, match if it exceeds (1 - loss) * 2^32 - 1."""
    if not 0 < loss < 1:
        raise ValueError(f"loss must be in (0, 1), got {loss}")
    threshold = int(round((1 - loss) * 2**32)) - 1
    random_word = 2**32 - 0x1000 + 56  # SKF_AD_OFF + SKF_AD_RANDOM as an unsigned k
    return f"4,32 0 0 {random_word},37 0 1 {threshold},6 0 0 {2**32 - 1},6 0 0 0"


def unavailable() -> str | None:
    """Why simulated hosts cannot be made here (None: they can): root and iproute2 are needed."""
    if os.geteuid() != 0:
        return "simulated hosts need root (network namespaces)"
    if shutil.which("ip") is None:
        return "simulated hosts need the `ip` command (iproute2)"
    name = f"{NS_PREFIX}{os.getpid()}-0-probe"
    try:
        _ip("netns", "add", name)
    except HostsError as exc:
        return f"cannot create a network namespace: {exc}"
    _ip("netns", "del", name, check=False)
    return None


def _start_time(pid: int) -> int | None:
    try:
        return int(psutil.Process(pid).create_time())
    except (psutil.NoSuchProcess, psutil.AccessDenied):
        return None


def run_namespaces() -> list[str]:
    """Every namespace a run of this program made (alive or not)."""
    with contextlib.suppress(OSError):
        return sorted(n for n in os.listdir(NETNS_DIR) if _NAME_RE.match(n))
    return []


def remove_stale() -> list[str]:
    """Remove the namespaces of runs whose process is gone (a SIGKILLed or crashed runner); returns their names."""
    removed = []
    for name in run_namespaces():
        m = _NAME_RE.match(name)
        assert m is not None
        pid, started = int(m.group(1)), int(m.group(2))
        if _start_time(pid) != started:
            _ip("netns", "del", name, check=False)
            removed.append(name)
    return removed


@dataclass(frozen=True)
class Host:
    index: int
    netns: str
    address: str  # its IPv4 address on the run's subnet
    link: str  # the host-side veth end in the air namespace: its radio link


class Topology:
    """H simulated hosts on one bridge; `create()` makes them, `remove()` (always) deletes them again.

    Use as a context manager. Host 0 is the ground station; hosts 1..H-1 carry the drones.
    """

    def __init__(self, hosts: int, octet: int = 0, pid: int | None = None) -> None:
        if hosts < 2:
            raise ValueError(f"a topology needs at least 2 hosts (ground and one drone host), got {hosts}")
        if not 0 <= octet <= 255:
            raise ValueError(f"subnet octet must be in 0..255, got {octet}")
        pid = os.getpid() if pid is None else pid
        started = _start_time(pid)
        if started is None:
            raise ValueError(f"process {pid} does not exist")
        self.tag = f"{NS_PREFIX}{pid}-{started}"
        self.air = f"{self.tag}-air"
        self.subnet = f"{SUBNET}.{octet}.0/24"
        self.hosts = [Host(i, f"{self.tag}-h{i}", f"{SUBNET}.{octet}.{i + 1}", f"h{i}") for i in range(hosts)]
        self.created: list[str] = []

    @property
    def ground(self) -> Host:
        return self.hosts[0]

    def create(self) -> Topology:
        """Make the namespaces, the bridge and the links; on any failure, remove what was made and raise."""
        try:
            self._add(self.air)
            _ip("-n", self.air, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.air, "link", "set", "br0", "up")
            _ip("-n", self.air, "link", "set", "lo", "up")
            for h in self.hosts:
                self._add(h.netns)
                _ip("-n", h.netns, "link", "set", "lo", "up")  # DDS and tools use loopback inside a host too
                # Made in the air namespace, one end moved into the host: no name ever appears outside.
                _ip("-n", self.air, "link", "add", h.link, "type", "veth", "peer", "name", "eth0", "netns", h.netns)
                _ip("-n", self.air, "link", "set", h.link, "master", "br0")
                _ip("-n", self.air, "link", "set", h.link, "up")
                _ip("-n", h.netns, "addr", "add", f"{h.address}/24", "dev", "eth0")
                _ip("-n", h.netns, "link", "set", "eth0", "up")
                # Multicast (DDS' default discovery) stays on the run's subnet: the route points at eth0.
                _ip("-n", h.netns, "route", "add", "224.0.0.0/4", "dev", "eth0")
        except BaseException:
            self.remove()
            raise
        return self

    def _add(self, name: str) -> None:
        _ip("netns", "add", name)
        self.created.append(name)

    def remove(self) -> list[str]:
        """Delete every namespace this topology made (their veths and bridge go with them); returns the names."""
        gone = []
        for name in reversed(self.created):
            _ip("netns", "del", name, check=False)
            gone.append(name)
        self.created = []
        return gone

    def __enter__(self) -> Topology:
        return self.create()

    def __exit__(self, *exc: object) -> None:
        self.remove()

    def prefix(self, host: int) -> list[str]:
        """The command prefix that runs a program on `host`."""
        return ["ip", "netns", "exec", self.hosts[host].netns]

    def set_link(self, host: int, up: bool) -> None:
        """Bring host `host`'s radio link up or down.

        Down takes the host's port off the bridge: the host's own interface stays up with its carrier, so
        what it sends is dropped at once, as out of radio range. (Setting a veth end down instead makes its
        peer queue the packets and deliver them when the link returns, which a lost radio link does not.)
        """
        link = self.hosts[host].link
        _ip("-n", self.air, "link", "set", link, *(("master", "br0") if up else ("nomaster",)))

    def set_loss(self, host: int, loss: float) -> None:
        """Drop a share `loss` of the packets host `host` sends and receives, at random (0: none).

        The kernel here has no sch_netem, no gact action and no nft/iptables tools, so: an HTB root qdisc
        on both ends of the host's veth, a classic-BPF filter (`loss_program`) that sends the chosen
        packets to a class whose queue is a pfifo of limit 0, which drops everything it is given; the
        rest goes to the default class. The kernel's random numbers are not seeded: which packets go is
        not reproducible, so the offline check reads what each drone missed from its own report.
        """
        h = self.hosts[host]
        for ns, dev in ((h.netns, "eth0"), (self.air, h.link)):
            _tc("-n", ns, "qdisc", "del", "dev", dev, "root", check=False)
            if loss == 0:
                continue
            _tc("-n", ns, "qdisc", "add", "dev", dev, "root", "handle", "1:", "htb", "default", "10")
            for cls in ("1:10", "1:20"):
                _tc("-n", ns, "class", "add", "dev", dev, "parent", "1:", "classid", cls, "htb", "rate", "10gbit",
                    "quantum", "60000")
            _tc("-n", ns, "qdisc", "add", "dev", dev, "parent", "1:20", "handle", "20:", "pfifo", "limit", "0")
            _tc("-n", ns, "filter", "add", "dev", dev, "parent", "1:", "bpf", "bytecode", loss_program(loss),
                "classid", "1:20")

    def link_is_up(self, host: int) -> bool:
        info = json.loads(_ip("-n", self.air, "-j", "link", "show", "dev", self.hosts[host].link))
        return info[0].get("master") == "br0" and "UP" in info[0].get("flags", [])

    def counters(self, host: int) -> dict[str, int]:
        """Bytes and packets host `host` sent and received on its link (rx/tx as the host sees them)."""
        info = json.loads(_ip("-n", self.hosts[host].netns, "-j", "-s", "link", "show", "dev", "eth0"))
        stats = info[0]["stats64"]
        return {"rx_bytes": stats["rx"]["bytes"], "tx_bytes": stats["tx"]["bytes"],
                "rx_packets": stats["rx"]["packets"], "tx_packets": stats["tx"]["packets"]}
