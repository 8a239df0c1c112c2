"""The explorer in a real browser: headless Chromium (software WebGL) through Playwright.

One server and one browser serve the whole module (start-up dominates the run time); every
test opens its own tab, so it gets its own session and depends on no other test's page
state.  Each test drives the page like a user (dropdowns, buttons, typing, mouse clicks,
file upload) and checks both what the Python side holds (the tab's session) and what the
page shows (canvas pixels, panel text).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from sarr_viz.app.screenshot import (
    CHROMIUM,
    PANEL_LEFT,
    canvas_changed,
    choose,
    dismiss_notifications,
    launch_browser,
    open_folder,
)
from sarr_viz.app.screenshot import VIEWPORT as VIEW
from sarr_viz.app.screenshot import canvas_colours as _n_colours
from sarr_viz.app.screenshot import canvas_image as _shot

pytestmark = pytest.mark.browser


def _wait(pred, timeout: float, what: str, interval: float = 0.1):
    deadline = time.monotonic() + timeout
    while True:
        out = pred()
        if out:
            return out
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(interval)


def _steady_camera(camera, timeout: float = 10.0) -> None:
    """Wait until the client's camera has stopped moving (two reads 0.3 s apart agree)."""
    def still() -> bool:
        a = np.asarray(camera.position, float).copy()
        time.sleep(0.3)
        return bool(np.allclose(a, np.asarray(camera.position, float), atol=1e-6))

    _wait(still, timeout, "the camera to settle")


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


def _text_input(page, label: str):
    # viser's text inputs do not carry the id their <label for=...> names: find the row.
    return page.locator(f"xpath=//label[text()='{label}']/ancestor::div[contains(@class,'mantine-Flex-root')][1]//input")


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
def data_root(tmp_path_factory):
    """A data root with a small prediction file set (see tests/test_app.py) and a mesh."""
    from tests.test_app import _hex_prism_bytes, _write_prediction_files

    root = tmp_path_factory.mktemp("data")
    info = _write_prediction_files(root)
    (root / "prism.ply").write_bytes(_hex_prism_bytes(offset=(12.0, -7.0, 3.0)))
    (root / "info.json").write_text(json.dumps({k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in info.items()}))
    _write_track_files(root)
    return root


def _write_track_files(root: Path) -> None:
    """``track_gt.csv`` / ``track_pred.csv``: obj 5 (class II) over 20 frames of scene 1, the
    predictions flipping to the other copy every third frame."""
    from scipy.spatial.transform import Rotation

    from sarr_viz.io.bop import PoseTable, write_results

    n = 20
    truth = Rotation.from_rotvec(np.radians(4.0) * np.arange(n)[:, None] * np.array([0.3, 0.5, 0.2])).as_matrix()
    flip = Rotation.from_rotvec(np.pi * (np.arange(n) % 3 == 1)[:, None] * np.array([0, 0, 1.0])).as_matrix()
    t = np.tile([10.0, 0.0, 700.0], (n, 1))
    write_results(root / "track_gt.csv", PoseTable(np.ones(n, int), np.arange(n), np.full(n, 5), truth, t=t))
    write_results(root / "track_pred.csv", PoseTable(np.ones(n, int), np.arange(n), np.full(n, 5), truth @ flip, score=np.ones(n), t=t))


@pytest.fixture(scope="module")
def explorer(data_root):
    from sarr_viz.app.server import ExplorerServer

    # The environment map is allowed: the tab's software WebGL must turn it off by itself.
    server = ExplorerServer(port=0, environment_map=True, data_root=data_root)
    yield server
    server.stop()


@pytest.fixture
def tab(explorer, browser):
    """A fresh tab (its own session), once its grid is on the canvas."""
    before = set(explorer.sessions)
    page = browser.new_page(viewport=VIEW)
    t0 = time.monotonic()
    page.goto(explorer.url)
    session = _wait(lambda: next((s for cid, s in list(explorer.sessions.items()) if cid not in before), None), 60, "the tab's session")
    _wait(lambda: _n_colours(_shot(page)) > 60, 60, "the coloured grid on the canvas", 0.3)
    print(f"\npage ready (grid rendered, software WebGL) after {time.monotonic() - t0:.1f} s")
    dismiss_notifications(page)
    yield page, session
    page.close()


