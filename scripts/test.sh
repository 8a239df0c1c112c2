#!/usr/bin/env bash
# Set up everything (see scripts/setup.sh --dev) and run the whole test suite.
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -m "not browser"`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --dev
export PYOPENGL_PLATFORM=egl MPLBACKEND=Agg
exec .venv/bin/python -m pytest -q -rs "$@"
