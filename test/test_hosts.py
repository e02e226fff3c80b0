"""Simulated hosts (swarm/hosts.py): namespaces made and removed, traffic over the veth, a link fault, stale clean-up.

Needs root and iproute2 (CI and the development machine have both); skipped otherwise, with the reason.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from drone_energy.swarm import hosts
from drone_energy.swarm.hosts import Topology

REASON = hosts.unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

# A UDP receiver that prints every datagram it gets until it has seen `stop`.
RECEIVER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind((sys.argv[1], 50000))
print("ready", flush=True)
while True:
    data = s.recv(100).decode()
    print(data, flush=True)
    if data == "stop":
        break
"""
SENDER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.sendto(sys.argv[2].encode(), (sys.argv[1], 50000))
"""


def _send(topo: Topology, host: int, to: str, text: str) -> None:
    subprocess.run([*topo.prefix(host), sys.executable, "-c", SENDER, to, text], check=True, timeout=10)


def test_hosts_talk_over_their_links_and_a_link_down_stops_it() -> None:
    with Topology(3, octet=250) as topo:
        assert set(hosts.run_namespaces()) >= {topo.air, *(h.netns for h in topo.hosts)}
        target = topo.hosts[2].address
        rx = subprocess.Popen([*topo.prefix(2), sys.executable, "-c", RECEIVER, target], stdout=subprocess.PIPE,
                              text=True)
        try:
            assert rx.stdout.readline().strip() == "ready"
            before = topo.counters(1)["tx_packets"]
            _send(topo, 1, target, "one")
            assert rx.stdout.readline().strip() == "one"
            assert topo.counters(1)["tx_packets"] > before  # it went out of host 1's veth, not over loopback
            topo.set_link(1, up=False)
            assert not topo.link_is_up(1)
            _send(topo, 1, target, "lost")  # into a dead link: never delivered
            _send(topo, 0, target, "ground")  # the other hosts are unaffected
            topo.set_link(1, up=True)
            assert topo.link_is_up(1)
            _send(topo, 1, target, "stop")
            assert [rx.stdout.readline().strip() for _ in range(2)] == ["ground", "stop"]
            assert rx.wait(timeout=10) == 0
        finally:
            rx.kill()
            rx.wait()
        # Nothing was added to the machine's own namespace.
        assert "br0" not in subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    assert not {topo.air, *(h.netns for h in topo.hosts)} & set(hosts.run_namespaces())


COUNTER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind((sys.argv[1], 50001))
s.settimeout(2.0)
print("ready", flush=True)
got = 0
try:
    while True:
        if s.recv(100) == b"end":
            break
        got += 1
except TimeoutError:
    pass
print(got, flush=True)
"""
BURST = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for _ in range(int(sys.argv[2])):
    s.sendto(b"x", (sys.argv[1], 50001))
    time.sleep(0.0005)
for _ in range(50):
    s.sendto(b"end", (sys.argv[1], 50001))
"""


def _received(topo: Topology, n: int) -> int:
    target = topo.hosts[2].address
    rx = subprocess.Popen([*topo.prefix(2), sys.executable, "-c", COUNTER, target], stdout=subprocess.PIPE, text=True)
    try:
        assert rx.stdout.readline().strip() == "ready"
        subprocess.run([*topo.prefix(1), sys.executable, "-c", BURST, target, str(n)], check=True, timeout=30)
        return int(rx.stdout.readline())
    finally:
        rx.kill()
        rx.wait()


def test_packet_loss_drops_about_that_share_and_goes_away_again() -> None:
    with Topology(3, octet=249) as topo:
        assert _received(topo, 400) == 400
        topo.set_loss(1, 0.3)
        got = _received(topo, 2000)
        # Binomial(2000, 0.7): sd about 20; the bounds are 5 sd wide.
        assert 1300 < got < 1500, got
        topo.set_loss(1, 0.0)
        assert _received(topo, 400) == 400


@pytest.mark.flaky_ros(reason="a concurrent suite on this machine may remove these stale namespaces first (not our race)")
def test_a_crashed_runs_namespaces_are_removed_by_the_next_run() -> None:
    victim = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        topo = Topology(2, octet=251, pid=victim.pid).create()
        names = {topo.air, *(h.netns for h in topo.hosts)}
        assert not names & set(hosts.remove_stale())  # its process still runs: not stale
        assert names <= set(hosts.run_namespaces())
    finally:
        victim.kill()
        victim.wait()
    assert names <= set(hosts.remove_stale())
    assert not names & set(hosts.run_namespaces())


def test_a_failed_create_removes_what_it_made() -> None:
    topo = Topology(2, octet=252)
    topo.hosts[1] = hosts.Host(1, topo.hosts[1].netns, "not-an-address", "h1")
    with pytest.raises(hosts.HostsError, match="not-an-address"):
        topo.create()
    assert not {topo.air, *(h.netns for h in topo.hosts)} & set(hosts.run_namespaces())


def test_bad_shapes_are_refused() -> None:
    with pytest.raises(ValueError, match="at least 2 hosts"):
        Topology(1)
    with pytest.raises(ValueError, match="octet"):
        Topology(2, octet=300)
