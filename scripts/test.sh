#!/usr/bin/env bash
# Set up everything (see scripts/setup.sh --dev), lint and type-check, then run the whole test suite.
# With no arguments the suite runs in two parts: every test but the real-browser ones in one
# pytest-xdist worker per core (each test file on one worker, so its module fixtures, e.g. one
# trained model, are made once), then the browser tests alone in one process (their software
# WebGL draws on the CPU, and they wait for what the canvas shows: sharing the two cores with
# another worker made them time out; a browser test that fails is run again, at most twice, as
# software WebGL's timing still varies: a real failure fails every time). Arguments run one plain
# pytest with them instead, e.g. `bash scripts/test.sh -m "not browser"` or `... -n 2 tests/x.py`.
# SARR_TEST_PYTEST_ONLY=1 skips setup, ruff and mypy (benchmarks/bench_tests.py times the rest).
# With CI set (.ci/run sets CI=true), a skipped test marked `required` fails the run.
set -euo pipefail
cd "$(dirname "$0")/.."
export PYOPENGL_PLATFORM=egl MPLBACKEND=Agg
# Byte-code caches on (some machines set PYTHONDONTWRITEBYTECODE): without them every pytest
# process rewrites the asserts of all test modules again (~5 s) and every CLI subprocess a test
# starts compiles sarr_viz again (~0.2 s).
unset PYTHONDONTWRITEBYTECODE
if [ "${SARR_TEST_PYTEST_ONLY:-0}" != 1 ]; then
  bash scripts/setup.sh --dev
  echo "test: ruff (lint, import order, complexity) on sarr_viz, tests, apps, benchmarks, scripts"
  .venv/bin/ruff check sarr_viz tests apps benchmarks scripts
  echo "test: mypy on sarr_viz"
  .venv/bin/mypy
fi
if [ "$#" -gt 0 ]; then
  exec .venv/bin/python -m pytest -q -rs "$@"
fi
# Only the files that hold browser tests are collected for them (collecting all takes ~9 s).
mapfile -t browser_files < <(grep -l -E "mark\.browser" tests/test_*.py)
select=() browser_select=("${browser_files[@]}")
# SARR_TEST_IDS=FILE runs only the node ids listed in FILE (benchmarks/bench_tests.py --same-tests).
if [ -n "${SARR_TEST_IDS:-}" ]; then
  browser_ids="$(mktemp)"
  trap 'rm -f "$browser_ids"' EXIT
  grep -F -f <(printf '%s::\n' "${browser_files[@]}") "$SARR_TEST_IDS" > "$browser_ids" || true
  select=("@$SARR_TEST_IDS") browser_select=()
  if [ -s "$browser_ids" ]; then browser_select=("@$browser_ids"); fi
fi
echo "test: pytest, all but the browser tests, one worker per core"
rc=0
.venv/bin/python -m pytest -q -rs -n auto --dist loadfile -m "not browser" "${select[@]}" || rc=$?
if [ "${#browser_select[@]}" -gt 0 ]; then
  echo "test: pytest, the browser tests"
  .venv/bin/python -m pytest -q -rsR -m browser --reruns 2 --reruns-delay 2 "${browser_select[@]}" || rc=$((rc ? rc : $?))
fi
exit "$rc"
