"""pymavlink set-up shared by the bridge and the emulator: MAVLink 2, the
ardupilotmega dialect (for MAV_CMD_BATTERY_RESET), signing keys.

Importing this module selects MAVLink 2 for pymavlink (the MAVLINK20
environment variable must be set before pymavlink.mavutil is imported).
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402  (after MAVLINK20)
from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402, F401  (re-exported)

mavutil.set_dialect("ardupilotmega")

#: Seconds between 1970-01-01 and 2015-01-01, the epoch of MAVLink signing timestamps.
SIGNING_EPOCH = 1420070400


def load_signing_key(path: str | Path) -> bytes:
    """A 32-byte MAVLink 2 secret key from a file.

    The file holds either 64 hexadecimal digits (the key itself) or a
    passphrase, whose SHA-256 is the key (MAVProxy's `signing setup` rule).
    Raises ValueError with the reason for an unreadable or empty file.
    """
    path = Path(path)
    try:
        text = path.read_text(errors="strict").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the signing key ({exc})") from None
    if not text:
        raise ValueError(f"{path}: the signing key file is empty")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


def setup_signing(mav: Any, key: bytes, link_id: int, now: float) -> None:
    """Sign everything we send; accept only messages signed with this key.

    `mav` is a pymavlink MAVLink object. Unsigned messages are rejected (and
    counted in mav.signing.reject_count), wrongly signed ones too
    (badsig_count and reject_count).
    """
    mav.signing.secret_key = key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = _reject_unsigned
    mav.signing.link_id = int(link_id) & 0xFF
    mav.signing.timestamp = max(mav.signing.timestamp, int((now - SIGNING_EPOCH) * 100_000))


def _reject_unsigned(_mav: Any, _msg_id: int) -> bool:
    return False


def signing_counts(mav: Any) -> tuple[int, int]:
    """(wrongly signed, unsigned) messages rejected so far by this MAVLink object."""
    s = mav.signing
    return int(s.badsig_count), max(0, int(s.reject_count) - int(s.badsig_count))
