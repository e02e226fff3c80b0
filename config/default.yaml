# drone_energy embedded defaults. docs/concepts/model.md "Parameters" gives the meaning of each model key.
model:
  fixed_cost: 5.0          # K, cost of one recharge (landing)
  unit_cost: 0.5           # c, cost per % of energy added
  x_safe: 20.0             # safe battery level, %
  beta_h: 0.1              # holding cost per % above x_safe
  beta_c: 2.0              # quadratic proximity cost below x_safe
  failure_penalty: 100.0   # M, level below 0
  mean_consumption: 3.0    # Dbar, % per step
  sd_consumption: 1.0      # sigma_D
  sd_observation: 2.0      # sigma_eta, gauge noise sd
  initial_mean: 50.0       # xbar0
  initial_sd: 4.0          # sigma_x0
  horizon: 50              # T, steps
  discount: 0.95           # alpha

# Exact solver grid on the belief mean (docs/guide/core.md "Exact solver").
solver:
  dx: 0.05                 # grid step, % points
  x_min: -30.0             # lowest belief mean on the grid (linear extrapolation below)
  x_max: 130.0             # highest belief mean on the grid (linear extrapolation above)
  miss_levels: 6           # extra variance levels tabulated for predict-only steps

# Shared charging pads (docs/guide/pads.md, drone_energy/pads/).
pads:
  pads: 2                  # C, pads shared by the swarm
  charge_rate: 10.0        # r, % per step on a pad: a charge of a takes ceil(a / r) steps
  wait_mode: air           # queued drones hover (air, consuming hover_factor * D) or land (ground, consuming 0)
  hover_factor: 1.0        # consumption while hovering in the queue, fraction of D_t
  wait_cost: 5.0           # w, cost per step out of service (queued, or on a pad before take-off)
