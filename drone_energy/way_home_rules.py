"""Recharge rules on a planned mission (docs/concepts/way_home.md): ours and the autopilots' failsafes.

Every rule answers with the command `a` (% points) the bridge takes today: charge
the pack to mean + a at the pad (`autopilot.recharge_cycle`: target = level + add),
so the pad adds a + R(d_t), paying the leg home as well; the leg back and this
step's flight follow. The paper's bound mean + a <= 100 is unchanged. A
distance-blind `TablePolicy` plugs in as it is: it commands S_t - mean, leaves the
pad at S_t and is back at S_t - R(d_t).

* `WayHomeTable`: the mission DP's (s_t, S_t) (`solver.solve_exact(way_home=...)`),
  thresholds on the belief mean, S_t the post-decision mean (after both legs);
  under a max_risk eps the floor z_min,t is recomputed at the belief's actual
  variance, plus the legs' variance when it charges (the DP used the nominal one);
  where the floor lies above what a charge reaches, the cap stands in for it (a
  charge to full is the safest action; `solve(..., unmet="cap")`).
* `ReturnRule`: a failsafe on the raw reading that sends the drone home to charge
  to full when the reading falls below a per-step threshold; the mission then
  goes on (the autopilots would end it there: we let them resume, so that every
  rule flies the same mission). Three thresholds, from the autopilots' rules:
  `solo` (reserve = distance x worst-case current / RTL speed, above x_safe),
  `px4` (remaining flight time to empty <= RTL_TIME_FACTOR 1.1 x RTL time +
  RTL_TIME_MARGIN 100 s, its defaults), `dji` (the percent needed to get home plus
  10 points, what DJI keeps for landing).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from drone_energy.model import FULL, ModelParams
from drone_energy.policies import TablePolicy
from drone_energy.solver import solve_exact
from drone_energy.way_home import Vehicle, WayHome

#: Solo's "worst-case RTL current", as a consumption quantile: Dbar + 2 sigma_D per step (97.7 %).
SOLO_WORST_SIGMAS = 2.0
PX4_RTL_TIME_FACTOR = 1.1  # PX4 default
PX4_RTL_TIME_MARGIN = 100.0  # s, PX4 default
DJI_BUFFER = 10.0  # % of the pack kept for landing


def _steps(t, n: int) -> np.ndarray:
    return np.clip(np.asarray(t, dtype=int), 0, n - 1)


@dataclass
class WayHomeTable:
    """The planned-mission optimum, unconstrained (eps None) or under the per-step chance constraint."""

    table: TablePolicy
    way_home: WayHome
    params: ModelParams
    eps: float | None = None
    name: str = ""
    #: The solver's info (z_min, z_min_charge, unmet_steps, ...) of the table.
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.name = self.name or ("way-home" if self.eps is None else f"way-home eps {self.eps:g}")

    @classmethod
    def solve(cls, p: ModelParams, way_home: WayHome, eps: float | None = None, name: str = "",
              **options) -> WayHomeTable:
        sol = solve_exact(p, max_risk=eps, way_home=way_home, **options)
        return cls(TablePolicy.from_solution(sol, name or "way-home"), way_home, p, eps, name, sol.info)

    @property
    def unmet_steps(self) -> tuple[int, ...]:
        """Steps where eps cannot be met (solved with unmet="cap"): a charge to full is forced there."""
        return tuple(self.info.get("unmet_steps", ()))

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        mean = np.asarray(mean, dtype=float)
        var = np.broadcast_to(np.asarray(var, dtype=float), mean.shape)
        wh = self.way_home
        s, S = self.table.thresholds(t, var)
        go = mean < s
        target = S
        cap = wh.cap(t)
        if self.eps is not None:
            go = go | (mean < np.minimum(wh.floor(self.params, self.eps, t, var), cap))
            target = np.maximum(S, wh.floor(self.params, self.eps, t, var, charging=True))
        target = np.minimum(target, cap)
        # post-decision mean = mean + a - R(d_t) (the pack at mean + a, minus the way back)
        return np.where(go, np.maximum(target - mean + wh.at(t), 0.0), 0.0)


@dataclass
class ReturnRule:
    """Charge to full when the raw reading at step t is below threshold[t] (a missed reading triggers nothing)."""

    name: str
    threshold: np.ndarray  # (T,)
    way_home: WayHome

    def act(self, t, mean, var, reading=None) -> np.ndarray:
        if reading is None:
            raise ValueError(f"{self.name} needs the raw reading")
        mean = np.asarray(mean, dtype=float)
        t = _steps(t, self.threshold.size)
        low = np.where(np.isfinite(reading), reading, np.inf) < self.threshold[t]
        return np.where(low, FULL - mean, 0.0)

    @classmethod
    def solo(cls, p: ModelParams, wh: WayHome, v: Vehicle) -> ReturnRule:
        """3DR Solo: reserve = distance x worst-case RTL current / RTL speed (no descent), above x_safe."""
        worst = v.rate(p) * (p.mean_consumption + SOLO_WORST_SIGMAS * p.sd_consumption) / p.mean_consumption \
            if p.mean_consumption > 0 else v.rate(p)
        return cls("Solo position failsafe", p.x_safe + wh.distance[:-1] * worst / v.return_speed, wh)

    @classmethod
    def px4(cls, p: ModelParams, wh: WayHome, v: Vehicle, factor: float = PX4_RTL_TIME_FACTOR,
            margin: float = PX4_RTL_TIME_MARGIN) -> ReturnRule:
        """PX4: time to empty (reading / rate) <= factor x RTL time + margin."""
        need = factor * v.return_time(wh.distance[:-1]) + margin
        return cls(f"PX4 flight-time failsafe ({factor:g}x + {margin:g} s)", v.rate(p) * need, wh)

    @classmethod
    def dji(cls, p: ModelParams, wh: WayHome, v: Vehicle, buffer: float = DJI_BUFFER) -> ReturnRule:
        """DJI Smart RTH: the percent needed to get home (with the descent) plus `buffer` points."""
        return cls(f"DJI needed-to-go-home + {buffer:g} %", wh.ret_mean[:-1] + buffer, wh)
