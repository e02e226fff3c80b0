"""A ROS_DOMAIN_ID that no concurrent run on this machine uses.

The reservation is ROS's own `domain_coordinator` (ros-jazzy-domain-coordinator, what
launch_testing uses): a domain id is held by a bound TCP port 32768 + id for as long as
its context stays open, and the port dies with the process, so a crashed run frees its id.
What is added here: the range (`$DRONE_ENERGY_DOMAIN_RANGE`, default 1-100, checked
against ROS's 0..232), a seeded-by-pid shuffle so that concurrent runs do not all try the
same ids first, and a handle the caller keeps open instead of a `with` block.

Transition: the id is also locked with an exclusive `flock` on
/tmp/drone_energy_ros_domain_<id>.lock, the reservation older checkouts of this package
use, so that a run of either kind never shares a domain with the other; drop it once no
such checkout runs on the machine. No ROS import: this module is safe anywhere.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import time
from collections.abc import Callable

from domain_coordinator import domain_id

RANGE_ENV = "DRONE_ENERGY_DOMAIN_RANGE"
DEFAULT_RANGE = "1-100"
LOCK_PATTERN = "/tmp/drone_energy_ros_domain_{}.lock"
#: ROS 2 allows 0..232 with the default port mapping (larger ids overflow the UDP port range).
MAX_DOMAIN = 232


def parse_range(text: str) -> tuple[int, int]:
    """'70-99' -> (70, 99); a single '77' -> (77, 77)."""
    try:
        parts = [int(v) for v in text.strip().split("-")]
    except ValueError:
        raise ValueError(f"{RANGE_ENV}: expected LO-HI, e.g. 70-99 (got {text!r})") from None
    lo, hi = (parts[0], parts[0]) if len(parts) == 1 else tuple(parts) if len(parts) == 2 else (1, 0)
    if not 0 <= lo <= hi <= MAX_DOMAIN:
        raise ValueError(f"{RANGE_ENV}: expected 0 <= LO <= HI <= {MAX_DOMAIN} (got {text!r})")
    return lo, hi


def _cycling(ids: list[int]) -> Callable[[], int]:
    """A domain_coordinator selector: the ids in turn, round and round (it tries up to 100)."""
    state = {"i": 0}

    def select() -> int:
        state["i"] += 1
        return ids[(state["i"] - 1) % len(ids)]

    return select


def _legacy_lock(domain: int, stack: contextlib.ExitStack) -> bool:
    handle = stack.enter_context(open(LOCK_PATTERN.format(domain), "w"))
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def claim_domain(range_text: str | None = None) -> tuple[int, contextlib.ExitStack]:
    """Claim a free domain id in the range (default $DRONE_ENERGY_DOMAIN_RANGE or 1-100).

    Returns the id and the open reservation; keep it open while the domain is in use, `close()` frees it.
    """
    lo, hi = parse_range(range_text if range_text is not None else os.environ.get(RANGE_ENV, DEFAULT_RANGE))
    candidates = list(range(lo, hi + 1))
    random.Random(os.getpid() ^ time.time_ns()).shuffle(candidates)
    while candidates:
        stack = contextlib.ExitStack()
        try:
            domain = stack.enter_context(domain_id(_cycling(candidates)))
        except RuntimeError:  # every candidate's port is bound by another run
            break
        if _legacy_lock(domain, stack):
            return domain, stack
        stack.close()
        candidates.remove(domain)
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {lo}-{hi} (all held by other runs)")
