#!/usr/bin/env bash
# Set up (first time), lint with ruff, and run the whole test suite.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check dspstudio tests benchmarks
exec .venv/bin/pytest "$@"