def test_page_shows_grid_and_software_webgl_turns_environment_light_off(tab, explorer):
    page, session = tab
    assert session.settings.sym == "tless:II" and session.settings.space == "T"
    assert len(session.view.glyph_index) > 50
    assert page.get_by_label("Class").input_value() == "tless:II"
    assert page.get_by_label("Component").input_value() == "s_gamma"
    # The tab reports its WebGL renderer; SwiftShader is software: no image-based lighting.
    _wait(lambda: session.renderer is not None, 30, "the renderer report")
    assert "swiftshader" in session.renderer.lower()
    assert explorer.model.environment_map and not session.environment_on
    _wait(lambda: page.get_by_text("software (environment lighting off)").count() > 0, 10, "the renderer note")


def test_class_dropdown_changes_state_and_canvas(tab):
    page, session = tab
    before_rgb = session.view.points.colors.copy()
    before = _shot(page)
    t0 = time.monotonic()
    choose(page, "Class", "tless:IV")
    _wait(lambda: session.settings.sym == "tless:IV", 10, "the session to switch to tless:IV")
    # Class IV is continuous about z: s_gamma = sin(0 * gamma) = 0 everywhere, one colour.
    assert len(np.unique(session.view.points.colors, axis=0)) == 1 and len(np.unique(before_rgb, axis=0)) > 10
    _wait(lambda: canvas_changed(before, _shot(page), 0.03), 15, "the canvas colours to change", 0.2)
    print(f"\nclass change visible on the canvas after {time.monotonic() - t0:.2f} s")


def test_colormaps_are_not_cyclic_and_the_colour_bar_follows(tab):
    page, session = tab
    open_folder(page, "Grid and colours")
    page.get_by_label("Colormap").click()
    options = [o.inner_text() for o in page.get_by_role("option").all()]
    page.keyboard.press("Escape")
    assert "turbo" in options and "twilight" not in options
    choose(page, "Colormap", "coolwarm")
    _wait(lambda: session.settings.cmap == "coolwarm", 10, "the colormap change")


def test_click_on_glyph_selects_it_and_shows_a_fixed_inset(tab):
    page, session = tab
    cam = session.client.camera
    _wait(lambda: cam.image_width > 0, 5, "the client's camera")
    px = _project(cam, session.view.glyph_positions())
    free = (px[:, 0] > 120) & (px[:, 0] < PANEL_LEFT - 120) & (px[:, 1] > 150) & (px[:, 1] < VIEW["height"] - 150)
    assert free.any()
    target = np.flatnonzero(free)[np.argmin(np.linalg.norm(px[free] - [PANEL_LEFT / 2, VIEW["height"] / 2], axis=1))]
    page.mouse.click(float(px[target, 0]), float(px[target, 1]))
    want = int(session.view.glyph_index[target])
    _wait(lambda: session.selected is not None, 10, "a selection after the click")
    assert session.selected == want
    _wait(lambda: session.info is not None and (session.inset_rgb is not None or session.depth_error), 20, "the inset")
    assert session.info.index == want
    if session.inset_rgb is None:
        pytest.skip(f"offscreen rendering unavailable: {session.depth_error}")
    # The selected and canonic poses sit in the panel, whatever the 3D camera does.
    caption = page.get_by_text(f"pose #{want}: selected | canonic")
    _wait(lambda: caption.count() > 0 and caption.first.is_visible(), 10, "the inset caption")
    cam.position = tuple(np.asarray(cam.position) * 3.0)  # orbit / zoom far away
    time.sleep(1.0)
    assert caption.first.is_visible()
    page.get_by_role("tab", name="Inspect").click()
    _wait(lambda: page.get_by_text(f"pose #{want}").count() > 0, 10, "the inspect panel text")


def test_second_tab_keeps_its_own_settings(tab, explorer, browser):
    page, session = tab
    before = set(explorer.sessions)
    page2 = browser.new_page(viewport=VIEW)
    try:
        page2.goto(explorer.url)
        other = _wait(lambda: next((s for cid, s in list(explorer.sessions.items()) if cid not in before), None), 60, "the second tab")
        _wait(lambda: other.view.points is not None, 30, "the second tab's grid")
        open_folder(page2, "Grid and colours")
        choose(page2, "Component", "c_alpha")
        _wait(lambda: other.settings.component == "c_alpha", 10, "the second client's component")
        assert session.settings.component == "s_gamma"
        assert page.get_by_label("Component").input_value() == "s_gamma"
        assert not np.array_equal(other.view.points.colors, session.view.points.colors)
    finally:
        page2.close()


