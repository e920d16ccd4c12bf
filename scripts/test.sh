#!/usr/bin/env bash
# The whole test suite: lint, type check, the import layers (import-linter, see pyproject.toml), tests.
# Sets up .venv first (see setup.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check manipctl tests tools
.venv/bin/mypy manipctl
.venv/bin/lint-imports --no-cache
.venv/bin/python -m pytest "$@"
