#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite: ruff, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
.venv/bin/ruff check .
# Parallel: $DRONE_ENERGY_TEST_WORKERS pytest-xdist workers (default 3; 0 runs in this process), each a
# pytest process with a ROS domain of its own (test/conftest.py). Most tests wait on child processes, so 3
# workers pay on CI's 2 cores. A test module stays on one worker (--dist loadgroup, conftest's groups and
# SPLIT), the longest start first (--no-loadscope-reorder keeps conftest's order).
# A test runs once: only tests marked flaky_ros (a DDS discovery or machine race, reason on the marker) are
# re-run; the summary's "reruns:" line names each.
workers=${DRONE_ENERGY_TEST_WORKERS:-3}
dist=()
if [ "$workers" != 0 ]; then
  dist=(-n "$workers" --dist loadgroup --no-loadscope-reorder)
fi
.venv/bin/python -m pytest -q -rfER --durations=15 "${dist[@]}" "$@"