def test_bad_kappa_shows_a_wrapped_error_and_inf_inf_inf_is_the_sphere(tab):
    page, session = tab
    box = _text_input(page, "Custom κ")
    box.fill("1,1,banana")
    box.press("Enter")
    page.get_by_role("button", name="Use custom κ").click()
    _wait(lambda: session.error is not None, 10, "the error to reach the session")
    assert "banana" in session.error
    _wait(lambda: page.get_by_text("Error:").count() > 0, 10, "the error shown in the panel")
    assert session.settings.sym == "tless:II"
    box.fill("inf,inf,inf")
    box.press("Enter")
    page.get_by_role("button", name="Use custom κ").click()
    _wait(lambda: session.settings.sym == "SPHERE" and session.error is None, 10, "SPHERE, error cleared")
    _wait(lambda: page.get_by_text("Error:").count() == 0, 10, "the error to leave the panel")
    # A long path in an error wraps inside the panel instead of running out of it.
    session.show_error("prediction CSV '" + "/a/very/long/folder/name" * 12 + "/x.csv': no such file")
    err = page.locator("div", has_text="/a/very/long/folder/name").last
    _wait(lambda: err.count() > 0 and err.is_visible(), 10, "the long error")
    widths = err.evaluate("e => [e.scrollWidth, e.clientWidth, e.getBoundingClientRect().right]")
    assert widths[0] <= widths[1] + 1 and widths[2] <= VIEW["width"], widths


def _click_until(page, button: str, pred, what: str, timeout: float = 10, tries: int = 3) -> None:
    """Click ``button`` until ``pred()`` holds, at most ``tries`` times.  The app sets the
    camera on the server, whose copy of the client's camera a camera report the client sent
    just before (from the view it had) can overwrite: the next click sets it again."""
    for attempt in range(tries):
        page.get_by_role("button", name=button).click()
        try:
            _wait(pred, timeout, what)
            return
        except AssertionError:
            if attempt == tries - 1:
                raise AssertionError(f"{tries} clicks on {button!r}: timed out each {timeout:.0f} s waiting for {what}") from None
            print(f"\n{button!r} clicked again ({what} not seen after {timeout:.0f} s)")


def test_front_view_and_reset_camera_buttons(tab):
    page, session = tab
    cam = session.client.camera
    open_folder(page, "Glyphs and display")

    def direction() -> np.ndarray:
        d = np.asarray(cam.look_at, float) - np.asarray(cam.position, float)
        return d / np.linalg.norm(d)

    _click_until(page, "Front view (α–γ)", lambda: np.allclose(direction(), (0, 1, 0), atol=1e-3), "the camera to look along +beta")
    np.testing.assert_allclose(cam.up_direction, (0, 0, 1), atol=1e-6)
    # alpha increases to the right on screen, gamma upwards (the paper's Fig. 2).
    lay = session.layout
    corners = np.array([[lay.lo[0], 0, lay.lo[2]], [lay.hi[0], 0, lay.lo[2]], [lay.lo[0], 0, lay.hi[2]]]) * 0.01
    px = _project(cam, corners)
    assert px[1, 0] > px[0, 0] + 100 and px[2, 1] < px[0, 1] - 100
    _click_until(page, "Reset camera", lambda: abs(direction()[1]) < 0.99, "the default oblique view")


def test_check_overlay_in_the_browser(tab):
    page, session = tab
    open_folder(page, "Check (P2 / P4)")
    open_folder(page, "Grid and colours")
    page.get_by_label("Highlight violations", exact=True).click()
    # tless:II on T: no violations; the canvas says so instead of staying silent.
    _wait(lambda: page.get_by_text("P2 and P4 hold on all 1,296 poses").count() > 0, 60, "the zero-violation note over the canvas")
    assert "hold on all" in session.view.notes["check"].text  # and the label in the scene
    choose(page, "Space", "so3")
    choose(page, "Class", "CUBE")
    _wait(lambda: session.check_counts.get("p2", 0) > 0, 120, "the cube's P2 violations")
    _wait(lambda: page.get_by_text("violated at").count() > 0, 30, "the counts in the panel")
    time.sleep(1.0)
    # The overlay keeps the SARR colours: the canvas is still many colours, not a red wash.
    assert _n_colours(_shot(page)) > 60
    bad = int(session.violations("p2")[0])
    session.select(bad)
    page.get_by_role("tab", name="Inspect").click()
    _wait(lambda: page.get_by_text("P2 fails").count() > 0, 20, "the reason in Inspect")


