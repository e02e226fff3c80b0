"""The energy to get home on a planned mission (issue 25; docs/concepts/way_home.md).

At step t the drone is d_t metres from its charging site. Flying home costs

    R(d) = rate * (d / v_return + t_descent)   % of the pack, with variance
    var_R(d) = sigma_D^2 * (d / v_return + t_descent) / step_period,

i.e. the model's own consumption process, per second of flight (a multirotor
spends energy per second, not per metre): `rate` defaults to Dbar / step_period
and a flight of s seconds has the variance of s / step_period model steps.

This module holds the vehicle's numbers (`Vehicle`), the per-step return data
of a mission (`WayHome`: d_t, R(d_t), var_R(d_t) for t = 0 .. T, the last one
for where the mission ends) and the per-step quantities the solver, the policy
and the evaluator share (the charge's fixed cost and cap, the floor). With
d = 0 and t_descent = 0 every quantity is the paper's (R = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drone_energy import risk
from drone_energy.errors import ConfigError
from drone_energy.model import FULL, ModelParams


@dataclass(frozen=True)
class Vehicle:
    """What the way home needs to know about the vehicle (SI units)."""

    step_period: float = 12.0  # s per model step (the nodes' step_period)
    mission_speed: float = 5.0  # m/s along the mission's path (QGC's hoverSpeed for a multirotor)
    return_speed: float = 10.0  # m/s of the return (RTL_SPEED / WPNAV_SPEED on ArduCopter)
    descent_time: float = 30.0  # s of the final descent and landing at home
    rate_per_second: float | None = None  # % of the pack per second in flight; None: Dbar / step_period

    def __post_init__(self) -> None:
        for key in ("step_period", "mission_speed", "return_speed"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"vehicle {key}: a finite number > 0 is needed, got {v!r}")
        for key in ("descent_time", "rate_per_second"):
            v = getattr(self, key)
            if v is None and key == "rate_per_second":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"vehicle {key}: a finite number >= 0 is needed, got {v!r}")

    def rate(self, p: ModelParams) -> float:
        """% of the pack per second of flight."""
        return p.mean_consumption / self.step_period if self.rate_per_second is None else float(self.rate_per_second)

    def return_time(self, distance: np.ndarray) -> np.ndarray:
        """Seconds to fly home from `distance` metres and land."""
        return np.asarray(distance, dtype=float) / self.return_speed + self.descent_time

    def return_energy(self, p: ModelParams, distance) -> tuple[np.ndarray, np.ndarray]:
        """(R(d), var_R(d)): mean and variance of the energy (% of the pack) to get home from d metres."""
        seconds = self.return_time(distance)
        return self.rate(p) * seconds, p.sd_consumption**2 * seconds / self.step_period


@dataclass(frozen=True)
class WayHome:
    """Per-step return data of a planned mission: index t = 0 .. T (T = steps).

    distance[t] is where step t starts (distance[T]: where the mission ends, the
    last step's way home); ret_mean / ret_var are R and var_R there.
    """

    distance: np.ndarray
    ret_mean: np.ndarray
    ret_var: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.distance)
        if len(n) != 1 or n[0] < 2 or np.shape(self.ret_mean) != n or np.shape(self.ret_var) != n:
            raise ValueError("way home: distance, ret_mean and ret_var need one entry per step and one for the end")
        if not (np.all(np.isfinite(self.ret_mean)) and np.all(self.ret_mean >= 0) and np.all(self.ret_var >= 0)):
            raise ValueError("way home: the return's energy and variance must be finite and >= 0")

    @classmethod
    def from_distances(cls, p: ModelParams, distance, vehicle: Vehicle) -> WayHome:
        d = np.asarray(distance, dtype=float)
        if d.ndim != 1 or not np.all(np.isfinite(d)) or np.any(d < 0):
            raise ConfigError("way home: distances must be finite metres >= 0")
        mean, var = vehicle.return_energy(p, d)
        return cls(d, mean, var)

    @classmethod
    def at_home(cls, steps: int) -> WayHome:
        """d = 0 with no descent: the paper's model (R = 0)."""
        z = np.zeros(steps + 1)
        return cls(z, z.copy(), z.copy())

    @property
    def steps(self) -> int:
        return int(self.distance.size - 1)

    def at(self, t) -> np.ndarray:
        """R(d_t) at step(s) t (clipped to the mission's steps)."""
        return self.ret_mean[np.clip(np.asarray(t, dtype=int), 0, self.steps - 1)]

    def legs(self, t) -> np.ndarray:
        """Mean energy of a charge's two legs at step t (home and back): 2 R(d_t)."""
        return 2.0 * self.ret_mean[np.clip(np.asarray(t, dtype=int), 0, self.steps - 1)]

    def legs_var(self, t) -> np.ndarray:
        return 2.0 * self.ret_var[np.clip(np.asarray(t, dtype=int), 0, self.steps - 1)]

    def cap(self, t) -> np.ndarray:
        """The highest post-decision mean a charge at step t reaches: 100 at the pad, minus the way back."""
        return FULL - self.at(t)

    def floor(self, p: ModelParams, eps: float, t, var, charging=False) -> np.ndarray:
        """z_min,t at the belief variance `var` (a charge adds its legs' variance), not capped.

        The policy recomputes it at the belief's actual variance, which the legs of
        a charge (and missed readings) raise above the nominal schedule the DP used.
        """
        t = np.clip(np.asarray(t, dtype=int), 0, self.steps - 1)
        v = np.asarray(var, dtype=float) + np.where(charging, self.legs_var(t), 0.0)
        return risk.z_min(p, eps, v, ret_mean=self.ret_mean[t + 1], ret_var=self.ret_var[t + 1], cap=math.inf)
