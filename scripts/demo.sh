#!/usr/bin/env bash
# The demo: set up .venv, check the task file, then run the SO-101 pick-and-place.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/manipctl validate tasks/pick_cube.yaml
if .venv/bin/manipctl run --help >/dev/null 2>&1; then
  .venv/bin/manipctl run tasks/pick_cube.yaml
fi
