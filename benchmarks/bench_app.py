"""Explorer speed: start-up to the ready line, server work per change, and what a browser user waits for.

Targets (issue 13): the ready line of ``sarr-viz serve`` in <= 3 s (whole process, item 6);
every control answers in a software-WebGL browser within 3 s on the 5 deg SO(3) grid
(373,248 poses, item 5); component and class changes stay under 50 ms of server work.
Issue 15.2 adds the sphere view to the same budget: switching to it and back, the in-plane
angle and a component change while it is shown (the hidden Euler box at so3@5 included).

    python benchmarks/bench_app.py                    # start-up and server work, this tree vs the baseline
    python benchmarks/bench_app.py --browser          # + headless Chromium at so3@5, this tree
    python benchmarks/bench_app.py --browser --baseline-browser   # + the same with the baseline code
    python benchmarks/bench_app.py --no-baseline --repeat 1 --overlay   # + the predictions overlay (issue 21.3)

The baseline is the tree at ``--baseline-rev`` (default: the last revision before these
changes), exported with ``git archive`` into a temporary folder and run side by side in
the same run (its server work in a subprocess importing it; rows it has no feature for are
left out).  "Server work" is the time inside the session call; cold = nothing cached for
that class/component.  Figures are medians over ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASELINE_REV = "0c14bac"  # before issues 11.5 and 15.2 (kappa classes only, the Euler box only)
SO3_CLASSES = ("tless:II", "itodd:VII", "CUBOID", "tless:V", "itodd:IX", "tless:IV", "CUB_XY", "itodd:II")
Row = tuple[str, float, str]


def _median_ms(xs: list[float]) -> float:
    return 1e3 * statistics.median(xs)


# --------------------------------------------------------------------------------------
# Start-up: whole process, to the ready line


def export_tree(rev: str, into: Path) -> Path:
    """The package at git revision ``rev``, exported (``git archive``) under ``into``."""
    into.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "sarr_viz", "assets"], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def _serve(tree: Path, args: list[str]) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree), PYOPENGL_PLATFORM="egl", MPLBACKEND="Agg")
    return subprocess.Popen(
        [sys.executable, "-m", "sarr_viz", "serve", "--port", "0", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=str(tree),
    )


def ready_seconds(tree: Path) -> float:
    """Seconds from starting ``python -m sarr_viz serve`` to its ready line."""
    t0 = time.perf_counter()
    proc = _serve(tree, ["--no-envmap"])
    line = proc.stdout.readline() if proc.stdout else ""
    took = time.perf_counter() - t0
    proc.send_signal(signal.SIGINT)
    proc.wait(60)
    if "ready" not in line:
        raise RuntimeError(f"no ready line from {tree}: {line!r} {proc.stderr.read() if proc.stderr else ''}")
    return took


def startup(repeat: int, baseline: Path | None) -> list[Row]:
    trees = [("this tree", ROOT)] + ([("baseline " + BASELINE_REV, baseline)] if baseline else [])
    times: dict[str, list[float]] = {name: [] for name, _ in trees}
    for _ in range(repeat):  # interleaved, so load changes hit both alike
        for name, tree in trees:
            times[name].append(ready_seconds(tree))
    rows = [(f"serve: ready line, {name}", _median_ms(ts), "whole process; target <= 3000 ms") for name, ts in times.items()]
    if baseline:
        a, b = statistics.median(times["this tree"]), statistics.median(times["baseline " + BASELINE_REV])
        rows.append(("serve: ready line, baseline / this tree", b / a, "ratio"))
    return rows


# --------------------------------------------------------------------------------------
# Server work per change (this tree)


def server_side(repeat: int) -> list[Row]:
    """Server work per change at so3@5 (the tree on ``sys.path``: this one, or the baseline
    in a subprocess); the sphere and group rows only where the tree has them."""
    from sarr_viz.app.server import ExplorerServer

    rows: list[Row] = []
    srv = ExplorerServer(port=0, environment_map=False)
    try:
        s = srv.headless_session(build_gui=False)
        m = s.model
        t0 = time.perf_counter()
        s.set_space("so3", 5.0)
        rows.append(("so3@5: switch space (new positions)", 1e3 * (time.perf_counter() - t0), f"{len(s.layout):,} poses, {len(s.euler.drawn if hasattr(s, 'euler') else s.view.drawn):,} sent"))
        rows += _component_and_class(s, m, repeat)
        rows.append(("so3@5: colour message", float(s.view.points.colors.nbytes) / 1e3, "kB (the drawn points only)"))
        if hasattr(s, "set_view"):
            rows += _groups_and_sphere(s, m, repeat)
    finally:
        srv.stop()
    return rows


def _component_and_class(s, m, repeat: int) -> list[Row]:
    comp, cls, cls_all = [], [], []
    for _ in range(repeat):
        m.rgb_cache.clear()
        for c in ("c_gamma", "s_alpha", "s_gamma"):
            s.set_component(c)
            comp.append(s.timings.last["component"])
    for _ in range(repeat):
        m.rgb_cache.clear()
        m.sarr_cache.clear()
        for c in SO3_CLASSES[1:] + SO3_CLASSES[:1]:
            s.set_class(c)
            cls.append(s.timings.last["class_colors"])
            cls_all.append(s.timings.last["class"])
    return [
        ("so3@5: component change (cold)", _median_ms(comp), "target < 50 ms"),
        ("so3@5: class change, colours (cold)", _median_ms(cls), "SARR of the drawn poses (numpy); target < 50 ms"),
        ("so3@5: class change, all updates", _median_ms(cls_all), "+ glyph mesh, planes"),
    ]


def _groups_and_sphere(s, m, repeat: int) -> list[Row]:
    """Groups without a kappa (harmonic colours), orbits and the sphere view, at so3@5."""
    rows: list[Row] = []
    grp, harm, sel = [], [], []
    for _ in range(repeat):
        m.rgb_cache.clear()
        m.harmonic_cache.clear()
        s.set_class("tless:II")
        s.set_class("group:T")
        grp.append(s.timings.last["class_colors"])
        m.rgb_cache.clear()
        for c in s.choice.components[1:4]:
            s.set_component(c)
            harm.append(s.timings.last["component"])
        t0 = time.perf_counter()
        s.set_class("group:I")
        s.select_glyph(7)
        sel.append(time.perf_counter() - t0)
        s.select(None)
    rows.append(("so3@5: class -> group T, colours (cold)", _median_ms(grp), "harmonic embedding of the drawn poses; target < 50 ms"))
    rows.append(("so3@5: harmonic component change (cold)", _median_ms(harm), "target < 50 ms"))
    rows.append(("so3@5: group I + select a glyph (60 ghosts, inset)", _median_ms(sel), "includes rendering the inset offscreen"))
    s.set_class("tless:II")
    t0 = time.perf_counter()
    s.set_view("sphere")
    rows.append(("so3@5: first switch to the sphere (builds it)", 1e3 * (time.perf_counter() - t0), f"{len(s.sphere.layout):,} directions, {len(s.sphere.glyph_index)} glyphs"))
    sw, psi, comp = [], [], []
    for k in range(repeat):
        t0 = time.perf_counter()
        s.set_view("euler")
        s.set_view("sphere")
        sw.append((time.perf_counter() - t0) / 2)
        s.set_psi(5.0 * (k + 1))
        psi.append(s.timings.last["psi"])
        m.rgb_cache.clear()
        for c in ("c_gamma", "s_alpha", "s_gamma"):
            s.set_component(c)
            comp.append(s.timings.last["component"])
    rows.append(("so3@5: switch view (kept nodes)", _median_ms(sw), "visibility only"))
    rows.append(("so3@5: sphere in-plane angle change", _median_ms(psi), "new poses, colours, glyph poses"))
    rows.append(("so3@5: component change in the sphere view (cold)", _median_ms(comp), "both views' colours (the Euler box's hidden); target < 50 ms"))
    return rows


def baseline_server_side(tree: Path, repeat: int) -> list[Row]:
    """:func:`server_side` run in a subprocess that imports the baseline tree."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYOPENGL_PLATFORM="egl", MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, __file__, "--server-only", "--repeat", str(repeat)], capture_output=True, text=True, env=env, cwd=str(tree), timeout=1800)
    if r.returncode != 0:
        raise RuntimeError(f"baseline server work failed: {r.stderr[-2000:]}")
    return [(f"{name} [baseline]", v, note) for name, v, note in json.loads(r.stdout.strip().splitlines()[-1])]


