"""Screenshots of the explorer in headless Chromium (for the README and the browser tests).

    python -m sarr_viz.app.screenshot docs/img/explorer.png
    python -m sarr_viz.app.screenshot docs/img/explorer_sphere.png --view sphere --class group:O --psi 30

Starts the explorer on a free port (environment map off: software WebGL), opens it in the
system Chromium through Playwright, waits until the grid is drawn, selects one glyph (on the
sphere: the direction facing the camera) so the inspect markers and the orbit show, and
writes the PNG atomically.
"""

from __future__ import annotations

import argparse
import io
import os
import sys
import time
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np

from ..errors import InputError
from ..io.atomic import atomic_path
from .choice import orbit_elements
from .server import ExplorerServer, initial_settings
from .sphere import sphere_camera

__all__ = [
    "CHROMIUM",
    "CHROMIUM_ARGS",
    "launch_browser",
    "canvas_image",
    "canvas_colours",
    "canvas_changed",
    "wait_until",
    "wait_until_drawn",
    "choose",
    "open_folder",
    "take_screenshot",
]

CHROMIUM = os.environ.get("SARR_VIZ_CHROMIUM", "/usr/bin/chromium")
# Software WebGL (SwiftShader) in a sandbox-less container, no background traffic.
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
VIEWPORT = {"width": 1280, "height": 800}
PANEL_LEFT = 860  # the control panel covers x >= ~880 px at 1280 px width


def launch_browser(playwright: Any) -> Any:
    """Chromium through Playwright, pointing at the system binary (it cannot download its own)."""
    if not Path(CHROMIUM).exists():
        raise InputError(f"{CHROMIUM} not found: install Debian's chromium package or set SARR_VIZ_CHROMIUM")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))


def canvas_image(page: Any) -> np.ndarray:
    """The part of the page left of the control panel, ``(H, W, 3)`` uint8."""
    return iio.imread(io.BytesIO(page.screenshot()), extension=".png")[:, :PANEL_LEFT, :3]


def canvas_colours(img: np.ndarray) -> int:
    """Distinct colours (5 bits per channel) in an image: a drawn grid has hundreds."""
    q = (np.asarray(img) // 8).reshape(-1, 3).astype(np.int32)
    return int(len(np.unique(q[:, 0] * 1024 + q[:, 1] * 32 + q[:, 2])))


def canvas_changed(before: np.ndarray, after: np.ndarray, frac: float = 0.01, threshold: int = 40) -> bool:
    """Whether more than ``frac`` of the canvas pixels moved by more than ``threshold`` in a channel."""
    diff = np.abs(after.astype(np.int16) - before.astype(np.int16)).max(axis=2) > threshold
    return float(diff.mean()) > frac


def wait_until(pred: Any, timeout: float, what: str, interval: float = 0.1) -> float:
    """Poll ``pred()`` until it is true; returns the seconds waited (TimeoutError after ``timeout``)."""
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(interval)
    return time.monotonic() - t0


def choose(page: Any, label: str, option: str) -> None:
    """Pick ``option`` in the panel's dropdown labelled ``label`` (as a user would)."""
    page.get_by_label(label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()


def open_folder(page: Any, title: str) -> None:
    """Open the panel's folder titled ``title`` (a click on its header) unless it is open already."""
    header = page.locator(f"xpath=//div[contains(@class,'mantine-Paper-root')][text()[normalize-space()='{title}']]").first
    if header.locator("svg.tabler-icon-chevron-down").count():
        header.click()
        header.locator("svg.tabler-icon-chevron-up").wait_for(timeout=5000)


def wait_until_drawn(page: Any, timeout: float = 60.0, min_colours: int = 60) -> float:
    """Block until the canvas shows the coloured grid; returns the seconds waited."""
    t0 = time.monotonic()
    while canvas_colours(canvas_image(page)) <= min_colours:
        if time.monotonic() - t0 > timeout:
            raise TimeoutError(f"the grid was not drawn within {timeout:.0f} s")
        time.sleep(0.2)
    return time.monotonic() - t0


def dismiss_notifications(page: Any) -> None:
    """Close viser's toasts (e.g. "Software WebGL rendering detected")."""
    for button in page.locator(".mantine-Notification-root button").all():
        try:
            button.click(timeout=1000)
        except Exception:
            pass


def _select_for_picture(session: Any) -> None:
    """Select a pose worth showing: a glyph in the lower half of the Euler box with its
    canonic twin in view, or on the sphere the direction facing the default camera."""
    if session.settings.view == "sphere":
        session.select_direction(_direction_for_picture(session))
        return
    lay = session.layout
    idx = session.euler.glyph_index
    if len(idx):
        pick = idx[np.argmin(np.abs(lay.angles_deg[idx, 2] - 250.0) + np.abs(lay.angles_deg[idx, 0] - 25.0))]
        session.select(int(pick))


def _direction_for_picture(session: Any) -> int:
    """The sphere direction whose pose's orbit shows best from the camera: the most orbit
    directions well on the front (cosine to the camera above 0.35), then the largest mean cosine."""
    sph = session.sphere
    pose = sphere_camera(sph.layout)  # where the view puts the camera (the client may not have reported it yet)
    c = np.asarray(pose.position) - np.asarray(pose.look_at)
    c = c / np.linalg.norm(c)
    G = orbit_elements(session.choice.group)
    front = np.flatnonzero(sph.layout.directions @ c > 0.5)
    d = np.einsum("nij,gjk,k->ngi", sph.poses[front], G, sph.a) @ c  # (n, |G|) cosines of the orbit directions
    score = (d > 0.35).sum(axis=1) + np.where(d > 0.35, d, 0.0).mean(axis=1)
    return int(front[np.argmax(score)])


def take_screenshot(path: str | os.PathLike, sym: str = "tless:II", select: bool = True, view: str = "euler", psi: float = 0.0) -> Path:
    """Render the explorer's first view (``view``: the Euler box or the sphere at in-plane
    angle ``psi`` degrees) to ``path`` (PNG, written atomically)."""
    from playwright.sync_api import sync_playwright

    out = Path(path)
    settings = initial_settings(sym, view=view).with_(psi=float(psi) % 360.0)
    server = ExplorerServer(port=0, environment_map=False, settings=settings)
    try:
        with sync_playwright() as p:
            browser = launch_browser(p)
            try:
                page = browser.new_page(viewport=VIEWPORT)
                page.goto(server.url)
                (session,) = server.wait_for_session(60)
                wait_until_drawn(page)
                if select:
                    _select_for_picture(session)
                dismiss_notifications(page)
                time.sleep(2.0)
                with atomic_path(out) as tmp:
                    page.screenshot(path=str(tmp))
            finally:
                browser.close()
    finally:
        server.stop()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sarr_viz.app.screenshot", description=__doc__.splitlines()[0])
    ap.add_argument("out", help="PNG to write, e.g. docs/img/explorer.png")
    ap.add_argument("--class", dest="sym", default="tless:II", help="a class, kappa or group:SPEC")
    ap.add_argument("--view", choices=("euler", "sphere"), default="euler")
    ap.add_argument("--psi", type=float, default=0.0, help="the sphere's in-plane angle (degrees)")
    args = ap.parse_args(argv)
    try:
        print(take_screenshot(args.out, args.sym, view=args.view, psi=args.psi))
    except InputError as exc:
        print(f"screenshot: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

