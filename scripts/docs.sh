#!/usr/bin/env bash
# Build the documentation site (MkDocs, strict: any warning fails) into site/, after
# scripts/setup.sh. `scripts/docs.sh --serve` previews it at http://127.0.0.1:8000 instead;
# other arguments go to `mkdocs build` (e.g. `-d DIR`).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
export AMENT_PREFIX_PATH="$PWD/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export NO_MKDOCS_2_WARNING=1  # mkdocs-material's banner about its successor, printed at every build
if [ "${1:-}" = "--serve" ]; then
  shift
  exec .venv/bin/mkdocs serve --strict "$@"
fi
exec .venv/bin/mkdocs build --strict "$@"