def test_so3_at_5_warns_first_then_every_control_answers(tab):
    page, session = tab
    for folder in ("Grid and colours", "Glyphs and display", "Check (P2 / P4)"):
        open_folder(page, folder)
    choose(page, "Space", "so3")
    _wait(lambda: session.settings.space == "so3", 30, "so3 at its default step")
    choose(page, "Step", "5°")
    _wait(lambda: page.get_by_text("373,248 poses").count() > 0, 20, "the large-grid warning")
    assert session.settings.step == 10.0  # nothing happens before the user agrees
    before = _shot(page)
    page.get_by_role("button", name="Draw the faces").click()
    def drawn() -> int:
        with session.lock:  # the rebuild runs under the lock
            return len(session.view.points.points) if session.settings.step == 5.0 else 0

    # The faces of the box (72^3 - 70^3 points), not the 373,248 poses.
    _wait(lambda: drawn() == 72**3 - 70**3, 60, "so3@5 with the faces of the box")
    times = {}
    _wait(lambda: canvas_changed(before, _shot(page), 0.03), 60, "so3@5 on the canvas", 0.2)
    steps = [
        ("component", lambda: choose(page, "Component", "c_alpha")),
        ("class", lambda: choose(page, "Class", "tless:IV")),
        ("colormap", lambda: choose(page, "Colormap", "viridis")),
        ("points off", lambda: page.get_by_label("Points", exact=True).click()),
        ("points on", lambda: page.get_by_label("Points", exact=True).click()),
    ]
    for name, act in steps:
        before = _shot(page)
        t0 = time.monotonic()
        act()
        _wait(lambda before=before: canvas_changed(before, _shot(page)), 60, f"{name} on the canvas", 0.05)
        times[name] = time.monotonic() - t0
    t0 = time.monotonic()
    page.get_by_label("Highlight violations", exact=True).click()
    _wait(lambda: page.get_by_text("running the P1").count() > 0 or page.get_by_text("violated at").count() > 0, 60, "the check note")
    times["check (panel)"] = time.monotonic() - t0
    print("\nso3@5, seconds until each control shows in the browser:", {k: round(v, 2) for k, v in times.items()})


def test_predictions_panel_load_rank_filter_cloud_and_failed_load(tab, data_root):
    page, session = tab
    info = json.loads((data_root / "info.json").read_text())
    page.get_by_role("tab", name="Predictions").click()
    assert page.get_by_text(f"Relative paths start at the data root {data_root}").count() > 0
    _text_input(page, "Ground truth CSV").fill("gt.csv")
    _text_input(page, "Prediction CSV").fill("pred.csv")
    page.get_by_role("button", name="Load").click()
    _wait(lambda: session.predictions is not None, 30, "the scored predictions")
    assert len(session.predictions) == info["n"]
    rank = page.get_by_label("Rank (1 = worst)")
    rank.fill("999")
    rank.press("Enter")
    _wait(lambda: page.get_by_text("outside 1..12").count() > 0, 20, "the clamp message")
    assert session.prediction_selected == info["n"] - 1
    page.get_by_label("All instances in the view").click()
    _wait(lambda: len(session.view.prediction_cloud) == 3, 20, "the instance cloud")
    choose(page, "Show", "object:5")
    def gt_points() -> int:
        with session.lock:
            clouds = [h for h in session.view.prediction_cloud if h.name.endswith("all_gt")]
            return len(clouds[0].points) if clouds and session.prediction_filter == "object:5" else -1

    _wait(lambda: gt_points() == sum(1 for o in info["obj"] if o == 5), 20, "the cloud of object 5 only")
    # A failed load: the error (with where relative paths start), and no "loading…" left.
    _text_input(page, "Prediction CSV").fill("missing.csv")
    page.get_by_role("button", name="Load").click()
    _wait(lambda: page.get_by_text("Load failed").count() > 0, 20, "the failed-load note")
    assert page.get_by_text("loading…").count() == 0
    assert "relative paths start at the data root" in session.error