# --------------------------------------------------------------------------------------
# In the browser: every control at so3@5


def browser_controls(url: str, cap: float) -> list[tuple[str, float]]:
    """Seconds until each control's effect shows in headless Chromium (software WebGL),
    driving the page like a user; ``cap`` where it did not show within ``cap`` seconds."""
    from playwright.sync_api import sync_playwright

    from sarr_viz.app.screenshot import (
        VIEWPORT,
        canvas_changed,
        canvas_colours,
        canvas_image,
        choose,
        dismiss_notifications,
        launch_browser,
        open_folder,
    )

    def until(pred) -> float:
        t0 = time.monotonic()
        while not pred():
            if time.monotonic() - t0 > cap:
                return cap
            time.sleep(0.05)
        return time.monotonic() - t0

    def timed(page, steps) -> list[tuple[str, float]]:
        got = []
        for name, act, frac in steps:
            before = canvas_image(page)
            t0 = time.monotonic()
            act()
            until(lambda before=before, frac=frac: canvas_changed(before, canvas_image(page), frac))
            got.append((name, min(cap, time.monotonic() - t0)))
        return got

    out: list[tuple[str, float]] = []
    with sync_playwright() as p:
        browser = launch_browser(p)
        page = browser.new_page(viewport=VIEWPORT)
        page.set_default_timeout(cap * 1000)
        t0 = time.monotonic()
        page.goto(url)
        shots = [canvas_image(page)]

        def settled() -> bool:  # the grid is drawn and two frames 0.3 s apart agree
            time.sleep(0.3)
            shots.append(canvas_image(page))
            return canvas_colours(shots[-1]) > 60 and not canvas_changed(shots[-2], shots[-1], 0.001)

        until(settled)
        out.append(("page ready (grid drawn, canvas settled)", min(cap, time.monotonic() - t0)))
        dismiss_notifications(page)
        for folder in ("Scene view", "Grid and colours", "Glyphs and display", "Check (P2 / P4)"):
            open_folder(page, folder)  # closed by default (issue 21.4); a no-op on a tree without folders
        out += timed(page, [
            ("component -> c_alpha", lambda: choose(page, "Component", "c_alpha"), 0.01),
            ("class -> tless:IV", lambda: choose(page, "Class", "tless:IV"), 0.01),
            ("colormap -> viridis", lambda: choose(page, "Colormap", "viridis"), 0.01),
            ("points off", lambda: page.get_by_label("Points", exact=True).click(), 0.01),
            ("points on", lambda: page.get_by_label("Points", exact=True).click(), 0.01),
            ("glyph axes on", lambda: page.get_by_label("Glyph axes", exact=True).click(), 0.001),
        ])
        if page.get_by_label("Scene view", exact=True).count():  # this tree: groups and the sphere view
            out += timed(page, [
                ("class -> group:T (harmonic colours)", lambda: choose(page, "Class", "group:T"), 0.01),
                ("sphere view on (first: builds it)", lambda: choose(page, "Scene view", "Sphere"), 0.01),
                ("sphere: component change", lambda: choose(page, "Component", "h:l3 m0"), 0.01),
                ("sphere: in-plane angle typed", lambda: _type_psi(page, "40"), 0.01),
                ("Euler box again", lambda: choose(page, "Scene view", "Euler box"), 0.01),
                ("sphere view again (kept nodes)", lambda: choose(page, "Scene view", "Sphere"), 0.01),
                ("class -> tless:IV again (sphere shown)", lambda: choose(page, "Class", "tless:IV"), 0.01),
                ("Euler box (for the check)", lambda: choose(page, "Scene view", "Euler box"), 0.01),
            ])
        # Last: the check then runs in the background for seconds (5-20 s of CPU at so3@5).
        t0 = time.monotonic()
        page.get_by_label("Highlight violations", exact=True).click()
        until(lambda: page.get_by_text("running the P1").count() > 0 or page.get_by_text("violated at").count() > 0)
        out.append(("check on (panel answers)", min(cap, time.monotonic() - t0)))
        browser.close()
    return out


