"""A ROS_DOMAIN_ID that no concurrent run on this machine uses.

Each claimed id is held by an exclusive `flock` on /tmp/drone_energy_ros_domain_<id>.lock
for as long as the returned handle stays open (the lock dies with the process,
so a crashed run frees its id). The test session (test/conftest.py) and the
swarm runner use the same files, so they never share a domain.
No ROS import: this module is safe anywhere.
"""

from __future__ import annotations

import fcntl
import os
import random
import time
from typing import IO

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


def claim_domain(range_text: str | None = None) -> tuple[int, IO[str]]:
    """Claim a free domain id in the range (default $DRONE_ENERGY_DOMAIN_RANGE or 1-100).

    Returns the id and the open lock file; keep the handle open while the domain is in use.
    """
    lo, hi = parse_range(range_text if range_text is not None else os.environ.get(RANGE_ENV, DEFAULT_RANGE))
    ids = list(range(lo, hi + 1))
    random.Random(os.getpid() ^ time.time_ns()).shuffle(ids)
    for domain in ids:
        handle = open(LOCK_PATTERN.format(domain), "w")  # noqa: SIM115 - held by the caller
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {lo}-{hi} (all locked by other runs)")