def test_upload_detects_the_kappa_and_offers_it(tab, data_root):
    page, session = tab
    page.locator("input[type=file]").first.set_input_files(str(data_root / "prism.ply"))
    _wait(lambda: session.settings.obj == "upload:prism.ply", 30, "the upload")
    _wait(lambda: page.get_by_text("recentred").count() > 0, 20, "the recentring note")
    assert page.get_by_text("detected κ = (2,2,6)").count() > 0
    open_folder(page, "Object")
    page.get_by_role("button", name="Use detected κ").click()
    _wait(lambda: session.sym.kappa == (2.0, 2.0, 6.0), 20, "the detected kappa in use")
    # Issue 21.4: the note says where the kappa came from, and that the upload stays the glyph.
    _wait(lambda: page.get_by_text("detected κ = (2,2,6): a custom class").count() > 0, 20, "the detected-kappa note")
    assert page.get_by_text("typed κ").count() == 0
    assert page.get_by_text("The upload stays the glyph for every class").count() > 0


def test_sphere_view_renders_and_a_click_shows_the_orbit(tab):
    """Issue 15.2: the sphere view renders, answers the in-plane slider, and selecting a pose on it
    draws its whole orbit (the cube's 24 poses R·g) as markers and ghost glyphs."""
    page, session = tab
    open_folder(page, "Scene view")
    open_folder(page, "Glyphs and display")
    choose(page, "Class", "group:O")
    _wait(lambda: session.settings.sym == "group:O", 15, "the cube group")
    before = _shot(page)
    t0 = time.monotonic()
    choose(page, "Scene view", "Sphere")
    _wait(lambda: session.settings.view == "sphere" and session.sphere is not None, 20, "the sphere view")
    _wait(lambda: canvas_changed(before, _shot(page), 0.05), 30, "the sphere on the canvas", 0.2)
    print(f"\nsphere view on the canvas after {time.monotonic() - t0:.2f} s")
    sph = session.sphere
    assert _n_colours(_shot(page)) > 60 and not session.euler.points.visible and sph.points.visible
    # The in-plane angle, typed into the slider's number box (arrow keys would also orbit the camera).
    before = _shot(page)
    # (its label carries a <wbr>: find it by its text, then the number box in its row)
    box = page.locator("label", has_text="plane angle").first.locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input[@inputmode='decimal']"
    )
    box.fill("10")
    box.press("Enter")
    _wait(lambda: session.settings.psi == 10.0, 15, "the in-plane angle 10°")
    _wait(lambda: canvas_changed(before, _shot(page), 0.01), 20, "new colours for psi = 10°", 0.1)
    # Click a point on the front of the sphere (glyphs off, so the click reaches a point).
    page.get_by_label("Glyphs", exact=True).click()
    _wait(lambda: not session.settings.show_glyphs, 10, "glyphs off")
    cam = session.client.camera
    _wait(lambda: cam.image_width > 0, 5, "the client's camera")
    lay = sph.layout
    before = _shot(page)
    # Click the front direction nearest the centre of the view.  The server's copy of the client's
    # camera can lag the view under load (the click's own ray comes from the client), so a click
    # that selects another direction is tried again from the settled camera, at most 3 times.
    for attempt in range(3):
        _steady_camera(cam)
        towards = np.asarray(cam.position, float) / np.linalg.norm(cam.position)
        front = np.flatnonzero(lay.directions @ towards > 0.8)
        px = _project(cam, lay.positions[front])
        mid = _project(cam, np.zeros((1, 3)))[0]
        k = int(front[np.argmin(np.linalg.norm(px - mid, axis=1))])
        click = _project(cam, lay.positions[[k]])[0]
        page.mouse.click(float(click[0]), float(click[1]))
        _wait(lambda: session.info is not None and session.orbit_shown == 24, 15, "the clicked pose's orbit")
        try:
            _wait(lambda k=k: session.info.label.startswith(f"sphere direction #{k},"), 3, f"direction #{k} selected")
            break
        except AssertionError:
            if attempt == 2:
                raise AssertionError(f"3 clicks on direction #{k} selected {session.info.label!r}") from None
    picked = k
    assert session.selected is None  # a sphere direction, not a grid pose
    np.testing.assert_allclose(session.info.R, sph.poses[picked], atol=1e-12)
    # orbit_shown is set before the ghosts, markers and spokes are drawn: wait for the nodes too.
    _wait(lambda: {h.name.rsplit("/", 1)[1] for h in sph.orbit} == {"ghosts", "markers", "spokes"}, 10,
          "the orbit's ghosts, markers and spokes")
    _wait(lambda: canvas_changed(before, _shot(page), 0.002), 20, "the orbit on the canvas", 0.2)
    page.get_by_role("tab", name="Inspect").click()
    _wait(lambda: page.get_by_text("|G| = 24", exact=False).count() > 0, 10, "|G| in Inspect")
    # Issue 21.4: the cube's 24 copies stack on 6 directions, said in Inspect; the other glyphs fade.
    _wait(lambda: page.get_by_text("copies stack on", exact=False).count() > 0, 10, "the stacks in Inspect")
    assert session.orbit_stacks == [4] * 6
    from sarr_viz.app.scene import DIMMED_OPACITY

    assert sph.glyphs.opacity == DIMMED_OPACITY
    # And back to the Euler box: its nodes were kept, only shown again.
    points = session.euler.points
    page.get_by_role("tab", name="View").click()
    choose(page, "Scene view", "Euler box")
    _wait(lambda: session.settings.view == "euler" and points.visible and not sph.points.visible, 15, "the Euler box again")
    assert session.euler.points is points


