# charger_node parameters: every one, at its default. docs/guide/pads.md "charger_node" documents each.
# Generated from charger_node's PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand.
# ros2 run drone_energy charger_node --ros-args --params-file config/charger_node.yaml
/**:
  ros__parameters:
    # C, pads this node allocates
    pads: 2
    # priority (highest risk first) or fifo
    allocator: 'priority'
    # seconds a pad holder may stay silent before its pad is reclaimed
    lease_timeout: 5.0
    # seconds a queued drone may stay silent before its request is dropped
    request_timeout: 5.0
    # seconds between checks of the timeouts (and grants of freed pads)
    tick_period: 0.1
    # seconds between pads/status messages
    status_period: 1.0
    # YAML config whose model: section sets x_safe and the consumption law (default: embedded)
    config: ''
    # lockstep: grant in rounds, once all this many drones have reported the step (0: grant whenever a pad is
    # free)
    drones: 0
    # lockstep: seconds a round waits for missing drones (then they are not waited for until they report
    # again)
    round_timeout: 10.0
