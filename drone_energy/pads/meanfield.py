"""Policy (b): a queue-aware table for each drone alone, from a mean-field fixed point.

One drone's belief MDP (docs/concepts/policy.md, the belief mean on a grid, nominal
variances) extended by the pads: asking for a pad puts the drone in a queue
where, at step t having waited j steps, it is granted a pad with probability
g[t, j] (the *wait law*); a granted drone picks its target y and spends
k = ceil((y - x) / r) steps on the pad. With V_T = 0, backward in t:

    F_t(x)   = L_t(x) + alpha E V_{t+1}(x - Dbar + w)              fly, no charge
    P_t(x)   = min_{x < y <= 100} [ K + c (y - x) + sum_{j<k} alpha^{j-1} (E h(x + j r) + w)
                                    + alpha^{k-1} F_{t+k-1}(y) ]        granted now
    Q^j_t(x) = g[t,j] P_t(x) + (1 - g[t,j]) [ E h(x - d_w) + w
                                    + alpha E Q^{j+1}_{t+1}(x - d_w + w') ]  queued
    V_t(x)   = min(F_t(x), Q^0_t(x))                                ask iff Q^0 < F

(d_w: the queue step's consumption, hover or none; steps past T cost nothing;
on the pad h is taken at the stationary belief variance.) With g = 1 and
r >= 100 this is exactly the solver's (s_t, S_t) problem (a test checks it).

The wait law is the swarm's own: `solve_mean_field` starts from g = 1 (free
pads), simulates the swarm where every drone follows the table, estimates g
from the grants it saw (`PadSim.hazard_num / hazard_den`, shrunk towards the
per-j pooled rate where a cell has few drones), re-solves, and repeats with
damping until the wait law stops moving. Each drone still decides alone from
its own belief: the table is the same for all and sees no other drone.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drone_energy import belief
from drone_energy.model import FULL, ModelParams, charge_cost, expected_holding_cost
from drone_energy.pads.params import PadParams
from drone_energy.pads.sim import ALLOCATORS, HAZARD_COLUMNS, PadSim, SwarmDraws, run_pads
from drone_energy.solver import _interp_linear, expected_initial_value, gaussian_smooth, make_grid


@dataclass
class QueueAwareTable:
    """Decision tables on a grid of the belief mean: ask for a pad, and the target when granted."""

    params: ModelParams
    pads: PadParams
    grid: np.ndarray
    ask_margin: np.ndarray  # (T, n): Q^0_t - F_t; ask where < 0
    target: np.ndarray  # (T, n): best y when granted at step t with mean x
    value: float  # E V_0 under the assumed wait law (the model's value, not a simulation)
    hazard: np.ndarray  # (T, J) the wait law it was solved for
    solve_seconds: float

    def asks(self, t: int, mean: np.ndarray) -> np.ndarray:
        row = self.ask_margin[min(max(int(t), 0), self.ask_margin.shape[0] - 1)]
        return _interp_linear(np.ravel(mean), self.grid, row).reshape(np.shape(mean)) < 0

    def target_at(self, t: int, mean: np.ndarray) -> np.ndarray:
        """mean + the charge the nearest grid point chose: the optimum often charges exactly k r
        (whole pad steps), which a target *level* taken off the grid would overshoot into k + 1 steps."""
        mean = np.asarray(mean, dtype=float)
        row = self.target[min(max(int(t), 0), self.target.shape[0] - 1)]
        i = np.clip(np.rint((mean - self.grid[0]) / (self.grid[1] - self.grid[0])), 0, self.grid.size - 1).astype(np.int64)
        return mean + (row[i] - self.grid[i])

    def thresholds(self) -> list[dict]:
        """Per step: the highest grid mean that asks (s_t) and the target there (S_t)."""
        out = []
        for t in range(self.ask_margin.shape[0]):
            ask = np.flatnonzero((self.ask_margin[t] < 0) & (self.grid <= FULL))
            s = float(self.grid[ask[-1]]) if ask.size else None
            out.append({"t": t, "s": s, "S": float(self.target[t, ask[-1]]) if ask.size else None})
        return out


def solve_queue_aware(p: ModelParams, pp: PadParams, hazard: np.ndarray | None = None, dx: float = 0.25,
                      x_min: float = -30.0, x_max: float = 130.0) -> QueueAwareTable:
    """Backward induction of the module docstring for the wait law `hazard` (T, J) (None: pads always free)."""
    start = time.perf_counter()
    T = p.horizon
    g = np.ones((T, 1)) if hazard is None else np.clip(np.asarray(hazard, dtype=float), 0.0, 1.0)
    if g.ndim != 2 or g.shape[0] != T:
        raise ValueError(f"hazard must have shape (T={T}, J), got {g.shape}")
    J = g.shape[1]
    grid = make_grid(x_min, x_max, dx)
    n = grid.size
    sigma2 = belief.nominal_variances(p)
    dvar = p.sd_consumption**2
    hover_mean, hover_var = pp.wait_consumption(p.mean_consumption, dvar)
    a = p.discount

    # Charge of y - x for x, y on the grid (y <= 100): steps, purchase and the pad's ground steps.
    ys = np.flatnonzero(grid <= FULL + 1e-9)
    A = grid[ys][None, :] - grid[:, None]  # (n, m)
    feasible = A > 1e-9
    K = np.where(feasible, pp.charge_steps(np.maximum(A, 0.0)), 1)
    kmax = int(K.max())
    var_pad = belief.stationary_variance(p)
    # ground[k - 1] = sum_{j=1}^{k-1} alpha^{j-1} (E h(x + j r) + w): (kmax, n), ground[0] = 0
    ground = np.zeros((kmax, n))
    for j in range(1, kmax):
        step = expected_holding_cost(p, grid + j * pp.charge_rate, var_pad) + pp.wait_cost
        ground[j] = ground[j - 1] + a ** (j - 1) * step
    rows = np.arange(n)[:, None]
    buy = np.where(feasible, charge_cost(p, np.maximum(A, 0.0)), np.inf)
    fixed = buy + ground[K - 1, rows]  # the same at every t far enough from T
    disc = a ** (K - 1)
    # F_s for s = t + k - 1 gathered from one flat array; rows s >= T are 0 (a take-off past the horizon)
    F = np.zeros((T + kmax + 1, n))
    take_idx = (K - 1) * n + ys[None, :]

    v_next = np.zeros(n)
    q_next = np.zeros((J, n))
    nxt_col = np.minimum(np.arange(J) + 1, J - 1)
    ask_margin = np.empty((T, n))
    target = np.empty((T, n))
    for t in range(T - 1, -1, -1):
        var = float(sigma2[t])
        q_fly = float(belief.transition_variance(p, var))
        cont = gaussian_smooth(v_next, dx, q_fly) if t < T - 1 else np.zeros(n)
        F[t] = expected_holding_cost(p, grid - p.mean_consumption, var + dvar) + a * _interp_linear(
            grid - p.mean_consumption, grid, cont)
        # granted at t: the ground steps past T - 1 cost nothing either
        part = fixed if t + kmax <= T else buy + ground[np.minimum(K, T - t + 1) - 1, rows]
        total = part + disc * F.ravel()[t * n + take_idx]
        best = np.argmin(total, axis=1)
        P = total[np.arange(n), best]
        no_charge = ~np.isfinite(P)  # nothing to charge (x >= 100): the grant is declined, the drone flies
        P = np.where(no_charge, F[t], P)
        target[t] = np.where(no_charge, grid, grid[ys[best]])
        # queued at t having waited j steps
        wait_now = expected_holding_cost(p, grid - hover_mean, var + hover_var) + pp.wait_cost
        if t < T - 1:
            q_wait = float(belief.transition_variance(p, var, hover_var))
            later = a * np.stack([_interp_linear(grid - hover_mean, grid, gaussian_smooth(row, dx, q_wait))
                                  for row in q_next[nxt_col]])
        else:
            later = 0.0
        gt = g[t][:, None]
        q_now = gt * P[None, :] + (1.0 - gt) * (wait_now[None, :] + later)
        ask_margin[t] = q_now[0] - F[t]
        v_next = np.minimum(F[t], q_now[0])
        q_next = q_now
    return QueueAwareTable(p, pp, grid, ask_margin, target, expected_initial_value(p, grid, v_next), g,
                           time.perf_counter() - start)


@dataclass
class MeanFieldPolicy:
    """A drone asks when its table says so and charges to the table's target; pads granted by `allocator`."""

    table: QueueAwareTable
    allocator: str = "fifo"
    name: str = "mean-field"

    def __post_init__(self) -> None:
        if self.allocator not in ALLOCATORS:
            raise ValueError(f"allocator must be one of {', '.join(ALLOCATORS)}, got {self.allocator!r}")

    def request(self, sim: PadSim) -> np.ndarray:
        return self.table.asks(sim.t, sim.mean)

    def target(self, sim: PadSim) -> np.ndarray:
        return self.table.target_at(sim.t, sim.mean)