def _load_in_panel(page, session, gt: str, pred: str) -> None:
    """Load a ground truth and a prediction file through the Predictions tab, as a user does."""
    page.get_by_role("tab", name="Predictions").click()
    _text_input(page, "Ground truth CSV").fill(gt)
    _text_input(page, "Prediction CSV").fill(pred)
    page.get_by_role("button", name="Load").click()
    _wait(lambda: session.predictions is not None and session.predictions.pred_path.name == pred, 30, "the scored predictions")


def test_overlay_colour_cap_message_and_highlight_in_the_browser(tab):
    """Issue 21.3: the overlay coloured by d_G (default) or e, the cap message, the highlight."""
    page, session = tab
    _load_in_panel(page, session, "gt.csv", "pred.csv")
    before = _shot(page)
    t0 = time.monotonic()
    page.get_by_label("All instances in the view").click()
    _wait(lambda: page.get_by_text("showing all 12 instances").count() > 0, 20, "the overlay status line")
    _wait(lambda: canvas_changed(before, _shot(page), 0.002), 20, "the overlay on the canvas", 0.2)
    print(f"\nall instances visible on the canvas after {time.monotonic() - t0:.2f} s")
    assert session.overlay.color_by == "dG" and page.get_by_label("Colour lines by").input_value().startswith("d_G")
    assert {"selected_gt", "selected_line"} <= {h.name.rsplit("/", 1)[1] for h in session.view.prediction_highlight}
    choose(page, "Colour lines by", "e (raw, vs canonic GT)")
    _wait(lambda: session.overlay is not None and session.overlay.color_by == "e", 20, "colour by e")
    cap = page.get_by_label("Draw at most")
    cap.fill("5")
    cap.press("Enter")
    _wait(lambda: page.get_by_text("showing 5 of 12 instances").count() > 0, 20, "the cap message")
    assert len(session.overlay) == 5


def test_track_path_in_the_sphere_view_with_the_frame_slider(tab):
    """Issue 21.2: a track drawn in the sphere view, raw and tracked, the frame slider moves it."""
    page, session = tab
    _load_in_panel(page, session, "track_gt.csv", "track_pred.csv")
    for label, value in (("Track: scene", "1"), ("Track: object", "5")):
        box = page.get_by_label(label)
        box.fill(value)
        box.press("Enter")
    before = _shot(page)
    page.get_by_role("button", name="Show track (sphere view)").click()
    _wait(lambda: session.track is not None and session.settings.view == "sphere", 30, "the track")
    _wait(lambda: page.get_by_text("Flips so far: raw").count() > 0, 20, "the track note")
    _wait(lambda: canvas_changed(before, _shot(page), 0.01), 30, "the sphere with the track on the canvas", 0.3)
    assert session.track.flips.sum() > 0 and not session.track.tracked_flips.any()
    with session.lock:
        assert len(next(h for h in session.sphere.track_nodes if h.name.endswith("tracked_spokes")).points) == 20
    session.guarded(lambda: session.set_track_frame(3))  # the slider's callback, as a drag would call it
    _wait(lambda: page.get_by_text("frame 4/20").count() > 0, 20, "the slider's frame in the note")


