#!/usr/bin/env bash
# Set up (first time), lint with ruff, and run the whole test suite on DSP_TEST_WORKERS
# processes (pytest-xdist; 2 by default, 0 runs it in this one).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/ruff check dspstudio tests benchmarks
exec .venv/bin/pytest -n "${DSP_TEST_WORKERS:-2}" "$@"
