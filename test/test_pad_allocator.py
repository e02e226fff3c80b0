"""The ROS-free pad allocator (drone_energy/pads/allocator.py): grants, leases, timeouts, pads out of service."""

import numpy as np
import pytest

from drone_energy.model import ModelParams
from drone_energy.pads.allocator import Event, PadAllocator
from drone_energy.pads.sim import queue_order


@pytest.fixture
def p():
    return ModelParams()


def kinds(events):
    return [(e.kind, e.drone, e.pad) for e in events]


def test_priority_grants_the_riskiest_first_and_fifo_the_earliest(p):
    for allocator, first in (("priority", "low"), ("fifo", "early")):
        a = PadAllocator(p, 1, allocator)
        a.request("early", 40.0, 2.0, now=0.0)
        a.request("low", 21.0, 2.0, now=0.5)
        assert a.queue[0] == first
        assert kinds(a.tick(0.6)) == [("grant", first, 0)]
        assert a.holder(0) == first and a.pad_of(first) == 0


def test_queue_order_is_the_simulators():
    p = ModelParams()
    mean, var, since = np.array([30.0, 22.0, 22.0, 50.0]), np.full(4, 2.0), np.array([0, 3, 1, 2])
    assert queue_order(p, "priority", mean, var, since).tolist() == [1, 2, 0, 3]  # tie on risk: index
    assert queue_order(p, "fifo", mean, var, since).tolist() == [0, 2, 3, 1]
    with pytest.raises(ValueError, match="allocator"):
        queue_order(p, "random", mean, var, since)


def test_a_drone_that_dies_holding_a_pad_loses_it_after_the_lease(p):
    a = PadAllocator(p, 1, lease_timeout=2.0, request_timeout=10.0)
    a.request("d0", 22.0, 2.0, 0.0)
    a.request("d1", 25.0, 2.0, 0.0)
    assert kinds(a.tick(0.0)) == [("grant", "d0", 0)]
    a.alive("d0", 30.0, 1.0, 1.5)
    a.alive("d1", 24.0, 2.0, 1.5)
    assert a.tick(3.0) == []  # d0 was heard at 1.5: lease runs to 3.5
    events = a.tick(3.6)  # d0 silent since 1.5: dead
    assert events == [Event("revoke", "d0", 0, "lease expired"), Event("grant", "d1", 0)]
    assert a.alive("d0", 30.0, 1.0, 3.7) is False  # it must ask again


def test_stale_requests_are_dropped_and_release_frees_the_pad(p):
    a = PadAllocator(p, 1, lease_timeout=5.0, request_timeout=1.0)
    a.request("d0", 22.0, 2.0, 0.0)
    a.request("d1", 23.0, 2.0, 0.0)
    a.tick(0.0)
    a.alive("d0", 30.0, 1.0, 0.9)
    assert kinds(a.tick(1.5)) == [("dropped", "d1", -1)]
    assert a.release("d0") == 0 and a.holder(0) is None
    assert a.release("nobody") is None


def test_a_pad_out_of_service_revokes_its_holder_who_waits_for_the_next(p):
    a = PadAllocator(p, 2, "fifo")
    a.request("d0", 22.0, 2.0, 0.0)
    a.request("d1", 23.0, 2.0, 0.1)
    a.request("d2", 24.0, 2.0, 0.2)
    assert kinds(a.tick(0.2)) == [("grant", "d0", 0), ("grant", "d1", 1)]
    events = a.set_in_service(1, False, 0.3)
    assert kinds(events) == [("revoke", "d1", 1)]  # pad 0 busy, pad 1 down: nobody else gets one
    assert a.queue == ["d1", "d2"]  # d1 asked before d2
    assert a.tick(0.4) == []
    a.release("d0")
    assert kinds(a.tick(0.5)) == [("grant", "d1", 0)]
    assert kinds(a.set_in_service(1, True, 0.6)) == [("grant", "d2", 1)]
    with pytest.raises(ValueError, match="no pad 5"):
        a.set_in_service(5, False, 0.7)


def test_bad_input_is_a_clear_error(p):
    with pytest.raises(ValueError, match="pads must be"):
        PadAllocator(p, 0)
    with pytest.raises(ValueError, match="lease_timeout"):
        PadAllocator(p, 1, lease_timeout=0)
    a = PadAllocator(p, 1)
    with pytest.raises(ValueError, match="belief must be finite"):
        a.request("d0", float("nan"), 1.0, 0.0)
    with pytest.raises(ValueError, match="drone's id"):
        a.request("", 20.0, 1.0, 0.0)
