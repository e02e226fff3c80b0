"""Each charger_node parameter changes what docs/guide/pads.md says, on a real ChargerNode in-process.

The node is built in its own rclpy context and not spun: requests go through its `on_request` callback
(real DiagnosticStatus messages, msg_adapters.pads), and the timeouts are driven on the allocator and the
rounds the node built from its parameters, with explicit times.
"""

from __future__ import annotations

import contextlib

import pytest
import rclpy
from rclpy.parameter import Parameter

from drone_energy.config import load_file
from drone_energy.nodes.charger_node import ChargerNode
from msg_adapters.pads import request_msg

SEC = 1_000_000_000


@contextlib.contextmanager
def charger(**params):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = ChargerNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    sent = []
    node.emit = lambda events: sent.extend(events)  # what would go out on pads/grant, in order
    try:
        yield node, sent
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def kinds(events, kind: str) -> list[str]:
    return [e.drone for e in events if e.kind == kind]


@pytest.mark.parametrize("pads", [1, 3])
def test_pads_is_how_many_pads_are_granted(pads):
    with charger(pads=pads) as (n, sent):
        for i in range(4):
            n.on_request(request_msg("request", f"d{i}", 25.0, 2.0))
        assert len(kinds(sent, "grant")) == pads and len(n.pad_services) == pads
        assert [s.srv_name for s in n.pad_services] == [f"pads/pad_{k}/set_in_service" for k in range(pads)]


@pytest.mark.parametrize(("allocator", "first"), [("priority", "d1"), ("fifo", "d0")])
def test_allocator_orders_the_queue(allocator, first):
    with charger(pads=1, allocator=allocator) as (n, sent):
        n.on_request(request_msg("request", "holder", 25.0, 2.0))
        n.allocator.request("d0", 60.0, 2.0, 1.0)  # first, but far from x_safe
        n.allocator.request("d1", 15.0, 2.0, 2.0)  # later, at risk
        assert n.allocator.queue[0] == first


@pytest.mark.parametrize("lease", [1.0, 5.0])
def test_lease_timeout_reclaims_a_silent_holders_pad(lease):
    with charger(pads=1, lease_timeout=lease) as (n, _):
        a = n.allocator
        a.request("d0", 25.0, 2.0, 0.0)
        assert kinds(a.tick(0.0), "grant") == ["d0"]
        assert not kinds(a.tick(lease - 0.01), "revoke")
        assert kinds(a.tick(lease + 0.01), "revoke") == ["d0"]


@pytest.mark.parametrize("timeout", [1.0, 5.0])
def test_request_timeout_drops_a_silent_queued_drone(timeout):
    with charger(pads=1, request_timeout=timeout, lease_timeout=100.0) as (n, _):
        a = n.allocator
        a.request("holder", 25.0, 2.0, 0.0)
        a.tick(0.0)
        a.request("d1", 25.0, 2.0, 0.0)
        assert not kinds(a.tick(timeout - 0.01), "dropped")
        assert kinds(a.tick(timeout + 0.01), "dropped") == ["d1"]


@pytest.mark.parametrize(("tick", "status"), [(0.1, 1.0), (0.05, 0.3)])
def test_tick_period_and_status_period_are_the_timers_periods(tick, status):
    with charger(tick_period=tick, status_period=status) as (n, _):
        periods = sorted(t.timer_period_ns for t in n.timers)
    assert periods == sorted([int(round(tick * SEC)), int(round(status * SEC))])


def test_config_sets_the_model_of_the_risk(tmp_path):
    cfg = tmp_path / "model.yaml"
    cfg.write_text("model:\n  x_safe: 40.0\n")
    with charger(config=str(cfg)) as (n, _):
        assert n.allocator.params == load_file(cfg)[0] != load_file(None)[0]


@pytest.mark.parametrize("drones", [0, 2])
def test_drones_grants_in_rounds_once_all_have_reported(drones):
    with charger(pads=2, drones=drones) as (n, sent):
        n.on_request(request_msg("request", "d0", 25.0, 2.0, step=0))
        if drones == 0:  # real time: granted at once
            assert kinds(sent, "grant") == ["d0"] and n.rounds is None
            return
        assert not sent  # the round waits for d1
        n.on_request(request_msg("none", "d1", 60.0, 2.0, step=0))
        assert kinds(sent, "grant") == ["d0"] and sent[0].step == 0


@pytest.mark.parametrize("timeout", [2.0, 10.0])
def test_round_timeout_closes_a_round_without_the_missing_drones(timeout):
    with charger(pads=1, drones=2, round_timeout=timeout) as (n, _):
        r = n.rounds
        assert not r.report("request", "d0", 0, 25.0, 2.0, 100.0)  # d1 never reports
        assert not kinds(r.expire(100.0 + timeout - 0.01), "grant")
        assert kinds(r.expire(100.0 + timeout + 0.01), "grant") == ["d0"] and r.timed_out == 1
