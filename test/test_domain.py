"""ROS domain claims: ROS's domain_coordinator port reservation, within our range, across processes."""

from __future__ import annotations

import fcntl
import subprocess
import sys

import pytest

from drone_energy.domain import LOCK_PATTERN, claim_domain, parse_range


def test_parse_range():
    assert parse_range("70-99") == (70, 99) and parse_range(" 7 ") == (7, 7)
    for bad in ("x", "9-3", "1-2-3", "0-233"):
        with pytest.raises(ValueError, match="DRONE_ENERGY_DOMAIN_RANGE"):
            parse_range(bad)


def test_claims_are_distinct_until_closed():
    a, ha = claim_domain("201-202")
    b, hb = claim_domain("201-202")
    try:
        assert {a, b} == {201, 202}
        with pytest.raises(RuntimeError, match="no free ROS_DOMAIN_ID in 201-202"):
            claim_domain("201-202")
        ha.close()
        c, hc = claim_domain("201-202")
        assert c == a
        hc.close()
    finally:
        ha.close()
        hb.close()


def test_a_domain_held_by_another_process_is_skipped():
    """Another process holding 203 through domain_coordinator (as launch_testing does) keeps it."""
    code = ("import sys; from domain_coordinator import domain_id\n"
            "with domain_id(lambda: 203) as d:\n    print(d, flush=True); sys.stdin.read()")
    holder = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "203"
        d, h = claim_domain("203-204")
        assert d == 204
        h.close()
    finally:
        holder.communicate("", timeout=10)


def test_the_legacy_lock_of_older_checkouts_is_respected():
    with open(LOCK_PATTERN.format(205), "w") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        # the flock is per open file description: a second open in this process conflicts too
        d, h = claim_domain("205-206")
        assert d == 206
        h.close()
