#!/usr/bin/env bash
# The demo: set up .venv, check the task file (with the kinematic dry run), then run the SO-101 pick and place
# in simulation; the MCAP log path is printed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/manipctl validate --deep tasks/pick_cube.yaml
.venv/bin/manipctl run tasks/pick_cube.yaml
