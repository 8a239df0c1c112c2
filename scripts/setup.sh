#!/usr/bin/env bash
# Set up sarr-viz in ./.venv on a fresh machine.
#   bash scripts/setup.sh          # the explorer, figures and training (viser, pyrender, matplotlib, torch CPU)
#   bash scripts/setup.sh --dev    # everything: also the tests' tools and headless Chromium
# System packages (EGL for offscreen rendering, Chromium for browser tests) are installed with
# apt-get when run as root on Debian/Ubuntu; otherwise the script says what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
DEV=0
[ "${1:-}" = "--dev" ] && DEV=1

need_pkgs=(libegl1 libgl1 libegl-mesa0 libgles2 libglib2.0-0)
[ "$DEV" = 1 ] && need_pkgs+=(chromium)
missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${need_pkgs[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing system packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: warning: missing system packages ${missing[*]} (install them with apt-get as root)" >&2
  fi
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
# The CPU build of torch first (train, predict, compare need it): a plain `torch` requirement
# would pull a multi-GB CUDA build.  Where no torch can be had, the rest still installs and
# those commands say in one line how to get it.
.venv/bin/python -m pip install -q "torch==2.13.0" || .venv/bin/python -m pip install -q "torch>=2.1" \
  || echo "setup: warning: no torch installed: train, predict and compare need it (pip install torch)" >&2
if [ "$DEV" = 1 ]; then
  .venv/bin/python -m pip install -q -e ".[all]"
elif .venv/bin/python -c "import torch" >/dev/null 2>&1; then
  .venv/bin/python -m pip install -q -e ".[viz,train]"
else
  .venv/bin/python -m pip install -q -e ".[viz]"
fi
echo "setup: ready (.venv/bin/sarr-viz)"
