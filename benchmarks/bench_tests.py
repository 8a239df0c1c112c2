"""Benchmark: the test suite's wall time under CI, this checkout against another (issue 22).

Each checkout runs the pytest part of its own ``scripts/test.sh`` (what ``.ci/run`` runs after
setup, ruff and mypy; with ``CI=true``) in its own ``.venv``, one after the other on the same
machine: the script itself where it can skip the rest and take a list of node ids
(``SARR_TEST_PYTEST_ONLY=1``, ``SARR_TEST_IDS=FILE``), else the pytest lines read from it. The
wall and CPU times (of pytest and all its children) are printed side by side. ``--same-tests`` runs here only the tests that the other checkout has too (by node id,
from ``pytest --collect-only``): the same suite measured before and after a change that also
added tests. ``--repeat N`` alternates the two N times (other first).

    python benchmarks/bench_tests.py --other /path/to/checkout/before [--same-tests] [--repeat 1]

Both checkouts need ``bash scripts/setup.sh --dev`` done (their ``.venv``) and ``../shared``
beside them for the tests that read it.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
_PYTEST_LINE = re.compile(r"^\s*(?:exec\s+)?\.venv/bin/python\s+-m\s+pytest\s+(.*?)\s*(?:\|\|.*)?$", re.M)


def pytest_commands(tree: Path) -> list[list[str]]:
    """The pytest runs of ``tree``'s ``scripts/test.sh`` without arguments (its CI command):
    each run's arguments. A script whose only pytest line passes ``"$@"`` gives that line
    without it; ``-q -rs`` where the script has no pytest line."""
    script = tree / "scripts" / "test.sh"
    lines = [shlex.split(m.group(1)) for m in _PYTEST_LINE.finditer(script.read_text())] if script.is_file() else []
    fixed = [args for args in lines if "$@" not in args]
    if fixed:
        return fixed
    return [[a for a in lines[0] if a != "$@"]] if lines else [["-q", "-rs"]]


_SUMMARY = re.compile(r"^\S.* (passed|failed|error|errors|no tests ran)\b.* in [0-9.]+s")


def runs_itself(tree: Path) -> bool:
    """Whether ``tree``'s ``scripts/test.sh`` can run just its pytest part on a list of node ids
    (``SARR_TEST_PYTEST_ONLY`` and ``SARR_TEST_IDS``): then it is run as it is."""
    script = tree / "scripts" / "test.sh"
    text = script.read_text() if script.is_file() else ""
    return "SARR_TEST_IDS" in text and "SARR_TEST_PYTEST_ONLY" in text


def _env() -> dict[str, str]:
    env = dict(os.environ, CI="true", PYOPENGL_PLATFORM="egl", MPLBACKEND="Agg")
    env.pop("PYTEST_ADDOPTS", None)
    return env


def collect_ids(tree: Path) -> list[str]:
    """Node ids of every test ``tree`` collects, in collection order."""
    out = subprocess.run(
        [str(tree / ".venv/bin/python"), "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider"],
        cwd=tree, env=_env(), capture_output=True, text=True, check=False,
    ).stdout
    return [line.strip() for line in out.splitlines() if "::" in line]


def run_suite(tree: Path, ids: list[str] | None) -> tuple[float, float, str]:
    """Run ``tree``'s CI pytest commands one after the other (each restricted to ``ids`` where
    given).

    Returns:
        ``(wall seconds, CPU seconds of the children, each run's last line joined by " | ")``.
    """
    summaries = []
    with tempfile.TemporaryDirectory() as tmp:
        listing = Path(tmp) / "ids.txt"
        if ids is not None:
            listing.write_text("\n".join(ids) + "\n")  # in collection order: a module's tests share its fixtures
        _clear_byte_code(tree)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        if runs_itself(tree):  # the script itself, as CI runs it (but setup, ruff and mypy)
            env = dict(_env(), SARR_TEST_PYTEST_ONLY="1", **({"SARR_TEST_IDS": str(listing)} if ids is not None else {}))
            proc = subprocess.run(["bash", "scripts/test.sh"], cwd=tree, env=env, capture_output=True, text=True, check=False)
            summaries = [line for line in proc.stdout.splitlines() if _SUMMARY.search(line)] or [f"(no summary; rc {proc.returncode})"]
        else:
            for run in pytest_commands(tree):
                args = [str(tree / ".venv/bin/python"), "-m", "pytest", *run, "-p", "no:cacheprovider"]
                if ids is not None:
                    args.append(f"@{listing}")
                proc = subprocess.run(args, cwd=tree, env=_env(), capture_output=True, text=True, check=False)
                lines = [line for line in proc.stdout.splitlines() if line.strip()]
                summaries.append(lines[-1] if lines else f"(no output; rc {proc.returncode})")
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, " | ".join(summaries)


def _clear_byte_code(tree: Path) -> None:
    """Remove the checkout's own ``__pycache__`` folders (not its ``.venv``'s): each run starts as
    CI's fresh clone does."""
    for cache in [p for top in ("sarr_viz", "tests", "apps", "benchmarks", "scripts") for p in (tree / top).rglob("__pycache__")]:
        shutil.rmtree(cache, ignore_errors=True)


def _load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--other", type=Path, required=True, help="the checkout to compare with (its own .venv)")
    ap.add_argument("--same-tests", action="store_true", help="here, run only the tests the other checkout has too")
    ap.add_argument("--repeat", type=int, default=1, help="alternate the two this many times (default 1)")
    args = ap.parse_args()
    other = args.other.resolve()
    for tree in (other, HERE):
        if not (tree / ".venv/bin/python").is_file():
            sys.exit(f"bench_tests: {tree}/.venv/bin/python not found (run bash scripts/setup.sh --dev there)")
    ids = None
    if args.same_tests:
        theirs, ours = collect_ids(other), collect_ids(HERE)
        known = set(theirs)
        ids = [i for i in ours if i in known]
        print(f"same tests: {len(ids)} of the other's {len(theirs)} node ids exist here (here: {len(ours)} in all)")
    for name, tree in (("other", other), ("here", HERE)):
        how = "SARR_TEST_PYTEST_ONLY=1 bash scripts/test.sh" if runs_itself(tree) else "; then ".join("pytest " + " ".join(run) for run in pytest_commands(tree))
        print(f"{name}: {tree}: {how}")
    runs = [("other", other, None), ("here", HERE, None)] + ([("here, same tests", HERE, ids)] if ids is not None else [])
    walls: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    for i in range(args.repeat):
        for name, tree, only in runs:
            load0 = _load()
            wall, cpu, last = run_suite(tree, only)
            walls[name].append(wall)
            print(f"run {i + 1} {name:16s} wall {wall:7.1f} s  CPU {cpu:7.1f} s  load {load0}->{_load()}  {last}", flush=True)
    base = min(walls["other"])
    for name, _, _ in runs[1:]:
        best = min(walls[name])
        print(f"{name} / other, best wall of each: {best / base:.2f} ({best:.0f} s / {base:.0f} s)")


if __name__ == "__main__":
    main()
