#!/usr/bin/env bash
# Create .venv/ in the checkout and install drone_energy with every dependency (tests and docs too).
# Idempotent: skips the install when setup.py has not changed since the last one.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.drone_energy-installed
want=$(sha256sum setup.py setup.cfg package.xml | sha256sum | cut -c1-16)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  .venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v "^WARNING: Location" || true
  # torch==2.13.0 resolves to the CPU wheel on this machine's disk.
  .venv/bin/python -m pip install -q -e '.[test,docs]' 2>&1 | grep -v "^WARNING: Location" || true
  .venv/bin/python -c "import drone_energy, rclpy, torch" || { echo "setup: install failed" >&2; exit 1; }
  echo "$want" > "$stamp"
fi
# `ros2 run` layout for the venv (lib/drone_energy/<exe>, ament index): cheap and idempotent.
.venv/bin/python -m drone_energy.ros_layout >/dev/null
