"""Parameters of the shared-pad model (the `pads:` section of a config); see drone_energy/pads/__init__.py."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from drone_energy.errors import ConfigError

WAIT_MODES = ("air", "ground")


@dataclass(frozen=True)
class PadParams:
    """C pads, charge rate r, where queued drones wait, and what a queue step costs."""

    pads: int = 2  # C
    charge_rate: float = 10.0  # r, % per step: a charge of a takes ceil(a / r) steps on a pad
    wait_mode: str = "air"  # "air": hover near the pads and consume; "ground": land on a waiting spot, consume nothing
    hover_factor: float = 1.0  # consumption of a hovering drone, as a fraction of D_t (multirotors hover near cruise power)
    wait_cost: float = 5.0  # w, cost of a step out of service (queued, or on a pad before take-off), on top of h

    def __post_init__(self) -> None:
        def fail(key: str, why: str) -> None:
            raise ConfigError(f"pads.{key}: {why} (got {getattr(self, key)!r})")

        if isinstance(self.pads, bool) or not isinstance(self.pads, int) or self.pads < 1:
            fail("pads", "expected an integer >= 1")
        for key in ("charge_rate", "hover_factor", "wait_cost"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                fail(key, "expected a finite number")
        if not self.charge_rate > 0:
            fail("charge_rate", "must be > 0 (% per step)")
        if self.hover_factor < 0 or self.wait_cost < 0:
            fail("hover_factor" if self.hover_factor < 0 else "wait_cost", "must be >= 0")
        if self.wait_mode not in WAIT_MODES:
            fail("wait_mode", f"must be one of {', '.join(WAIT_MODES)}")

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any] | None, where: str = "pads") -> PadParams:
        """Build from a `pads:` mapping; missing keys take the defaults."""
        data = data or {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}
        for key in data:
            if key not in known:
                raise ConfigError(f"{where}.{key}: unknown key (known: {', '.join(sorted(known))})")
        values = dict(data)
        if "pads" in values and isinstance(values["pads"], float) and values["pads"].is_integer():
            values["pads"] = int(values["pads"])
        return cls(**values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def replace(self, **changes: Any) -> PadParams:
        return PadParams(**{**self.to_dict(), **changes})

    def charge_steps(self, amount: np.ndarray | float) -> np.ndarray:
        """Steps on a pad for a charge of `amount`: ceil(a / r), at least 1 (integer array).

        The 1e-9 keeps a charge of exactly k r at k steps despite float noise in a / r.
        """
        a = np.asarray(amount, dtype=float)
        return np.maximum(1, np.ceil(a / self.charge_rate - 1e-9)).astype(np.int64)

    def wait_consumption(self, mean: float, var: float) -> tuple[float, float]:
        """Mean and variance of one queue step's consumption, given the flying law N(mean, var)."""
        if self.wait_mode == "ground":
            return 0.0, 0.0
        return self.hover_factor * mean, self.hover_factor**2 * var


def load_pads(path: str | None = None) -> PadParams:
    """The `pads:` section of a config file (None or "": the embedded defaults)."""
    from drone_energy.config import load_config

    path = path or None
    return PadParams.from_mapping(load_config(path).get("pads"), where=f"{path}: pads" if path else "pads")
