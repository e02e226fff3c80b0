"""Pad policies: who asks for a pad, to what level it charges, and in which order pads are granted.

* `TableRequests`: a drone asks when its belief mean is below s_t of an (s_t, S_t) table and
  charges up to S_t. With today's table (`solver.solve_exact`, queue-blind) and FIFO grants it
  is policy (a); with `allocator="priority"` (highest risk of falling below x_safe first) it is
  policy (c). The mean-field table of `pads.meanfield` is the same class with its own table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drone_energy.pads.sim import ALLOCATORS, PadSim
from drone_energy.policies import TablePolicy


@dataclass
class TableRequests:
    """Ask for a pad when mean < s_t (at the belief's variance column); charge up to S_t when granted."""

    table: TablePolicy
    allocator: str = "fifo"
    name: str = ""

    def __post_init__(self) -> None:
        if self.allocator not in ALLOCATORS:
            raise ValueError(f"allocator must be one of {', '.join(ALLOCATORS)}, got {self.allocator!r}")
        self.name = self.name or f"{self.table.name}+{self.allocator}"

    def request(self, sim: PadSim) -> np.ndarray:
        s, _ = self.table.thresholds(sim.t, sim.var)
        return sim.mean < s

    def target(self, sim: PadSim) -> np.ndarray:
        _, S = self.table.thresholds(sim.t, sim.var)
        return S