def estimate_hazard(num: np.ndarray, den: np.ndarray, shrink: float = 20.0) -> np.ndarray:
    """g[t, j] = (grants + shrink * pooled_j) / (drones + shrink): a cell with few drones leans on the pooled rate.

    pooled_j pools the steps t; a j never seen takes the last seen j's rate (1.0 if none).
    """
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    tot_n, tot_d = num.sum(axis=0), den.sum(axis=0)
    pooled = np.empty(num.shape[1])
    last = 1.0
    for j in range(num.shape[1]):
        if tot_d[j] >= shrink:
            last = tot_n[j] / tot_d[j]
        pooled[j] = last
    return (num + shrink * pooled[None, :]) / (den + shrink)


@dataclass
class MeanFieldSolution:
    table: QueueAwareTable
    policy: MeanFieldPolicy
    iterations: int
    converged: bool
    history: list[dict] = field(default_factory=list)  # per iteration: cost, change of the wait law, mean wait
    seconds: float = 0.0


def _wait_law(p: ModelParams, pp: PadParams, pol: MeanFieldPolicy, draws: SwarmDraws) -> tuple[np.ndarray, ...]:
    """The wait law the swarm shows under `pol`, its noise (half against half of the swarms), the counts, the cost."""
    half = max(1, draws.swarms // 2)
    sims = [run_pads(p, pp, pol, part)[1] for part in (draws.rows(0, half), draws.rows(half, draws.swarms))]
    num = sum(s.hazard_num for s in sims)
    den = sum(s.hazard_den for s in sims)
    g_a, g_b = (estimate_hazard(s.hazard_num, s.hazard_den) for s in sims)
    noise = float((den * np.abs(g_a - g_b)).sum() / max(den.sum(), 1)) / 2.0
    cost = np.concatenate([s.discounted.sum(axis=1) / s.shape[1] for s in sims])
    return estimate_hazard(num, den), den, noise, cost


def solve_mean_field(p: ModelParams, pp: PadParams, draws: SwarmDraws, allocator: str = "fifo",
                     max_iterations: int = 15, tol: float = 0.01, dx: float = 0.25) -> MeanFieldSolution:
    """Fixed point wait law -> table -> swarm -> wait law, on training draws (not the test draws).

    Step k moves the wait law a fraction k^-0.6 of the way to the one the swarm showed
    (a Robbins-Monro average: the estimate is noisy, so a fixed damping would never settle).
    The residual is the mean |g_swarm - g| weighted by how many queued drones each (t, j)
    cell saw; converged when it is below max(tol, 2 x its own noise level), the noise
    measured as half the difference of the laws of two halves of the training swarms.
    """
    start = time.perf_counter()
    g = np.ones((p.horizon, HAZARD_COLUMNS))
    history: list[dict] = []
    converged = False
    for it in range(1, max_iterations + 1):
        seen = np.flatnonzero(g.std(axis=0) > 0) if it > 1 else np.array([], dtype=int)
        cols = min(HAZARD_COLUMNS, int(seen.max()) + 2) if seen.size else 1  # later columns repeat the last
        table = solve_queue_aware(p, pp, g[:, :cols], dx=dx)
        pol = MeanFieldPolicy(table, allocator)
        g_new, den, noise, cost = _wait_law(p, pp, pol, draws)
        residual = float((den * np.abs(g_new - g)).sum() / max(den.sum(), 1))
        history.append({"iteration": it, "cost": float(cost.mean()), "cost_se": float(cost.std(ddof=1) / np.sqrt(cost.size)),
                        "residual": residual, "noise": noise, "model_value": table.value,
                        "queued_drone_steps": int(den.sum())})
        if residual <= max(tol, 2.0 * noise):
            converged = True
            break
        g = g + it ** -0.6 * (g_new - g)
    return MeanFieldSolution(table, pol, it, converged, history, time.perf_counter() - start)