def _type_and_apply(page, label: str, text: str, button: str) -> None:
    """Type into a text field of the panel and press its button, as a user does."""
    box = _text_input(page, label)
    box.fill(text)
    box.press("Enter")
    page.get_by_role("button", name=button).click()


def test_rough_edges_fold_warning_group_error_and_sphere_selection_in_the_browser(tab):
    """Issue 21.4: a kappa map refuses is warned about, a group error offers no file, the
    sphere selection takes the slider's in-plane angle."""
    page, session = tab
    _type_and_apply(page, "Custom κ", "1,3,1", "Use custom κ")
    _wait(lambda: page.get_by_text("its fold is not valid on SO(3)").count() > 0, 20, "the fold warning in the panel")
    assert page.get_by_text("sarr-viz map refuses it").count() > 0
    _type_and_apply(page, "Group spec", "Q7", "Use group")
    _wait(lambda: session.error is not None and "Q7" in session.error, 10, "the group error")
    _wait(lambda: page.get_by_text("invalid group 'Q7'").count() > 0, 10, "the group error in the panel")
    assert "FILE.json" not in session.error and page.get_by_text("FILE.json").count() == 0
    open_folder(page, "Scene view")
    choose(page, "Scene view", "Sphere")
    _wait(lambda: session.sphere is not None and session.settings.view == "sphere", 30, "the sphere view")
    session.guarded(lambda: session.select_direction(5))  # as a click on the sphere does
    _wait(lambda: page.get_by_text("ψ = 0°").count() > 0, 20, "the selection's label")
    psi = page.locator("label", has_text="plane angle").first.locator(
        "xpath=ancestor::div[contains(@class,'mantine-Flex-root')][1]//input[@inputmode='decimal']"
    )
    psi.fill("40")
    psi.press("Enter")
    _wait(lambda: page.get_by_text("ψ = 40°").count() > 0, 20, "the selection at the new in-plane angle")
    np.testing.assert_allclose(session.info.R, session.sphere.poses[5], atol=1e-12)


def test_p4_failure_names_the_pair_that_gives_l_in_the_browser(tab):
    """Issue 21.4: Inspect names the pair the check took L from."""
    page, session = tab
    session.guarded(lambda: session.set_space("so3", 30.0))
    choose(page, "Class", "tless:V")
    _wait(lambda: session.settings.sym == "tless:V", 15, "class V")
    open_folder(page, "Check (P2 / P4)")
    page.get_by_label("Highlight violations", exact=True).click()
    _wait(lambda: session._check is not None and session.check_running is None, 90, "the check")
    res = session._check
    i = next(int(k) for k in session.violations("p4") if res.p4.partner[int(k)] >= 0)
    session.guarded(lambda: session.select(i))
    page.get_by_role("tab", name="Inspect").click()
    _wait(lambda: page.get_by_text(f"L comes from the pair with grid pose #{int(res.p4.partner[i])}", exact=False).count() > 0, 20, "the pair in Inspect")


def test_canvas_notes_show_as_a_status_line_in_the_browser(tab):
    """Issue 21.4: a canvas note (here: a group without a kappa) is also a line at the top of the panel."""
    page, session = tab
    _type_and_apply(page, "Group spec", "T", "Use group")
    _wait(lambda: session.settings.sym == "group:T", 20, "the group T")
    _wait(lambda: page.locator("small", has_text="T has no kappa: points coloured by the harmonic embedding").count() > 0, 20, "the status line")