def _type_psi(page, value: str) -> None:
    box = page.locator("label", has_text="plane angle").first.locator("xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input[@inputmode='decimal']")
    box.fill(value)
    box.press("Enter")


def browser_side(cap: float, baseline: Path | None) -> list[Row]:
    rows: list[Row] = []
    trees = [("this tree", ROOT)] + ([("baseline", baseline)] if baseline else [])
    for name, tree in trees:
        proc = _serve(tree, ["--no-envmap", "--space", "so3", "--step", "5"])
        try:
            line = proc.stdout.readline() if proc.stdout else ""
            url = line.strip().rsplit(" ", 1)[-1]
            for what, sec in browser_controls(url, cap):
                rows.append((f"browser so3@5, {name}: {what}", 1e3 * sec, f"target <= 3000 ms{' (capped)' if sec >= cap else ''}"))
        finally:
            _stop(proc)
    return rows


def _stop(proc: subprocess.Popen) -> None:
    """Stop a server started by :func:`_serve` (Ctrl-C, then kill after 60 s)."""
    proc.send_signal(signal.SIGINT)
    try:
        proc.wait(60)
    except subprocess.TimeoutExpired:
        proc.kill()


# In the browser: the predictions overlay with Vidal et al.'s T-LESS file (issue 21.3)
REFERENCE = ROOT.parent / "shared" / "data" / "reference" / "tless"


