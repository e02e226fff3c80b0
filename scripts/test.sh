#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run the whole test suite: ruff, then pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
.venv/bin/ruff check .
# Multi-process ROS tests can lose a race on a loaded machine: a failing test is re-run
# up to twice and the summary counts the reruns (a deterministic failure still fails).
.venv/bin/python -m pytest -q -rfER --reruns 2 "$@"