def test_panel_folders_start_closed_but_the_class_and_the_colour_bar_in_the_browser(tab):
    """Issue 21.4: the View tab's folders start closed except the class one; the colour bar
    stays readable; a click on a folder's header opens it."""
    from sarr_viz.app.gui import OPEN_FOLDER

    page, session = tab
    assert page.get_by_label("Class", exact=True).is_visible()  # in the open folder
    for label in ("Colormap", "Scene view", "Glyph pose", "Highlight violations"):
        assert page.get_by_label(label, exact=True).count() == 1 and not page.get_by_label(label, exact=True).is_visible(), label
    assert page.get_by_text("Use custom κ").first.is_visible() and OPEN_FOLDER == "Symmetry class"
    bar = page.locator("img").all()
    assert any(b.is_visible() and b.bounding_box()["width"] > 200 for b in bar)  # the colour bar, outside the folders
    # The panel's View tab now fits the window: its last control's bottom is above the viewport's.
    note = page.get_by_text("Check (P2 / P4)", exact=True)
    assert note.bounding_box()["y"] < VIEW["height"]
    open_folder(page, "Grid and colours")
    assert page.get_by_label("Colormap", exact=True).is_visible()
    choose(page, "Colormap", "viridis")
    _wait(lambda: session.settings.cmap == "viridis", 10, "the colormap from the opened folder")


_RECORD_NOTIFICATIONS = """() => {
  window.__notes = [];
  new MutationObserver(() => {
    for (const n of document.querySelectorAll('.mantine-Notification-root')) {
      if (!window.__notes.includes(n.innerText)) window.__notes.push(n.innerText);
    }
  }).observe(document.body, {childList: true, subtree: true, characterData: true});
}"""


def test_busy_notification_while_a_large_grid_draws_in_the_browser(tab):
    """Issue 21.4: a large grid says "drawing N poses…" (with a spinner) while it draws, and the
    notice leaves once the grid is on the canvas."""
    page, session = tab
    page.evaluate(_RECORD_NOTIFICATIONS)
    open_folder(page, "Grid and colours")
    choose(page, "Space", "so3")  # 10° by default: 46,656 poses
    _wait(lambda: session.settings.space == "so3" and not session.busy, 60, "so3 drawn")
    seen = _wait(lambda: [t for t in page.evaluate("window.__notes") if "drawing 46,656 poses" in t], 20, "the busy notice")
    assert len(seen) == 1
    _wait(lambda: page.locator(".mantine-Notification-root", has_text="drawing").count() == 0, 20, "the busy notice to leave")
    # A small grid draws without one.
    page.evaluate("window.__notes = []")
    choose(page, "Space", "T")
    _wait(lambda: session.settings.space == "T", 30, "T again")
    time.sleep(1.0)
    assert not [t for t in page.evaluate("window.__notes") if "drawing" in t]


# An axis name's half size on screen (font_screen_scale 1: "γ gamma (deg)" is ~92 x 16 px) and
# the margin it keeps from the canvas's edges.
_LABEL_HALF = np.array([50.0, 10.0])
_EDGE = 8.0


def _axis_names_on_screen(session) -> dict[str, np.ndarray]:
    """Each axis name label's projected box ``[x0, y0, x1, y1]`` in the client's view."""
    cam = session.client.camera
    with session.lock:
        names = {h.name.rsplit("/", 1)[1]: np.asarray(h.position, float) for h in session.euler.axes if h.name.endswith("_name")}
    out = {}
    for name, p in names.items():
        c = _project(cam, p[None])[0]
        out[name] = np.concatenate([c - _LABEL_HALF, c + _LABEL_HALF])
    return out


def test_axis_names_inside_the_free_canvas_in_the_browser(tab):
    """Issue 21.4: in the default and the front (α–γ) view of T and of SO(3), every axis name
    lies inside the canvas the control panel leaves free, clear of its edges."""
    page, session = tab
    cam = session.client.camera
    _wait(lambda: cam.image_width > 0, 5, "the client's camera")
    open_folder(page, "Glyphs and display")
    open_folder(page, "Grid and colours")
    bad = {}
    for space in ("T", "so3"):
        if space != session.settings.space:
            choose(page, "Space", space)
            _wait(lambda space=space: session.settings.space == space, 60, space)
        for button in ("Reset camera", "Front view (α–γ)"):
            page.get_by_role("button", name=button).click()
            time.sleep(1.5)  # the camera message's round trip
            for name, box in _axis_names_on_screen(session).items():
                inside = box[0] >= _EDGE and box[1] >= _EDGE and box[2] <= PANEL_LEFT - _EDGE and box[3] <= VIEW["height"] - _EDGE
                print(f"\n{space} {button}: {name} {np.round(box).astype(int).tolist()}", end="")
                if not inside:
                    bad[(space, button, name)] = np.round(box).astype(int).tolist()
    assert not bad, bad
