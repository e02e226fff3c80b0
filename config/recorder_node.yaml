# recorder_node parameters: every one, at its default. docs/guide/recording.md "recorder_node" documents each.
# Generated from recorder_node's PARAMETERS by `python -m drone_energy.nodes.params_files`: do not edit by hand.
# ros2 run drone_energy recorder_node --ros-args --params-file config/recorder_node.yaml
/**:
  ros__parameters:
    # bag directory to create (default: mission_<UTC time> in the working directory)
    output: ''
    # topic name patterns to record (shell globs: * matches within and across names)
    topics: ['/drone_*/battery_state', '/drone_*/recharge_cmd', '/drone_*/belief', '/drone_*/true_level', '/diagnostics']
    # topic name patterns never recorded
    exclude: ['']
    # seconds between looks at the ROS graph for new matching topics
    poll_period: 0.5
    # seconds between chunk flushes (fsync): the most a kill -9 can lose
    flush_period: 0.5
    # bytes of messages per MCAP chunk before it is written
    chunk_size: 262144
    # chunk compression: zstd, lz4 or none
    compression: 'zstd'
    # bytes per .mcap file before a new one is started (0: no split)
    max_bag_size: 0
    # seconds per .mcap file before a new one is started (0: no split)
    max_bag_duration: 0.0
    # MiB that must be free on the output file system at start
    min_free_mb: 16
    # subscription queue depth (keep-last) per topic
    queue_depth: 1000
    # subscribe at start, before any publisher exists, to the runtime topics of drones 0..N-1 (and
    # /diagnostics) that match `topics`, so that no first message is missed
    expect_drones: 0
    # namespace prefix of the drones, for expect_drones
    namespace_prefix: '/drone_'
    # JSON file rewritten whenever a subscription gets matched: {output, matched, waiting} (empty: none); wait
    # on it before starting a mission
    status_file: ''
