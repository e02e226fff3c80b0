# sim_node parameters: every one, at its default. docs/guide/runtime.md "sim_node parameters" documents each.
# Generated from sim_node's PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand.
# ros2 run drone_energy sim_node --ros-args --params-file config/sim_node.yaml
/**:
  ros__parameters:
    # number of drones; drone i lives in namespace <namespace_prefix><i>
    drones: 3
    # namespace prefix of the drones
    namespace_prefix: '/drone_'
    # seed of evaluate.draw; drone i is its episode i
    seed: 0
    # YAML file with a model: section (empty: the embedded defaults)
    config: ''
    # mission length in steps (0: the model horizon T)
    steps: 0
    # lockstep (advance when every drone has decided) or free (one step every 1/rate s)
    mode: 'lockstep'
    # steps per second in free mode
    rate: 10.0
    # seconds of header.stamp between steps (the belief_nodes' step_period)
    step_period: 1.0
    # stamp (s) of step 0; negative: the system time when the mission starts
    start_stamp: -1.0
    # lockstep: seconds to wait for a step's decisions before reporting stragglers
    step_timeout: 5.0
    # lockstep: when every drone still missing gave no decision for the previous step either, wait only this
    # many seconds (0: step_timeout)
    silent_timeout: 0.0
    # lockstep: re-send a step's reading to the silent drones once no decision has arrived for this many
    # seconds (0: never); then after twice as long each time, up to 4 x this
    resend_after: 0.5
    # seconds to wait for every belief_node (topics matched, reset service up)
    wait_for_nodes: 60.0
    # call each drone's reset_mission service before step 0 and after the last step (its watchdog then stops)
    reset_nodes: true
    # subscribers besides the belief_node (a recorder, a monitor) that every drone's battery_state and
    # true_level must have matched before step 0
    extra_subscribers: 0
    # the same for battery_state alone (-1: extra_subscribers)
    extra_battery_subscribers: -1
    # if set, step 0 also waits for a message (std_msgs/Empty) on this topic: a runner that starts the sim
    # beside the drones says when they are all heard (the swarm runner's monitor)
    start_topic: ''
    # write the mission result as JSON here (empty: print only)
    result_file: ''
    # at the end, seconds to wait until every reliable subscriber (a recorder) has acknowledged the last
    # true_level and battery_state (exiting drops unacknowledged samples)
    ack_timeout: 3.0
    # cells in series of the simulated pack (voltage field)
    ocv_cells: 4
    # open-circuit-voltage curve: charge points (%)
    ocv_percent: [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 100.0]
    # open-circuit-voltage curve: volts per cell
    ocv_cell_voltage: [3.27, 3.61, 3.69, 3.71, 3.73, 3.75, 3.77, 3.79, 3.8, 3.82, 3.84, 3.85, 3.87, 3.91, 3.95, 3.98, 4.02, 4.08, 4.11, 4.15, 4.2]
    # shared pads: batteries follow each drone's pad_mode (on a pad +r per step, no consumption; queued: hover
    # or none)
    pads: false
