#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job on the embedded defaults:
# a simulated swarm mission over ROS 2 (sim_node, 10 belief_nodes in one process each,
# recorder_node), recorded under bags/. The drones fly the onboard objective, the
# risk-constrained table at eps 1e-3 (README "Safety"); every drone's cost is shown
# beside the paper objective's (dp) and the autopilot failsafe's on the same draws
# (offline), checked against the offline evaluator. Extra arguments go to `drone-energy swarm`.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
.venv/bin/drone-energy swarm --drones 10 --record-dir "bags/swarm_10_$(date -u +%Y%m%d-%H%M%S)" \
  --policy risk:0.001 --baseline dp --baseline failsafe:30 "$@"
