"""The explorer in a real browser: headless Chromium (software WebGL) through Playwright.

One server and one browser serve the whole module (start-up dominates the run time).
Each test drives the page like a user (dropdown, mouse click) and checks both what the
Python side holds (the client's session) and what the canvas shows (pixel colours).
"""

from __future__ import annotations

import io
import socket
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

from sarr_viz.app.screenshot import CHROMIUM, PANEL_LEFT, VIEWPORT as VIEW
from sarr_viz.app.screenshot import canvas_colours as _n_colours
from sarr_viz.app.screenshot import canvas_image as _shot
from sarr_viz.app.screenshot import launch_browser


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait(pred, timeout: float, what: str, interval: float = 0.1):
    deadline = time.monotonic() + timeout
    while True:
        out = pred()
        if out:
            return out
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(interval)


def _project(camera, points: np.ndarray) -> np.ndarray:
    """Pixel coordinates of scene points in the client's view (pinhole, vertical fov)."""
    pos = np.asarray(camera.position, float)
    f = np.asarray(camera.look_at, float) - pos
    f /= np.linalg.norm(f)
    up = np.asarray(camera.up_direction, float)
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    v = np.asarray(points, float) - pos
    x, y, z = v @ r, v @ u, v @ f
    t = np.tan(camera.fov / 2)
    w, h = camera.image_width, camera.image_height
    px = (x / (z * t * w / h) + 1) / 2 * w
    py = (1 - y / (z * t)) / 2 * h
    return np.stack([px, py], axis=1)


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = launch_browser(p)
        yield b
        b.close()


@pytest.fixture(scope="module")
def explorer():
    from sarr_viz.app.server import ExplorerServer

    server = ExplorerServer(port=_free_port(), environment_map=False)
    yield server
    server.stop()


@pytest.fixture(scope="module")
def page_and_session(explorer, browser):
    page = browser.new_page(viewport=VIEW)
    t0 = time.monotonic()
    page.goto(explorer.url)
    (session,) = explorer.wait_for_session(timeout=60)
    # Ready = the point cloud is in the Python scene and the canvas shows its colours.
    assert session.view.points is not None and len(session.layout) == 1296
    _wait(lambda: _n_colours(_shot(page)) > 60, 30, "the coloured grid on the canvas", 0.3)
    ready = time.monotonic() - t0
    print(f"\npage ready (grid rendered, software WebGL) after {ready:.1f} s")
    yield page, session, ready
    page.close()


def test_page_shows_coloured_grid_and_glyphs(page_and_session, tmp_path):
    page, session, ready = page_and_session
    assert ready < 30
    img = _shot(page)
    assert _n_colours(img) > 60
    # The default view: T-LESS class II on T, coloured by s_gamma, with glyphs.
    assert session.settings.sym == "tless:II" and session.settings.space == "T"
    assert len(session.view.glyph_index) > 50
    # The panel shows the session's choices.
    assert page.get_by_label("Class").input_value() == "tless:II"
    assert page.get_by_label("Component").input_value() == "s_gamma"
    import imageio.v3 as iio

    iio.imwrite(tmp_path / "explorer.png", iio.imread(io.BytesIO(page.screenshot()), extension=".png"))
    assert (tmp_path / "explorer.png").stat().st_size > 10_000


def test_class_dropdown_changes_state_and_canvas(page_and_session):
    page, session, _ = page_and_session
    before_rgb = session.view.points.colors.copy()
    before = _shot(page)
    t0 = time.monotonic()
    page.get_by_label("Class").click()
    page.get_by_role("option", name="tless:IV", exact=True).click()
    _wait(lambda: session.settings.sym == "tless:IV", 10, "the session to switch to tless:IV")
    # Class IV is continuous about z: s_gamma = sin(0 * gamma) = 0 everywhere, one colour.
    rgb = session.view.points.colors
    assert len(np.unique(rgb, axis=0)) == 1 and len(np.unique(before_rgb, axis=0)) > 10

    def changed() -> bool:
        now = _shot(page)
        return float(np.mean(np.any(np.abs(now.astype(int) - before.astype(int)) > 40, axis=2))) > 0.03

    _wait(changed, 15, "the canvas colours to change", 0.2)
    print(f"\nclass change visible on the canvas after {time.monotonic() - t0:.2f} s")
    # Back to class II from the browser, for the next tests.
    page.get_by_label("Class").click()
    page.get_by_role("option", name="tless:II", exact=True).click()
    _wait(lambda: session.settings.sym == "tless:II", 10, "the session to switch back")


def test_click_on_glyph_selects_it_and_fills_inspect_panel(page_and_session):
    page, session, _ = page_and_session
    cam = session.client.camera
    _wait(lambda: cam.image_width > 0, 5, "the client's camera")
    centres = session.view.glyph_positions()
    px = _project(cam, centres)
    # A glyph well inside the free part of the canvas, nearest its middle.
    free = (px[:, 0] > 120) & (px[:, 0] < PANEL_LEFT - 120) & (px[:, 1] > 150) & (px[:, 1] < VIEW["height"] - 150)
    assert free.any()
    target = np.flatnonzero(free)[np.argmin(np.linalg.norm(px[free] - [PANEL_LEFT / 2, VIEW["height"] / 2], axis=1))]
    page.mouse.click(float(px[target, 0]), float(px[target, 1]))
    want = int(session.view.glyph_index[target])
    _wait(lambda: session.selected is not None, 10, "a selection after the click")
    assert session.selected == want
    assert session.info is not None and session.info.index == want
    page.get_by_role("tab", name="Inspect").click()
    _wait(lambda: page.get_by_text(f"pose #{want}").count() > 0, 10, "the inspect panel text")
    if session.depth_rgb is not None:  # a depth image where offscreen rendering works
        assert page.get_by_text("depth: selected | canonic").count() >= 1
    page.get_by_role("tab", name="View").click()


def test_second_client_keeps_its_own_settings(explorer, browser, page_and_session):
    page, session, _ = page_and_session
    page2 = browser.new_page(viewport=VIEW)
    try:
        page2.goto(explorer.url)
        sessions = explorer.wait_for_session(timeout=60, count=2)
        other = next(s for s in sessions if s is not session)
        page2.get_by_label("Component").click()
        page2.get_by_role("option", name="c_alpha", exact=True).click()
        _wait(lambda: other.settings.component == "c_alpha", 10, "the second client's component")
        assert session.settings.component == "s_gamma"
        assert page.get_by_label("Component").input_value() == "s_gamma"
        assert not np.array_equal(other.view.points.colors, session.view.points.colors)
    finally:
        page2.close()


def test_bad_kappa_shows_error_and_server_keeps_running(page_and_session):
    page, session, _ = page_and_session
    # viser's text inputs do not carry the id their <label for=...> names: find the row.
    box = page.locator("xpath=//label[text()='Custom κ']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input")
    box.fill("1,1,banana")
    box.press("Enter")
    page.get_by_role("button", name="Use custom κ").click()
    _wait(lambda: session.error is not None, 10, "the error to reach the session")
    assert "banana" in session.error
    _wait(lambda: page.get_by_text("Error:").count() > 0, 10, "the error shown in the panel")
    assert session.settings.sym == "tless:II"
    box.fill("1,1,6")
    box.press("Enter")
    page.get_by_role("button", name="Use custom κ").click()
    _wait(lambda: session.settings.sym == "custom:1,1,6" and session.error is None, 10, "the custom class, error cleared")
    _wait(lambda: page.get_by_text("Error:").count() == 0, 10, "the error to leave the panel")
    assert session.sym.kappa == (1.0, 1.0, 6.0)
