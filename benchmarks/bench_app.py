"""Explorer speed: server work per GUI change, and (``--browser``) what a user waits for.

Targets (issue 5): changing the component or the class on the 5 deg SO(3) grid (373,248
poses) recomputes and sends only the colours in under 50 ms of server work; on ``T`` the
change is visible in the browser in under 1 s; the page is ready in under 5 s with
software WebGL.

    python benchmarks/bench_app.py              # server-side figures (about 20 s)
    python benchmarks/bench_app.py --browser    # plus headless Chromium timings (about 40 s)

"Server work" is the time inside the session call: SARR of every grid pose (when not
cached), the colormap, and queueing the colour update; ``wire`` is viser's encoding of that
one message for the websocket.  Cold = nothing cached for that class/component; warm =
switching back to something seen before.  Figures are medians over ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

SO3_CLASSES = ("tless:II", "itodd:VII", "CUBOID", "tless:V", "itodd:IX", "tless:IV", "CUB_XY", "itodd:II")


def _median_ms(xs: list[float]) -> float:
    return 1e3 * statistics.median(xs)


def _wire_ms(session) -> float:
    """Encode the colour update the way viser's websocket producer does (msgpack + buffers)."""
    import msgspec.msgpack
    from viser import _messages

    msg = _messages.SceneNodeUpdateMessage(session.view.points.name, {"colors": session.view.points.colors.copy()})
    t0 = time.perf_counter()
    bufs: list = []
    d = msg.as_serializable_dict(bufs)
    inner = msgspec.msgpack.encode({"messages": (d,), "binaryBufferLengths": tuple(b.nbytes for b in bufs)})
    b"".join([inner, *bufs])
    return 1e3 * (time.perf_counter() - t0)


def server_side(repeat: int) -> list[tuple[str, float, str]]:
    from sarr_viz.app.server import ExplorerServer
    from sarr_viz.grids import so3_grid
    from sarr_viz.sarr import forward_from_euler

    rows: list[tuple[str, float, str]] = []
    srv = ExplorerServer(port=0, environment_map=False)
    try:
        s = srv.headless_session()
        m = s.model
        # --- T (1,296 poses)
        comp_T = []
        for _ in range(repeat):
            m.rgb_cache.clear()
            for comp in ("c_gamma", "s_gamma"):
                s.set_component(comp)
                comp_T.append(s.timings.last["component"])
        rows.append(("T: component change (cold)", _median_ms(comp_T), "1,296 poses"))
        cls_T = []
        for _ in range(repeat):
            m.rgb_cache.clear()
            m.sarr_cache.clear()
            for c in ("tless:IV", "tless:II"):
                s.set_class(c)
                cls_T.append(s.timings.last["class_colors"])
        rows.append(("T: class change, colours (cold)", _median_ms(cls_T), "1,296 poses"))

        # --- SO(3) at 5 deg (373,248 poses)
        t0 = time.perf_counter()
        s.set_space("so3", 5.0)
        rows.append(("so3@5: switch space (new positions)", 1e3 * (time.perf_counter() - t0), f"{len(s.layout):,} poses, sent once"))
        comp, comp_warm = [], []
        for _ in range(repeat):
            m.rgb_cache.clear()
            for c in ("c_gamma", "s_alpha", "s_gamma"):
                s.set_component(c)
                comp.append(s.timings.last["component"])
            for c in ("c_gamma", "s_gamma"):
                s.set_component(c)
                comp_warm.append(s.timings.last["component"])
        rows.append(("so3@5: component change (cold)", _median_ms(comp), "target < 50 ms"))
        rows.append(("so3@5: component change (warm)", _median_ms(comp_warm), "cached colours"))
        cls, cls_all = [], []
        for i in range(repeat):
            m.rgb_cache.clear()
            m.sarr_cache.clear()
            for c in SO3_CLASSES[1:] + SO3_CLASSES[:1]:
                s.set_class(c)
                cls.append(s.timings.last["class_colors"])
                cls_all.append(s.timings.last["class"])
        rows.append(("so3@5: class change, colours (cold)", _median_ms(cls), "target < 50 ms"))
        rows.append(("so3@5: class change, all updates", _median_ms(cls_all), "+ glyph mesh, planes"))
        warm = []
        for _ in range(repeat):
            for c in ("itodd:VII", "tless:II"):
                s.set_class(c)
                warm.append(s.timings.last["class_colors"])
        rows.append(("so3@5: class change (warm)", _median_ms(warm), "cached"))
        rows.append(("so3@5: wire encoding of the colours", statistics.median(_wire_ms(s) for _ in range(repeat)), f"{s.view.points.colors.nbytes / 1e6:.1f} MB"))

        # --- side by side: the grid SARR in the app (torch float32) vs plain numpy float64
        g = so3_grid(5.0)
        e32 = m._euler32("so3", 5.0)
        from sarr_viz.app.session import _torch_single_thread

        t_app, t_np = [], []
        for i in range(repeat):
            k = (1.0, 1.0, float(3 + i))
            t0 = time.perf_counter()
            with _torch_single_thread(e32):
                forward_from_euler(e32, k)
            t_app.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            forward_from_euler(g.euler, k)
            t_np.append(time.perf_counter() - t0)
        a, b = _median_ms(t_app), _median_ms(t_np)
        rows.append(("so3@5: SARR of all poses, app path", a, "torch float32, 1 thread" if hasattr(e32, "numpy") else "numpy"))
        rows.append(("so3@5: SARR of all poses, numpy float64", b, f"ratio {b / a:.1f}x"))
    finally:
        srv.stop()
    return rows


