# belief_node parameters: every one, at its default. docs/guide/runtime.md "belief_node parameters" documents
# each.
# Generated from belief_node's PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand.
# ros2 run drone_energy belief_node --ros-args -r __ns:=/drone_0 --params-file config/belief_node.yaml
# On a drone set after_horizon: stationary (the default keeps missions equal to the offline evaluator).
/**:
  ros__parameters:
    # YAML file with model: and solver: sections (empty: the embedded defaults)
    config: ''
    # policy spec: dp (solved at start-up), a table JSON file, static:LOW,HIGH, failsafe:PCT, actor:DIR; a new
    # value is loaded at run time and used from the next step [changeable at run time]
    policy: 'dp'
    # seconds of header.stamp per model step; step = round((stamp - start) / step_period)
    step_period: 1.0
    # stamp (s) of step 0; negative: the stamp of the first reading after start or reset
    mission_start: -1.0
    # a step with no reading by start + (step + miss_after) * step_period is taken predict-only (0: only when
    # a later reading arrives)
    miss_after: 1.5
    # consecutive predict-only steps that trigger the silence failsafe (charge to full) [changeable at run
    # time]
    silence_steps: 5
    # readings older than this many seconds on arrival are rejected as stale (0: no check)
    max_age: 0.0
    # a reading more than this many steps ahead is rejected (out_of_range stamp)
    max_gap_steps: 1000
    # a stamp more than this many step periods ahead of (behind) the stamp clock, as estimated from the
    # readings, is rejected as future_stamp (past_stamp); 0: no check (stamps only number the steps, e.g. a
    # replay faster than real time)
    max_lead_steps: 3.0
    # that many future_stamp (past_stamp) readings in a row that agree mean the stamp clock jumped: re-sync on
    # the last one
    resync_after: 3
    # most predict-only steps the watchdog takes at once; more overdue means the node clock jumped: re-sync
    max_catchup_steps: 10
    # from step T (the model horizon) on: policy (the policy goes on; a table uses its last row, as
    # evaluate.simulate does, so long missions equal the offline evaluator), stationary (the infinite-horizon
    # (s, S) of solve_stationary; static and failsafe policies go on unchanged; use this on a drone) or idle
    # (no more steps until reset_mission)
    after_horizon: 'policy'
    # eps: WARN (log and /diagnostics) when a step's P(level < x_safe) exceeds it; with policy dp the table is
    # solved under that per-step chance constraint (default 1e-3: the shipped onboard objective); 0: the
    # paper's objective with dp, and for a table the eps it records, else no warning. At run time only the
    # warning level changes (set policy to re-solve) [changeable at run time]
    max_risk: 0.001
    # QoS of the battery_state subscription: sensor_data (best effort) or default (reliable)
    battery_qos: 'sensor_data'
    # history depth of the battery_state subscription
    qos_depth: 10
    # cells in series, for the voltage fallback
    ocv_cells: 4
    # open-circuit-voltage curve: charge points (%), increasing
    ocv_percent: [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 100.0]
    # open-circuit-voltage curve: volts per cell at ocv_percent
    ocv_cell_voltage: [3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.8, 3.82, 3.84, 3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.2]
    # volts per cell beyond the curve's ends still accepted (clamped to 0 or 100 %)
    ocv_margin: 0.1
    # seconds between /diagnostics messages [changeable at run time]
    diagnostics_period: 1.0
    # share charging pads through charger_node (docs/guide/pads.md): ask for a pad when the policy wants a
    # charge, wait, charge at the config's pads.charge_rate, release; needs a threshold policy
    pad_client: false
    # pad client: seconds a queued drone waits for the charger's answer (real time: for its pads/status)
    # before its fallback (land on the waiting spot, keep asking)
    pad_timeout: 5.0
    # pad client: lockstep, wait for each step's grant round (a charger_node with drones: N, as drone-energy
    # swarm --pads runs it); false: real time, a grant applies from the next step
    pad_rounds: false
