#!/usr/bin/env bash
# Set up (first time) and run `dspstudio demo` on the built-in demo product.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/dspstudio demo "$@"