def browser_side(repeat: int) -> list[tuple[str, float, str]]:
    import io

    import imageio.v3 as iio
    from playwright.sync_api import sync_playwright

    from sarr_viz.app.server import ExplorerServer

    args = ["--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"]

    def shot(page) -> np.ndarray:
        return iio.imread(io.BytesIO(page.screenshot()), extension=".png")[:, :860, :3]

    def colours(img: np.ndarray) -> int:
        q = (img // 8).reshape(-1, 3).astype(np.int32)
        return len(np.unique(q[:, 0] * 1024 + q[:, 1] * 32 + q[:, 2]))

    rows = []
    srv = ExplorerServer(port=0, environment_map=False)
    ready, visible, shots = [], [], []
    try:
        with sync_playwright() as p:
            b = p.chromium.launch(executable_path="/usr/bin/chromium", args=args)
            for _ in range(repeat):
                page = b.new_page(viewport={"width": 1280, "height": 800})
                t0 = time.perf_counter()
                page.goto(srv.url)
                (s,) = srv.wait_for_session(60)
                while colours(shot(page)) <= 60:
                    pass
                ready.append(time.perf_counter() - t0)
                for target in ("tless:IV", "tless:II"):
                    before = shot(page)
                    t0 = time.perf_counter()
                    s.set_class(target)
                    while float(np.mean(np.any(np.abs(shot(page).astype(int) - before.astype(int)) > 40, axis=2))) < 0.03:
                        if time.perf_counter() - t0 > 20:
                            break
                    visible.append(time.perf_counter() - t0)
                for _ in range(3):
                    t0 = time.perf_counter()
                    shot(page)
                    shots.append(time.perf_counter() - t0)
                page.close()
                time.sleep(0.5)
            b.close()
    finally:
        srv.stop()
    rows.append(("browser: page ready (grid rendered)", _median_ms(ready), "target < 5000 ms, software WebGL"))
    rows.append(("browser: T class change visible", _median_ms(visible), "target < 1000 ms; includes the polling screenshot"))
    rows.append(("browser: one screenshot (polling cost)", _median_ms(shots), "upper bound of the polling delay"))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--browser", action="store_true", help="also time a headless Chromium (needs /usr/bin/chromium)")
    args = ap.parse_args()
    rows = server_side(args.repeat)
    if args.browser:
        rows += browser_side(max(2, args.repeat // 2))
    w = max(len(r[0]) for r in rows)
    print(f"{'measurement':<{w}}  {'median ms':>10}  note")
    for name, ms, note in rows:
        print(f"{name:<{w}}  {ms:>10.1f}  {note}")


if __name__ == "__main__":
    main()