def browser_overlay(cap: float) -> list[Row]:
    """Seconds from ticking "All instances in the view" to the overlay on the canvas (and its
    status line), Vidal et al.'s 6,423 T-LESS instances against the ground truth, default cap."""
    from playwright.sync_api import sync_playwright

    from sarr_viz.app.screenshot import (
        VIEWPORT,
        canvas_changed,
        canvas_colours,
        canvas_image,
        dismiss_notifications,
        launch_browser,
    )

    pred = REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv"
    if not pred.is_file():
        return [("browser overlay: Vidal's T-LESS file", float("nan"), f"skipped: {pred} not found")]
    proc = _serve(ROOT, ["--no-envmap", "--data-root", str(REFERENCE), "--gt", str(REFERENCE / "gt_tless-test.csv"), "--pred", str(pred), "--dataset", "tless"])
    rows: list[Row] = []
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        if "http" not in line:
            raise RuntimeError(f"the server did not start: {line!r} {proc.stderr.read() if proc.stderr else ''}")
        url = line.strip().rsplit(" ", 1)[-1]
        with sync_playwright() as p:
            browser = launch_browser(p)
            page = browser.new_page(viewport=VIEWPORT)
            page.set_default_timeout(cap * 1000)
            page.goto(url)
            t0 = time.monotonic()
            while canvas_colours(canvas_image(page)) <= 60 and time.monotonic() - t0 < cap:
                time.sleep(0.2)
            dismiss_notifications(page)
            page.get_by_role("tab", name="Predictions").click()
            while page.get_by_text("Sorted by e").count() == 0 and time.monotonic() - t0 < cap:
                time.sleep(0.2)
            time.sleep(1.0)
            before = canvas_image(page)
            t1 = time.monotonic()
            page.get_by_label("All instances in the view").click()
            while not canvas_changed(before, canvas_image(page), 0.002) and time.monotonic() - t1 < cap:
                time.sleep(0.05)
            drawn = time.monotonic() - t1
            status = page.get_by_text("showing 2,000 of").count() > 0
            rows.append(("browser T, all instances (Vidal, 6,423; cap 2,000)", 1e3 * min(cap, drawn),
                         f"target <= 3000 ms{' (capped)' if drawn >= cap else ''}; status line {'shown' if status else 'missing'}"))
            browser.close()
    finally:
        _stop(proc)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline-rev", default=BASELINE_REV, help="git revision to compare with (exported with git archive)")
    ap.add_argument("--no-baseline", action="store_true", help="time this tree only")
    ap.add_argument("--browser", action="store_true", help="also time headless Chromium at so3@5 (needs /usr/bin/chromium)")
    ap.add_argument("--overlay", action="store_true", help="also time the predictions overlay in headless Chromium (Vidal's T-LESS file in ../shared)")
    ap.add_argument("--baseline-browser", action="store_true", help="also drive the baseline in the browser (minutes: it freezes)")
    ap.add_argument("--cap", type=float, default=150.0, help="seconds after which a browser step counts as not answering")
    ap.add_argument("--server-only", action="store_true", help=argparse.SUPPRESS)  # the baseline's server work, as JSON
    args = ap.parse_args()
    if args.server_only:
        print(json.dumps(server_side(args.repeat)))
        return
    with tempfile.TemporaryDirectory(prefix="sarr-viz-baseline-") as tmp:
        baseline = None if args.no_baseline else export_tree(args.baseline_rev, Path(tmp))
        rows = startup(args.repeat, baseline)
        rows += server_side(args.repeat)
        if baseline is not None:
            rows += baseline_server_side(baseline, args.repeat)
        if args.browser:
            rows += browser_side(args.cap, baseline if args.baseline_browser else None)
        if args.overlay:
            rows += browser_overlay(args.cap)
    load = os.getloadavg()[0]
    w = max(len(r[0]) for r in rows)
    print(f"load average {load:.1f} on {os.cpu_count()} cores")
    print(f"{'measurement':<{w}}  {'median':>10}  note")
    for name, v, note in rows:
        print(f"{name:<{w}}  {v:>10.2f}  {note}")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
