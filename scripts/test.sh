#!/usr/bin/env bash
# Set up everything (see scripts/setup.sh --dev), lint and type-check, then run the whole test suite.
# Extra arguments go to pytest, e.g. `bash scripts/test.sh -m "not browser"`.
# With CI set (.ci/run sets CI=true), a skipped test marked `required` fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --dev
export PYOPENGL_PLATFORM=egl MPLBACKEND=Agg
echo "test: ruff (lint, import order, complexity) on sarr_viz, tests, apps, benchmarks, scripts"
.venv/bin/ruff check sarr_viz tests apps benchmarks scripts
echo "test: mypy on sarr_viz"
.venv/bin/mypy
exec .venv/bin/python -m pytest -q -rs "$@"
