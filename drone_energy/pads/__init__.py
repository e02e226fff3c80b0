"""Shared charging pads (issue 17): C pads, N drones, charging that takes time.

Specification (docs/guide/pads.md says the same in prose)
--------------------------------------------------------------------
Per drone: the battery, gauge, filter, h, K and c of docs/concepts/model.md and docs/concepts/belief.md,
unchanged. A swarm of N drones shares C pads (`PadParams`, the `pads:` config
section). Each drone is in one of three modes at every step t:

* FLY: consumes D_t ~ N(Dbar, sigma_D^2) (travel to a pad is folded into it,
  as in the single-drone model) and pays h(x - D_t).
* WAIT (queued for a pad): `wait_mode: air` hovers and consumes
  hover_factor * D_t (default 1.0: a multirotor hovers near cruise power),
  `wait_mode: ground` lands on a waiting spot and consumes nothing. Pays
  h(level after the step) + w.
* PAD: a charge of a (the policy's target minus the belief mean, clipped by
  the action bound mean + a <= 100) takes k = ceil(a / r) steps: r per step
  for k - 1 steps on the ground (no consumption, pays h(level) + w), then on
  the k-th step the rest of a and take-off: that step is a FLY step with
  x + a_rest - D_t. K + c a is paid when the charge starts.

w (`wait_cost`) is the price of a step out of service; without it a pad would
be a free place to sit. With r >= 100 (every charge fits in one step) and
C >= N nobody waits and nothing differs from the single-drone model: the
simulator then reproduces `evaluate.simulate` bit for bit (a test).

Order of events in a step: every drone's reading y_t = x_t + eta_t (on a pad
too: the gauge works on the ground) -> belief update (the time update uses
the law of the previous step's consumption: Dbar, hover, or none) -> flying
drones decide whether to ask for a pad -> free pads (freed by drones that took
off in the previous step) are granted to queued drones in the allocator's
order (FIFO, or priority: highest P(x - D < x_safe) over the next flying
step first, `risk.step_risk`; ties: lower belief mean, then drone index), and a
granted drone picks its target level -> charging, consumption, cost. A queued
drone stays queued until granted. Swarm cost: the sum over drones of
sum_t alpha^t cost_t; reported per drone. Critical events and failures count
airborne steps only (FLY, take-off and hovering WAIT steps) with
x + a - D < x_safe, resp. < 0: a landed drone cannot fall.

Modules: `params` (PadParams), `sim` (vectorized simulator, common random
numbers, results with SEs), `policies` (table-based requests), `meanfield`
(the queue-aware table from a mean-field fixed point), `rollout` (the
centralized reference).
"""
