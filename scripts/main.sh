#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the main job on the embedded defaults.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
.venv/bin/drone-energy solve
.venv/bin/drone-energy evaluate --policy dp --against failsafe:30 --episodes 100000 --seed 1
