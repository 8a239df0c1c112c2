"""The explorer's API without a browser: file allow-list, layout maths, sessions, server, CLI.

Sessions here are bound to the server-wide scene and panel (``headless_session``), which
is the same code a browser tab runs, minus the websocket client.  Expected values come
from the definitions (SPEC §1, §4) computed here, not from the app's own helpers.
"""

from __future__ import annotations

import io
import json
import math
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sarr_viz.app import layout as lo
from sarr_viz.app.files import MAX_UPLOAD_BYTES, FileAccess, check_upload, format_mib, load_uploaded_mesh
from sarr_viz.errors import InputError, SymmetryError

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "reference" / "tless"


def _ply_bytes(extents=(30.0, 20.0, 10.0), offset=(0.0, 0.0, 0.0)) -> bytes:
    import trimesh

    m = trimesh.creation.box(extents=extents)
    m.apply_translation(offset)
    return m.export(file_type="ply")


def _hex_prism_bytes(offset=(12.0, -7.0, 3.0)) -> bytes:
    import trimesh

    m = trimesh.creation.cylinder(radius=30.0, height=20.0, sections=6)
    m.apply_translation(offset)
    return m.export(file_type="ply")


# --------------------------------------------------------------------------------------
# files.py: what the browser may read


def test_file_access_allows_data_root_and_listed_files_only(tmp_path):
    root = tmp_path / "data"
    (root / "sub").mkdir(parents=True)
    (root / "sub" / "gt.csv").write_text("x")
    outside = tmp_path / "secret.csv"
    outside.write_text("x")
    mesh = tmp_path / "part.ply"
    mesh.write_bytes(_ply_bytes())
    (root / "link.csv").symlink_to(outside)
    fa = FileAccess.build(root, files=[mesh])

    assert fa.resolve("sub/gt.csv") == (root / "sub" / "gt.csv").resolve()
    assert fa.resolve(str(root / "sub" / "gt.csv")) == (root / "sub" / "gt.csv").resolve()
    assert fa.resolve(str(mesh)) == mesh.resolve()
    for bad in ("../secret.csv", "sub/../../secret.csv", str(outside), "link.csv", "/etc/passwd"):
        with pytest.raises(InputError, match="outside the readable folders"):
            fa.resolve(bad)
    with pytest.raises(InputError, match="no such file"):
        fa.resolve("sub/missing.csv")
    with pytest.raises(InputError, match="no .* path given"):
        fa.resolve("  ")
    with pytest.raises(InputError, match="need --data-root"):
        FileAccess.build(None).resolve("gt.csv")
    with pytest.raises(InputError, match="not a folder"):
        FileAccess.build(tmp_path / "nope")


def test_relative_path_errors_say_where_they_were_looked_for(tmp_path):
    fa = FileAccess.build(tmp_path)
    with pytest.raises(InputError) as err:
        fa.resolve("preds/missing.csv", "prediction CSV")
    msg = str(err.value)
    assert str(tmp_path / "preds" / "missing.csv") in msg and "relative paths start at the data root" in msg
    (tmp_path / "adir").mkdir()
    with pytest.raises(InputError, match="is a folder, not a file"):
        fa.resolve("adir")


def test_upload_checks_name_size_and_content_in_one_unit():
    assert check_upload("../../evil name.PLY", b"x") == "evil_name.PLY"
    with pytest.raises(InputError, match="unsupported file type .exe"):
        check_upload("model.exe", b"x")
    with pytest.raises(InputError, match="is empty"):
        check_upload("model.ply", b"")
    # The limit is stated in one unit everywhere: the panel's hint and the error say MiB.
    assert format_mib(MAX_UPLOAD_BYTES) == "32 MiB"
    with pytest.raises(InputError, match=r"is 1\.5 MiB; the limit is 1 MiB"):
        check_upload("model.ply", b"x" * (3 * 1024 * 512), max_bytes=1024 * 1024)
    up = load_uploaded_mesh("box.ply", _ply_bytes(offset=(3.0, 4.0, 0.0)))
    assert up.name == "box.ply" and len(up.mesh.faces) == 12
    np.testing.assert_allclose(up.mesh.bounds[1] - up.mesh.bounds[0], (30, 20, 10), atol=1e-6)
    np.testing.assert_allclose(up.mesh.bounds.mean(axis=0), 0.0, atol=1e-9)  # centred
    np.testing.assert_allclose(up.offset_mm, (3.0, 4.0, 0.0), atol=1e-9)  # where its centre was
    assert up.recentred
    with pytest.raises(InputError, match="upload garbage.ply"):
        load_uploaded_mesh("garbage.ply", b"this is not a mesh at all")


# --------------------------------------------------------------------------------------
# layout.py: placement, glyph rows, planes, picking, what is drawn, the camera


def test_layout_of_T_is_one_contiguous_sheet_in_degrees():
    lay = lo.layout_grid("T", 5.0)
    assert len(lay) == 1296 and lay.positions.dtype == np.float32
    np.testing.assert_allclose(lay.lo, (-85, 0, 0))
    np.testing.assert_allclose(lay.hi, (85, 0, 355))
    np.testing.assert_allclose(lay.spacing, (10, 0, 5))
    assert list(lay.flat) == [False, True, False]
    np.testing.assert_allclose(lay.positions, lay.angles_deg * lo.SCENE_UNITS_PER_DEG, rtol=1e-6, atol=1e-6)
    back = np.radians(lay.angles_deg)
    np.testing.assert_allclose(np.cos(back), np.cos(lay.grid.euler), atol=1e-9)
    np.testing.assert_allclose(np.sin(back), np.sin(lay.grid.euler), atol=1e-9)


def test_display_angles_wrap_per_space():
    e = np.radians([[350.0, 190.0, -10.0], [-90.0, -200.0, 720.0]])
    np.testing.assert_allclose(lo.display_angles(e, "T"), [[-10, -170, 350], [-90, 160, 0]], atol=1e-9)
    np.testing.assert_allclose(lo.display_angles(e, "so3"), [[350, -170, 350], [270, 160, 0]], atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        lo.display_angles(np.zeros((2, 2)), "T")


def test_glyph_subset_takes_every_nth_value_and_glyphs_do_not_overlap():
    from scipy.spatial import cKDTree

    lay = lo.layout_grid("so3", 10.0)
    idx = lo.glyph_subset(lay, (4, 3, 6))
    assert len(idx) == 9 * 12 * 6
    ang = lay.angles_deg[idx]
    for axis, n in enumerate((4, 3, 6)):
        vals = np.unique(np.round(ang[:, axis], 6))
        assert np.allclose(np.diff(vals), 10.0 * n)
    radius_mm = 55.0
    k = lo.glyph_scale(radius_mm, lay, idx)
    d, _ = cKDTree(lay.positions[idx]).query(lay.positions[idx], k=2)
    assert 2 * radius_mm * k <= d[:, 1].min() + 1e-6  # bounding spheres never intersect
    assert 2 * radius_mm * k >= 0.5 * d[:, 1].min()  # and are not lost between the points


@pytest.mark.parametrize(
    "space, step, kappa, sparsity",
    [("T", 5.0, (1, 1, 2), (2, 1, 4)), ("T", 5.0, (1, 1, 4), (2, 1, 4)), ("T", 10.0, (1, 2, 1), (2, 1, 2)), ("so3", 10.0, (1, 2, 1), (4, 4, 4)), ("so3", 10.0, (1, 1, 2), (4, 4, 4))],
)
def test_glyph_rows_flank_every_symmetry_boundary_symmetrically(space, step, kappa, sparsity):
    """Each boundary gets a glyph row on both sides at the same distance (within one
    grid step), and the glyphs still do not overlap."""
    from scipy.spatial import cKDTree

    lay = lo.layout_grid(space, step)
    planes = lo.boundary_planes(kappa, lay)
    assert planes
    idx = lo.glyph_subset(lay, sparsity, planes)
    for axis, value in planes:
        rows = np.unique(np.round(lay.angles_deg[idx, axis], 6))
        delta = rows - value
        if lay.grid.periodic[axis]:
            delta = (delta + 180.0) % 360.0 - 180.0  # signed distance on the circle
        below, above = -delta[delta < 0], delta[delta >= 0]
        if not (len(below) and len(above)):
            continue  # a boundary at the end of a non-periodic axis has one side only
        assert below.min() > 0 and above.min() > 0, (axis, value, rows)
        assert abs(below.min() - above.min()) <= lay.spacing[axis] + 1e-6, (axis, value, below.min(), above.min())
    k = lo.glyph_scale(40.0, lay, idx)
    d, _ = cKDTree(lay.positions[idx]).query(lay.positions[idx], k=2)
    assert 2 * 40.0 * k <= d[:, 1].min() + 1e-6


def test_boundary_planes_follow_kappa():
    T = lo.layout_grid("T", 5.0)
    S = lo.layout_grid("so3", 10.0)
    assert lo.boundary_planes((1, 1, 2), T) == [(2, 0.0), (2, 180.0)]
    assert lo.boundary_planes((1, 1, 4), T) == [(2, 0.0), (2, 90.0), (2, 180.0), (2, 270.0)]
    assert lo.boundary_planes((1, 1, math.inf), T) == []
    assert lo.boundary_planes((1, 2, 1), S) == [(0, 0.0), (0, 180.0), (1, -180.0), (1, 0.0)]
    assert all(axis != 1 for axis, _ in lo.boundary_planes((1, 2, 1), T))
    V, F = lo.planes_mesh(lo.boundary_planes((1, 1, 2), T), T)
    assert V.shape == (8, 3) and F.shape == (4, 3)
    assert np.allclose(V[:4, 2], 0.0) and np.allclose(V[4:, 2], 1.8)


def test_pick_along_ray_returns_front_most_hit():
    pts = np.array([[0, 0, 5.0], [0, 0, 2.0], [0.5, 0, 1.0], [0, 0, -1.0]], np.float32)
    assert lo.pick_along_ray((0, 0, 0), (0, 0, 1), pts, 0.1) == 1
    assert lo.pick_along_ray((0, 0, 0), (0, 0, 2), pts, 0.6) == 2
    assert lo.pick_along_ray((0, 0, 0), (1, 0, 0), pts, 0.1) is None
    assert lo.pick_along_ray((0, 0, 0), (0, 0, -1), pts, 0.1) == 3


def test_matrix_to_wxyz_matches_scipy_convention():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(20, random_state=1)
    q = lo.matrix_to_wxyz(R.as_matrix())
    back = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(back, R.as_matrix(), atol=1e-12)


def test_large_grids_send_the_faces_of_the_box_within_the_budget():
    big = lo.layout_grid("so3", 5.0)
    drawn = lo.drawn_indices(big, 100_000)
    assert len(big) == 72**3 and len(drawn) == 72**3 - 70**3  # the shell of a 72^3 cube
    ang = big.angles_deg[drawn]
    on_face = np.zeros(len(drawn), bool)
    for axis in range(3):
        on_face |= np.isclose(ang[:, axis], big.lo[axis]) | np.isclose(ang[:, axis], big.hi[axis])
    assert on_face.all()
    assert len(lo.drawn_indices(big, 10_000)) <= 10_000  # thinned further when even the shell is too much
    small = lo.layout_grid("so3", 10.0)
    assert len(lo.drawn_indices(small, 100_000)) == len(small)  # under the budget: everything
    T = lo.layout_grid("T", 5.0)
    assert len(lo.drawn_indices(T, 100)) <= 100 and len(lo.drawn_indices(T, 10**6)) == 1296


def test_front_view_looks_along_beta_with_gamma_up():
    lay = lo.layout_grid("T", 5.0)
    pose = lo.camera_pose(lay, 0.9, "front")
    d = np.subtract(pose.look_at, pose.position)
    d /= np.linalg.norm(d)
    np.testing.assert_allclose(d, (0, 1, 0), atol=1e-9)  # looking along +beta: alpha right, gamma up
    assert pose.up == (0.0, 0.0, 1.0)
    default = lo.camera_pose(lay, 0.9, "default")
    assert default != pose
    with pytest.raises(ValueError, match="unknown camera view"):
        lo.camera_pose(lay, 0.9, "side")


# --------------------------------------------------------------------------------------
# colors.py: signed components need non-cyclic maps; the colour bar has ticks


def test_offered_colormaps_tell_minus_one_from_plus_one():
    from sarr_viz.colors import COLORMAPS, check_signed_cmap, values_to_rgb

    for name in COLORMAPS:
        ends = values_to_rgb(np.array([-1.0, 1.0]), name).astype(float)
        assert np.linalg.norm(ends[0] - ends[1]) > 60, name
        check_signed_cmap(name)
    assert "twilight" not in COLORMAPS
    with pytest.raises(InputError, match="cyclic"):
        check_signed_cmap("twilight")


def test_colour_bar_has_tick_marks_at_the_tick_values():
    from sarr_viz.colors import colorbar_with_ticks

    img = colorbar_with_ticks("viridis", "s", ticks=(-1.0, 0.0, 1.0), width_px=300, height_px=64)
    assert img.shape == (64, 300, 3) and img.dtype == np.uint8
    colourful = np.ptp(img.astype(int), axis=2) > 40  # the bar: saturated colours
    rows = np.flatnonzero(colourful.mean(axis=1) > 0.5)
    cols = np.flatnonzero(colourful[rows].any(axis=0))
    # Under the bar (past its frame line): rows where only a few pixels are dark, the ticks.
    dark_rows = img[rows.max() + 1 :].min(axis=2) < 100
    tick_rows = np.flatnonzero((dark_rows.mean(axis=1) > 0) & (dark_rows.mean(axis=1) < 0.2))[:3]
    assert len(tick_rows)
    dark = np.flatnonzero(dark_rows[tick_rows].any(axis=0))
    # Three clusters of dark pixels (ticks) at the bar's left end, middle and right end.
    clusters = np.split(dark, np.flatnonzero(np.diff(dark) > 3) + 1)
    centres = [c.mean() for c in clusters if len(c)]
    assert len(centres) == 3, centres
    for want, got in zip((cols.min(), (cols.min() + cols.max()) / 2, cols.max()), centres):
        assert abs(want - got) <= 3


# --------------------------------------------------------------------------------------
# Sessions on a headless server


@pytest.fixture(scope="module")
def server():
    pytest.importorskip("viser")
    from sarr_viz.app.server import ExplorerServer

    srv = ExplorerServer(port=0, environment_map=False, data_root=ROOT.parent / "shared" if (ROOT.parent / "shared").is_dir() else None)
    yield srv
    srv.stop()


@pytest.fixture
def session(server):
    server.viser.gui.reset()
    server.viser.scene.reset()
    return server.headless_session()


@pytest.fixture
def panel(server, session):
    return server.panel(session)


def _record(session, monkeypatch) -> list:
    sent: list = []
    api = session.view.scene
    orig = api._queue_scene_message
    monkeypatch.setattr(api, "_queue_scene_message", lambda m: (sent.append(m), orig(m))[1])
    return sent


def test_default_view_is_tless_II_on_T_with_glyphs(session, panel):
    st = session.settings
    assert (st.sym, st.space, st.component, st.obj) == ("tless:II", "T", "s_gamma", "auto")
    assert session.view.points is not None and len(session.view.points.points) == 1296
    assert session.view.points.points.dtype == np.float32
    assert 100 <= len(session.view.glyph_index) <= 400
    assert session._glyph.name == "tless_II"
    assert panel.cls.value == "tless:II"


def test_colours_are_the_component_through_the_colormap(session):
    from sarr_viz.colors import values_to_rgb
    from sarr_viz.sarr import component_index, forward_from_euler

    step = 2.0 / 255.0  # one colormap entry on the fixed range [-1, 1]
    for sym, comp in (("tless:II", "s_gamma"), ("itodd:IX", "c_beta"), ("tless:V", "s_alpha")):
        session.set_class(sym)
        session.set_component(comp)
        row, col = component_index(comp)
        v = forward_from_euler(session.layout.grid.euler, sym)[:, row, col]  # float64 reference
        got = session.view.points.colors
        # Colours are stored as float32 SARR: a value may land on the neighbouring colormap
        # entry (e.g. sin(2 * 180 deg) is +1e-16 in float64), never further.
        near = [np.all(got == values_to_rgb(v + d, "turbo"), axis=1) for d in (-step, 0.0, step)]
        assert np.all(near[0] | near[1] | near[2])
        assert near[1].mean() > 0.9


def test_class_and_component_changes_send_only_colours(session, monkeypatch):
    points = session.view.points
    positions = points.points.copy()
    sent = _record(session, monkeypatch)
    session.set_component("c_gamma")
    assert [type(m).__name__ for m in sent] == ["SceneNodeUpdateMessage"]
    assert list(sent[0].updates) == ["colors"] and sent[0].name.endswith("/grid/points")
    sent.clear()
    session.set_class("tless:III")
    point_msgs = [m for m in sent if getattr(m, "name", "").endswith("/grid/points")]
    assert len(point_msgs) == 1 and list(point_msgs[0].updates) == ["colors"]
    assert not any(type(m).__name__ == "PointCloudMessage" and m.name.endswith("/grid/points") for m in sent)
    assert session.view.points is points
    np.testing.assert_array_equal(points.points, positions)
    assert set(session.timings.last) >= {"component", "class", "class_colors"}


def test_so3_at_5_sends_only_the_box_faces_and_says_so(session, monkeypatch):
    session.set_space("so3", 5.0)
    n_shell = 72**3 - 70**3
    assert len(session.layout) == 72**3
    assert len(session.view.points.points) == n_shell and len(session.view.drawn) == n_shell
    assert "budget" in session.view.notes and "373,248" in session.view.notes["budget"].text
    sent = _record(session, monkeypatch)
    session.set_component("c_alpha")
    (msg,) = [m for m in sent if getattr(m, "name", "").endswith("/grid/points")]
    assert msg.updates["colors"].shape == (n_shell, 3)  # only the drawn points' colours travel
    # The colours sent are the component at the drawn poses; picking maps back to grid indices.
    from sarr_viz.colors import values_to_rgb
    from sarr_viz.sarr import forward_from_euler

    want = values_to_rgb(forward_from_euler(session.layout.grid.euler[session.view.drawn], "tless:II")[:, 1, 0], "turbo")
    assert np.mean(np.all(session.view.points.colors == want, axis=1)) > 0.99
    i = int(session.view.drawn[500])
    p = session.layout.positions[i]
    session.set_visible("glyphs", False)
    assert session.select_ray(p + np.array([0, -5.0, 0]), (0, 1.0, 0)) is not None
    session.set_space("T")
    assert "budget" not in session.view.notes


class _FakeClient:
    """What a session uses of a viser client: the camera's fov, atomic(), notifications."""

    class camera:
        fov = 0.9

    @staticmethod
    def atomic():
        import contextlib

        return contextlib.nullcontext()

    @staticmethod
    def add_notification(*a, **k):
        return None


def test_environment_map_follows_the_reported_webgl_renderer(server, monkeypatch):
    from sarr_viz.app.model import Model
    from sarr_viz.app.session import Session

    model = Model(server.model.files, environment_map=True)
    calls: list = []  # the hdri of every configure_environment_map call (None: off)
    scene = server.viser.scene
    orig = scene.configure_environment_map
    monkeypatch.setattr(scene, "configure_environment_map", lambda hdri="warehouse", **kw: (calls.append(hdri), orig(hdri, **kw))[1])
    for renderer, on in (("ANGLE (Google, Vulkan 1.3.0 (SwiftShader Device (Subzero)), SwiftShader driver)", False), ("ANGLE (NVIDIA GeForce RTX 3080)", True)):
        calls.clear()
        s = Session(model, scene, client=_FakeClient())
        # Off from the start (no image-based lighting until the client says it has a GPU).
        assert calls == [None] and not s.environment_on
        s.set_renderer(renderer)
        assert s.environment_on is on
        assert (calls[-1] is not None) is on


def test_custom_kappa_shipped_kappa_and_bad_kappa(session, panel):
    cls = session.set_kappa("1,1,6")
    assert cls.kappa == (1.0, 1.0, 6.0) and session.settings.sym == "custom:1,1,6"
    assert "custom:1,1,6" in panel.cls.options
    assert lo.boundary_planes(cls.kappa, session.layout)[:2] == [(2, 0.0), (2, 60.0)]
    # A typed kappa that a shipped class has is that class: inf,inf,inf is the sphere.
    sphere = session.set_kappa("inf,inf,inf")
    assert sphere.name == "SPHERE" and session.settings.sym == "SPHERE"
    assert session._glyph.name == "SPHERE" and "SPHERE" in panel.cls_note.content
    before = session.settings
    with pytest.raises(SymmetryError, match="banana"):
        session.set_kappa("1,1,banana")
    assert session.settings == before
    assert session.guarded(lambda: session.set_kappa("0,1,1")) is None
    assert "integer >= 1" in session.error and panel.error.visible
    session.guarded(lambda: session.set_class("tless:II"))
    assert session.error is None and not panel.error.visible


def test_long_error_paths_wrap_in_the_panel(session, panel):
    session.show_error("prediction CSV '" + "/very/long/folder" * 20 + "/x.csv': no such file")
    assert "overflow-wrap:anywhere" in panel.error.content and "&lt;" not in panel.error.content
    session.show_error("<script>")
    assert "<script>" not in panel.error.content and "&lt;script&gt;" in panel.error.content


def test_select_fills_inspect_and_a_fixed_inset(session, panel):
    from sarr_viz.sarr import euler_to_matrix
    from sarr_viz.symmetry import visual_distance

    lay = session.layout
    i = int(np.flatnonzero(np.isclose(lay.angles_deg[:, 2], 250.0) & np.isclose(lay.angles_deg[:, 0], 25.0))[0])
    info = session.select(i)
    np.testing.assert_allclose(info.euler_deg, (25.0, 0.0, 250.0), atol=1e-9)
    np.testing.assert_allclose(info.canonic_deg, (25.0, 0.0, 70.0), atol=1e-9)  # gamma folded by 180
    assert visual_distance(info.R, euler_to_matrix(np.radians(info.canonic_deg)), "tless:II") < 1e-6
    assert info.d_G_deg < 1e-4
    assert f"pose #{i}" in panel.inspect_note.content
    assert session.view.selection  # the markers in the scene
    # The poses themselves are no longer meshes in world space (orbiting lost them):
    names = [getattr(h, "name", "") for h in session.view.selection]
    assert not any(n.endswith("_mesh") for n in names)
    if session.inset_rgb is None:
        pytest.skip(f"offscreen rendering unavailable: {session.depth_error}")
    assert panel.inset.visible and session.inset_rgb.shape[0] == 150
    h, w, _ = session.depth_rgb.shape
    left, right = session.depth_rgb[:, : (w - 4) // 2], session.depth_rgb[:, (w + 4) // 2 :]
    # The glyph is two-fold symmetric about z: raw and canonic pose render (almost) alike.
    assert (left != 255).any(axis=2).mean() > 0.05
    assert np.mean(np.any(np.abs(left.astype(int) - right.astype(int)) > 30, axis=2)) < 0.02
    session.select(None)
    assert session.info is None and not session.view.selection and not panel.inset.visible


def test_glyph_instances_and_rays_select_grid_poses(session):
    idx = session.view.glyph_index
    info = session.select_glyph(7)
    assert info.index == int(idx[7]) and session.selected == int(idx[7])
    with pytest.raises(InputError, match="does not exist"):
        session.select_glyph(len(idx))
    g = session.view.glyph_positions()[12]
    assert session.select_ray(g + np.array([0, -5.0, 0]), (0, 1.0, 0)) == int(idx[12])
    session.set_visible("glyphs", False)
    p = session.layout.positions[5]
    assert session.select_ray(p + np.array([0, -5.0, 0.0]), (0, 1.0, 0)) == 5
    assert session.select_ray((100.0, -5, 100), (0, 1.0, 0)) is None
    session.set_visible("glyphs", True)


def test_space_sparsity_and_canonic_glyph_poses(session):
    from sarr_viz.sarr import canonicalize_euler, euler_to_matrix

    session.set_space("so3", 20.0)
    lay = session.layout
    assert len(lay) == 18**3 and session.view.points.points.shape == (18**3, 3)
    assert session.settings.sparsity == (2, 2, 2)
    session.set_sparsity((3, 3, 3))
    n = len(session.view.glyph_index)
    assert 5**3 <= n <= 7**3
    raw = session.view.glyphs.batched_wxyzs.copy()
    session.set_glyph_pose("canonic")
    can = session.view.glyphs.batched_wxyzs
    e = lay.grid.euler[session.view.glyph_index]
    want = lo.matrix_to_wxyz(euler_to_matrix(canonicalize_euler(e, "tless:II")))
    dots = np.abs(np.sum(can * want, axis=1))  # q and -q are the same rotation
    assert np.all(dots > 1 - 1e-5)
    moved = np.abs(np.sum(can * raw, axis=1)) < 1 - 1e-5
    assert moved.any() and not moved.all()  # gamma >= 180 deg folds, the rest stays
    # The glyph axes (line segments) follow: each glyph's x, y, z along the canonic R's columns.
    seg = session.view.glyph_axes.points.reshape(-1, 3, 2, 3)
    d = seg[:, :, 1] - seg[:, :, 0]
    R = euler_to_matrix(canonicalize_euler(e, "tless:II"))
    np.testing.assert_allclose(d / np.linalg.norm(d, axis=2, keepdims=True), np.swapaxes(R, 1, 2), atol=1e-4)
    with pytest.raises(InputError, match="not offered"):
        session.set_space("so3", 7.0)
    with pytest.raises(InputError, match="unknown space"):
        session.set_space("XYZ")


def test_reset_and_front_camera(server, session):
    session.front_view()
    cam = server.viser.initial_camera
    d = np.asarray(cam.look_at) - np.asarray(cam.position)
    np.testing.assert_allclose(d / np.linalg.norm(d), (0, 1, 0), atol=1e-9)
    session.reset_camera()
    d = np.asarray(cam.look_at) - np.asarray(cam.position)
    assert abs(d[1] / np.linalg.norm(d)) < 0.99  # the default view is oblique


# --------------------------------------------------------------------------------------
# The P2/P4 overlay, against oracles computed here from SPEC §4's definitions


def _oracle_masks(sym: str, space: str, step: float, limit: float, gimbal: np.ndarray):
    """P2 and P4 from the definitions, by brute force over all pairs of a small grid.

    P2 (finite groups): a pose fails where SARR(R @ g) differs from SARR(R) by more than
    1e-6 for an element g of G(kappa), or a visually identical grid pose (d_G < 1e-4 deg)
    has a different SARR.  P4 (grid part): the largest |SARR(R) - SARR(R')| / d_G over
    grid poses within 1.01 steps; the pose fails where that exceeds ``limit``.
    """
    from sarr_viz.grids import make_grid
    from sarr_viz.sarr import forward
    from sarr_viz.symmetry import symmetry_group, visual_distance

    g = make_grid(space, step)
    R = g.matrices
    S = forward(R, sym).reshape(len(R), 6)
    n = len(R)
    G = symmetry_group(sym)
    assert G.is_finite
    p2 = np.zeros(n, bool)
    for el in G.elements:
        p2 |= np.abs(forward(R @ el, sym).reshape(n, 6) - S).max(axis=1) > 1e-6
    L = np.zeros(n)
    for i in range(n):
        d = np.degrees(visual_distance(R[i], R, sym))
        gap = np.abs(S - S[i]).max(axis=1)
        twin = d < 1e-4
        twin[i] = False
        p2[i] |= bool(np.any(gap[twin] > 1e-6))
        near = (d > 1e-4) & (d <= 1.01 * step)
        if near.any():
            L[i] = np.max(np.linalg.norm(S[near] - S[i], axis=1) / np.radians(d[near]))
    return p2, L > limit * 1.05, (L > limit * 0.95) | gimbal


@pytest.mark.parametrize("sym, space, step", [("CUBE", "so3", 30.0), ("CUB_XZ", "so3", 30.0), ("tless:V", "so3", 30.0), ("tless:II", "T", 10.0)])
def test_check_overlay_matches_oracle(session, sym, space, step):
    session.set_space(space, step)
    session.set_class(sym)
    counts = session.set_check(True)
    res = session._check
    p2_app = np.zeros(len(session.layout), bool)
    p2_app[session.violations("p2")] = True
    p4_app = np.zeros(len(session.layout), bool)
    p4_app[session.violations("p4")] = True
    p2, p4_sure, p4_maybe = _oracle_masks(sym, space, step, res.p4.lipschitz_limit, np.asarray(res.gimbal))
    np.testing.assert_array_equal(p2_app, p2)
    assert counts["p2"] == int(p2.sum()) and counts["n"] == len(p2)
    # P4: every pose the oracle finds clearly over the limit is marked (unless P2 already
    # marks it or it is at gimbal lock), and nothing is marked that the oracle finds clearly under.
    sure = p4_sure & ~p2 & ~np.asarray(res.gimbal)
    assert np.all(p4_app[sure]), np.flatnonzero(sure & ~p4_app)[:5]
    small_turn_jumps = np.asarray(res.p4.jump)  # the check's own jump test (1e-6 rad turns)
    only_p4 = p4_app & ~p2
    assert np.all(p4_maybe[only_p4] | small_turn_jumps[only_p4])


def test_check_keeps_sarr_colours_explains_failures_and_notes_zero(session, panel):
    from sarr_viz.app.scene import fade

    session.set_space("so3", 30.0)
    session.set_class("CUBE")  # SARR is known not to hold for the cube on SO(3)
    counts = session.set_check(True)
    assert counts["p2"] > 0
    base = session.base_colors()
    # Violations keep their SARR colours (drawn larger), the rest fade but keep their hue.
    (p2_cloud,) = [h for h in session.view.violations if h.name.endswith("/check/p2")]
    idx = session.violations("p2")
    assert len(session.view.drawn) == len(session.layout)  # so3@30: everything is drawn
    np.testing.assert_array_equal(p2_cloud.colors, base[idx])
    np.testing.assert_array_equal(session.view.points.colors, fade(base))
    assert "P2 (uniqueness) violated" in panel.check_note.content
    # Inspect says why: the partner pose and the SARR difference.
    bad = int(idx[0])
    session.select(bad)
    assert "P2 fails" in session.why and "looks identical" in session.why and "P2 fails" in panel.inspect_note.content
    # A class without violations: a note on the canvas, not silence.
    session.set_space("T", 5.0)
    session.set_class("tless:II")
    counts = session.set_check(True)
    assert counts["p2"] == 0 and counts["p4"] == 0
    assert "hold on all 1,296 poses" in session.view.notes["check"].text
    session.set_check(False)
    assert "check" not in session.view.notes and not session.view.violations
    np.testing.assert_array_equal(session.view.points.colors, session.base_colors())


def test_inspect_names_the_lipschitz_value_where_p4_fails(session):
    """The Inspect text of a P4 failure names the pair it comes from and its ratio |dSARR| / d_G.

    Derived by hand (SPEC §3) for class V (kappa 1,2,1) on T at the T1/T2 seam: the pose
    (5, 0, g) and its neighbour (355, 0, g), which the fold takes to (175, 0, 180 - g).  Their
    SARR differ only in c_alpha (cos 5 vs cos 175) and c_gamma (cos g vs -cos g), and d_G is the
    10 deg turn about x between them (the group's other element, Ry(pi), is farther), so
    L = 2 sqrt(cos^2 5deg + cos^2 g) / (10 deg in radians).
    """
    import re

    session.set_space("T", 5.0)
    session.set_class("tless:V")  # the class-V fold: T crosses alpha = 0 at the T1/T2 seam
    session.set_check(True)
    euler = session._check.grid.euler_deg
    p4 = set(int(k) for k in session.violations("p4"))
    for g in (0.0, 40.0, 90.0, 155.0):
        i = int(np.flatnonzero(np.all(np.isclose(euler, (5.0, 0.0, g)), axis=1))[0])
        expected = 2.0 * math.hypot(math.cos(math.radians(5.0)), math.cos(math.radians(g))) / math.radians(10.0)
        assert i in p4
        session.select(i)
        m = re.search(r"L = \*\*([0-9.e+-]+)\*\*, above the limit ([0-9.e+-]+).*pair with grid pose #(\d+)", session.why)
        assert m and "P4 fails" in session.why, session.why
        assert m.group(1) == f"{expected:.3g}" and f"ratio {expected:.3g}" in session.why
        np.testing.assert_allclose(euler[int(m.group(3))], (355.0, 0.0, g))  # the neighbour across the seam
        assert float(m.group(2)) == 3.0 < expected  # the limit: slack 1.5 x kappa_y 2 / cos(beta = 0)


def test_check_runs_in_the_background_for_browser_clients(server):
    """A browser session does not block on the check: the overlay follows when it is done."""
    import time

    from sarr_viz.app.model import Model
    from sarr_viz.app.session import Session

    model = Model(server.model.files, environment_map=False)
    s = Session(model, server.viser.scene, client=_FakeClient())
    s.set_space("so3", 20.0)
    seen: list[str] = []
    s.changed.connect(seen.append)
    s.set_class("CUBE")
    assert s.set_check(True) == {} and s.check_running == "so3@20"
    deadline = time.monotonic() + 60
    while "check_ready" not in seen and time.monotonic() < deadline:
        time.sleep(0.05)
    assert s._check is not None and s.check_counts["p2"] > 0
    s.close()


def test_object_choice_upload_detection_and_bad_upload(session, panel):
    session.set_object("CUBOID")
    assert session._glyph.name == "CUBOID"
    key = session.upload_mesh("../my prism.ply", _hex_prism_bytes(offset=(12.0, -7.0, 3.0)))
    assert key == "upload:my_prism.ply" and session.settings.obj == key
    assert key in panel.obj.options and len(session.view.glyph_index) > 0
    up = session.upload_info()
    np.testing.assert_allclose(up.offset_mm, (12.0, -7.0, 3.0), atol=1e-6)
    assert up.detection.kappa == (2.0, 2.0, 6.0)  # a hexagonal prism: 6-fold about z, flips
    note = panel.obj_note.content
    assert "recentred" in note and "moved by 14.2" in note and "2,2,6" in note
    assert panel.use_detected.visible and session.settings.sym == "tless:II"
    cls = session.use_detected_kappa()
    assert cls.kappa == (2.0, 2.0, 6.0) and session.sym.kappa == (2.0, 2.0, 6.0)
    before = session.settings
    assert session.guarded(lambda: session.upload_mesh("x.ply", b"garbage")) is None
    assert "upload x.ply" in session.error and session.settings == before
    with pytest.raises(InputError, match="unknown asset"):
        session.set_object("NO_SUCH_ASSET")
    assert session.settings == before
    assert "32 MiB" in panel.upload.hint


def test_upload_panel_plots_the_group_against_the_tolerance(session, panel):
    """The upload record carries ``detect --sweep``'s steps and the Object panel shows them as a plot."""
    session.upload_mesh("prism.ply", _hex_prism_bytes())
    up = session.upload_info()
    assert up.sweep, "no sweep on the upload"
    strict = up.detection.tolerance_mm
    holding = [s for s in up.sweep if s["from_mm"] <= strict <= s["to_mm"]]
    assert holding and holding[0]["group"]["type"] == up.detection.group.type_name  # the sweep agrees with the detection
    assert panel.sweep_plot.visible and panel.sweep_note.visible
    img = np.asarray(panel.sweep_plot.image)
    assert img.shape == (190, 320, 3) and img.dtype == np.uint8 and (img < 128).any()  # drawn, not blank
    assert all(s["group"]["type"] in panel.sweep_note.content for s in up.sweep)
    session.set_object("CUBOID")
    assert not panel.sweep_plot.visible  # a shipped glyph has no sweep


# --------------------------------------------------------------------------------------
# Predictions


def _write_prediction_files(folder: Path) -> dict:
    """A small GT and prediction file (T-LESS objects 5 (class II), 1 (IV), 19 (V)) with
    known errors, and a targets file listing part of the GT."""
    from scipy.spatial.transform import Rotation

    from sarr_viz.io.bop import PoseTable, write_results
    from sarr_viz.sarr import canonicalize
    from sarr_viz.symmetry import class_for_object

    n = 12
    obj = np.array([5, 1, 19] * 4)
    R_gt = Rotation.random(n, random_state=4).as_matrix()
    err_deg = np.linspace(1.0, 60.0, n)
    # Predictions: the canonic ground truth (what AR_C scores against) turned by a known
    # angle about the object's x axis.
    R_can = np.stack([canonicalize(R_gt[i], class_for_object(int(obj[i]), "tless")) for i in range(n)])
    R_pred = R_can @ Rotation.from_rotvec(np.radians(err_deg)[:, None] * np.array([1.0, 0, 0])).as_matrix()
    ids = np.arange(n)
    t = np.zeros((n, 3))
    write_results(folder / "gt.csv", PoseTable(ids // 3, ids % 3 + 1, obj, R_gt, t=t))
    write_results(folder / "pred.csv", PoseTable(ids // 3, ids % 3 + 1, obj, R_pred, score=np.ones(n), t=t))
    targets = [{"scene_id": int(i // 3), "im_id": int(i % 3 + 1), "obj_id": int(obj[i]), "inst_count": 1} for i in range(0, n, 2)]
    (folder / "targets.json").write_text(json.dumps(targets))
    return {"n": n, "obj": obj, "n_targets": len(targets), "err_deg": err_deg}


@pytest.fixture
def pred_server(tmp_path):
    pytest.importorskip("viser")
    from sarr_viz.app.server import ExplorerServer

    info = _write_prediction_files(tmp_path)
    srv = ExplorerServer(port=0, environment_map=False, data_root=tmp_path)
    yield srv, info
    srv.stop()


def test_prediction_cloud_follows_the_space_colours_by_error_and_filters(pred_server):
    from sarr_viz.colors import ERROR_CMAP, ERROR_RANGE_DEG, values_to_rgb
    from sarr_viz.sarr import matrix_to_euler

    srv, info = pred_server
    s = srv.headless_session()
    ps = s.load_predictions("gt.csv", "pred.csv", dataset="tless")
    assert len(ps) == info["n"]
    s.show_all_instances(True)
    gt_cloud = next(h for h in s.view.prediction_cloud if h.name.endswith("all_gt"))
    R_gt = ps.result.gt.R[ps.task.gt_index[ps.filtered("all")]]
    want_T = lo.display_angles(matrix_to_euler(R_gt), "T") * lo.SCENE_UNITS_PER_DEG
    np.testing.assert_allclose(gt_cloud.points, want_T, atol=1e-5)
    s.set_space("so3", 10.0)
    gt_cloud = next(h for h in s.view.prediction_cloud if h.name.endswith("all_gt"))
    want_so3 = lo.display_angles(matrix_to_euler(R_gt), "so3") * lo.SCENE_UNITS_PER_DEG
    assert not np.allclose(want_T, want_so3)  # some alpha above 180 deg: the spaces differ
    np.testing.assert_allclose(gt_cloud.points, want_so3, atol=1e-5)
    # Lines coloured by the error e of each instance.
    lines = next(h for h in s.view.prediction_cloud if h.name.endswith("all_lines"))
    e = ps.task.error_deg[ps.filtered("all")]
    np.testing.assert_array_equal(lines.colors[:, 0], values_to_rgb(e, ERROR_CMAP, *ERROR_RANGE_DEG))
    np.testing.assert_allclose(np.sort(e), np.sort(info["err_deg"]), atol=1e-6)  # the errors made
    assert len(np.unique(lines.colors[:, 0], axis=0)) > 3
    # Filter by object and by class: the list, the rank and the cloud follow.
    assert s.set_prediction_filter("object:5") == int(np.sum(info["obj"] == 5))
    gt_cloud = next(h for h in s.view.prediction_cloud if h.name.endswith("all_gt"))
    assert len(gt_cloud.points) == int(np.sum(info["obj"] == 5))
    assert s.select_instance(0).obj_id == 5
    assert s.set_prediction_filter("class:tless:IV") == int(np.sum(info["obj"] == 1))
    assert "class:tless:V" in ps.filters() and "object:19" in ps.filters()
    with pytest.raises(InputError, match="unknown filter"):
        s.set_prediction_filter("colour:red")


def test_instance_rank_is_clamped_with_a_message(pred_server):
    srv, info = pred_server
    s = srv.headless_session()
    panel = srv.panel(s)
    s.load_predictions("gt.csv", "pred.csv", dataset="tless")
    inst = s.select_instance(10**6)
    assert inst.rank == info["n"] - 1 and "outside 1..12" in s.prediction_message
    assert "outside 1..12" in panel.pred_note.content
    assert s.select_instance(-5).rank == 0
    s.select_instance(2)
    assert s.prediction_message is None


def test_failed_load_clears_loading_and_targets_file_restricts_gt(pred_server):
    srv, info = pred_server
    s = srv.headless_session()
    panel = srv.panel(s)
    panel.gt.value = "gt.csv"
    panel.pred.value = "missing.csv"
    panel._load_predictions()
    assert "loading" not in panel.pred_note.content and "Load failed" in panel.pred_note.content
    assert "relative paths start at the data root" in s.error
    ps = s.load_predictions("gt.csv", "pred.csv", dataset="tless", targets="targets.json")
    assert len(ps) == info["n_targets"] and "targets.json" in ps.summary_markdown()
    assert "Relative paths start at the data root" in panel.paths_note.content


@pytest.mark.skipif(not SHARED.is_dir(), reason="reference data ../shared/data not present")
def test_reference_predictions_sorted_by_error_with_published_ar_c(session):
    ps = session.load_predictions(
        "data/reference/tless/tless_gt_bop19_canonic-test.csv",
        "data/reference/tless/predictions/vidal-sensors18_tless-test.csv",
        dataset="tless",
    )
    errs = [ps.instance(r).error_deg for r in range(len(ps))]
    assert len(ps) == 6423 and errs == sorted(errs, reverse=True)
    assert abs(ps.task.ar_c - 19.5) < 0.6  # the published ViVo AR_C of this submission
    assert [n for n, _, _ in ps.instance(0).poses()] == ["ground truth", "canonic GT", "prediction"]
    inst = session.select_instance(len(ps) - 1)
    assert inst.error_deg == min(errs)
    with pytest.raises(InputError, match="outside the readable folders"):
        session.load_predictions("../../etc/passwd", "x.csv", dataset="tless")


def test_bad_csv_is_an_error_in_the_gui(tmp_path):
    from sarr_viz.app.server import ExplorerServer

    bad = tmp_path / "bad_pred.csv"
    bad.write_text("scene_id,im_id,obj_id,score,R,t,time\n1,2,3,1,not numbers,0 0 0,-1\n")
    srv = ExplorerServer(port=0, environment_map=False, data_root=tmp_path)
    try:
        s = srv.headless_session()
        assert s.guarded(lambda: s.load_predictions("bad_pred.csv", "bad_pred.csv", dataset="tless")) is None
        assert "bad_pred.csv:2" in s.error and srv.panel(s).error.visible
        assert s.predictions is None
        with socket.create_connection(("127.0.0.1", srv.port), timeout=5):
            pass
    finally:
        srv.stop()


# --------------------------------------------------------------------------------------
# The server and the CLI


def test_taken_port_falls_back_and_binds_localhost(server):
    from sarr_viz.app.server import READY_PREFIX, ExplorerServer

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        srv = ExplorerServer(port=port, environment_map=False)
        try:
            assert srv.port != port and srv.host == "127.0.0.1"
            out = io.StringIO()
            srv.announce(out)
            assert out.getvalue() == f"{READY_PREFIX}http://127.0.0.1:{srv.port}\n"
            with socket.create_connection(("127.0.0.1", srv.port), timeout=5):
                pass
        finally:
            srv.stop()


def test_initial_settings_validate_options():
    from sarr_viz.app.server import initial_settings

    assert initial_settings().space == "T"
    assert initial_settings("V").space == "T1"
    assert initial_settings("itodd:IX").space == "so3"
    assert initial_settings("1,1,6", space="so3", step=5).step == 5.0
    with pytest.raises(InputError, match="not offered"):
        initial_settings(step=7)
    with pytest.raises(InputError, match="unknown component"):
        initial_settings(component="q_w")
    with pytest.raises(SymmetryError):
        initial_settings("XVII")


def test_serving_does_not_import_torch():
    """torch took most of the start-up; the explorer computes with numpy."""
    code = (
        "import sys\n"
        "from sarr_viz.app.server import ExplorerServer\n"
        "s = ExplorerServer(port=0, environment_map=False)\n"
        "s._warm.join()\n"
        "h = s.headless_session(); h.set_space('so3', 10.0); h.set_class('CUBE')\n"
        "s.stop()\n"
        "print('torch' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1] == "False"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_cli_serve_prints_ready_line_and_stops_on_ctrl_c():
    port = _free_port()
    # Ctrl-C as in a terminal: the child gets SIGINT's default action even where this test runs in
    # a background job (a shell starts those with SIGINT ignored, and Python then keeps it ignored).
    proc = subprocess.Popen(
        [sys.executable, "-m", "sarr_viz", "serve", "--port", str(port), "--no-envmap"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        line = proc.stdout.readline()
        assert line == f"sarr-viz explorer ready: http://127.0.0.1:{port}\n", (line, proc.poll())
        with socket.create_connection(("127.0.0.1", port), timeout=15):
            pass
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)  # drains both pipes while it waits (a full pipe would block)
        assert proc.returncode == 0, (proc.returncode, err[-2000:])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


# --------------------------------------------------------------------------------------
# Any rotation group, harmonic components, orbits, the sphere view (issues 11.5, 15.2)


def test_angle_to_rgb_is_the_cyclic_hue_of_the_orbit_figures():
    import matplotlib

    from sarr_viz.colors import angle_to_rgb
    from sarr_viz.plot.so3 import hue_colors

    psi = np.linspace(-3 * np.pi, 5 * np.pi, 997)
    got = angle_to_rgb(psi)
    assert got.dtype == np.uint8 and got.shape == (997, 3)
    rgba = matplotlib.colormaps["hsv"](np.mod(psi, 2 * np.pi) / (2 * np.pi))
    np.testing.assert_array_equal(got, np.floor(rgba[:, :3] * 255 + 0.5))
    np.testing.assert_array_equal(got, np.floor(hue_colors(psi)[:, :3] * 255 + 0.5))  # the figures' mapping
    np.testing.assert_array_equal(angle_to_rgb(np.array([0.0, 2 * np.pi, -2 * np.pi])), [[255, 0, 0]] * 3)  # cyclic


def test_sphere_directions_poses_and_error_arcs():
    from sarr_viz.app import sphere as sp
    from sarr_viz.groups import parse_group
    from sarr_viz.orbits import shown_axis

    lay = sp.sphere_layout(4000, 80)
    d = lay.directions
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    octant = (d > 0).astype(int) @ np.array([1, 2, 4])
    counts = np.bincount(octant, minlength=8)
    assert counts.min() > 450 and counts.max() < 550  # nearly uniform
    assert 60 <= len(lay.glyph_index) <= 80 and len(np.unique(lay.glyph_index)) == len(lay.glyph_index)
    a, b, _ = shown_axis(parse_group("D6@0.3,-0.2,0.5"), "main")
    psi = math.radians(40.0)
    Q = sp.sphere_poses(d, psi, a, b)
    np.testing.assert_allclose(Q @ np.swapaxes(Q, 1, 2), np.broadcast_to(np.eye(3), Q.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(Q), 1.0, atol=1e-12)
    np.testing.assert_allclose(Q @ a, d, atol=1e-12)  # the shown axis points along d
    # The in-plane angle (SPEC of the orbit views): Q b measured about d from the local north.
    north = np.array([0.0, 0.0, 1.0]) - d[:, 2:3] * d
    north /= np.linalg.norm(north, axis=1, keepdims=True)
    t = Q @ b
    got = np.arctan2(np.sum(np.cross(north, t) * d, axis=1), np.sum(north * t, axis=1))
    np.testing.assert_allclose(np.mod(got - psi + np.pi, 2 * np.pi) - np.pi, 0.0, atol=1e-9)
    # Great-circle arcs: on the sphere, from p to q, joined, no segment longer than 8 deg.
    p, q = d[:50], d[-50:]
    seg, owner = sp.arc_segments(p, q)
    np.testing.assert_allclose(np.linalg.norm(seg, axis=2), 1.0, atol=1e-12)
    for k in range(50):
        s_k = seg[owner == k]
        np.testing.assert_allclose(s_k[0, 0], p[k], atol=1e-12)
        np.testing.assert_allclose(s_k[-1, 1], q[k], atol=1e-12)
        np.testing.assert_allclose(s_k[1:, 0], s_k[:-1, 1], atol=1e-12)
        assert np.degrees(np.arccos(np.clip(np.sum(s_k[:, 0] * s_k[:, 1], axis=1), -1, 1))).max() <= 8.0 + 1e-9
    seg, owner = sp.arc_segments(np.array([[0, 0, 1.0]]), np.array([[0, 0, -1.0]]))  # antipodal: still an arc
    np.testing.assert_allclose(np.linalg.norm(seg, axis=2), 1.0, atol=1e-12)
    np.testing.assert_allclose(seg[-1, 1], (0, 0, -1.0), atol=1e-12)


def test_symmetry_choices_cover_named_typed_and_kappa_groups():
    from scipy.spatial.transform import Rotation

    from sarr_viz import harmonic
    from sarr_viz.app.choice import GROUP_OPTIONS, orbit_elements, parse_typed_group, symmetry_choice
    from sarr_viz.sarr import COMPONENTS

    assert {f"group:{g}" for g in ("T", "O", "I", "D6", "C4", "Cinf", "Dinf")} <= set(GROUP_OPTIONS)
    T = symmetry_choice("group:T")
    assert T.cls is None and T.components == tuple("h:" + n for n in harmonic.component_names("T")) and len(T.components) == 7
    D6 = symmetry_choice("group:D6")  # a kappa expresses D6: 2,2,6
    assert D6.cls is not None and D6.cls.kappa == (2.0, 2.0, 6.0) and D6.components[:6] == COMPONENTS and len(D6.harmonic) == 13
    assert symmetry_choice("tless:II").cls.kappa == (1.0, 1.0, 2.0)
    for name, order in (("group:T", 12), ("group:O", 24), ("group:I", 60), ("group:D6", 12), ("group:C4", 4), ("group:Cinf", 24), ("group:Dinf", 48)):
        assert len(orbit_elements(symmetry_choice(name).group)) == order, name
    F = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    framed = parse_typed_group("T@0.1,0.2,0.3")
    want = F @ Rotation.create_group("T").as_matrix() @ F.T
    for g in want:  # the same set of rotations
        assert np.min(np.linalg.norm(framed.elements - g, axis=(1, 2))) < 1e-9
    with pytest.raises(InputError, match="no group given"):
        parse_typed_group("  ")
    with pytest.raises(InputError, match="not read from the browser"):
        parse_typed_group("group:../../etc/x.json")
    for bad in ("T@1,2", "Q7", "C0"):
        with pytest.raises(SymmetryError, match=bad.split("@")[0]):
            parse_typed_group(bad)


def _scipy_rotations(euler: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("XYZ", euler).as_matrix()  # intrinsic XYZ (SPEC §1)


def test_group_without_kappa_is_coloured_by_its_harmonic_embedding(session, panel):
    from scipy.spatial.transform import Rotation

    from sarr_viz import harmonic
    from sarr_viz.colors import values_to_rgb
    from sarr_viz.sarr import COMPONENTS

    session.set_space("so3", 20.0)
    session.set_class("group:T")
    comps = session.choice.components
    assert session.settings.component == comps[0] and tuple(panel.component.options) == comps
    assert not set(COMPONENTS) & set(panel.component.options)
    R = _scipy_rotations(session.layout.grid.euler[session.euler.drawn])
    half = 1.0 / 255.0  # half a colormap entry on [-1, 1]: float32 storage may round to either neighbour
    for k in (0, 4):
        session.set_component(comps[k])
        v = harmonic.encode(R, "T")[:, k]
        near = [np.all(session.euler.points.colors == values_to_rgb(v + dv, "turbo"), axis=1) for dv in (-half, 0.0, half)]
        assert np.all(near[0] | near[1] | near[2]) and near[1].mean() > 0.9
    # No kappa: no boundaries (the canvas says so), no check, no SARR components.
    assert session.planes == [] and "symmetry boundaries: none" in session.euler.notes["boundaries"].text
    assert "no per-axis κ" in panel.cls_note.content and "T (order 12)" in panel.cls_note.content
    with pytest.raises(InputError, match="no kappa"):
        session.set_check(True)
    assert panel.check.disabled
    with pytest.raises(InputError, match="no SARR components"):
        session.set_component("s_gamma")
    assert session._glyph.name == "TETRAHEDRON"
    # Canonic glyphs: the orbit member nearest the identity (largest trace over R g).
    session.set_glyph_pose("canonic")
    G = Rotation.create_group("T").as_matrix()
    Rg = _scipy_rotations(session.layout.grid.euler[session.euler.glyph_index])[:, None] @ G
    best = Rg[np.arange(len(Rg)), np.argmax(np.trace(Rg, axis1=2, axis2=3), axis=1)]
    want = Rotation.from_matrix(best).as_quat(scalar_first=True)
    assert np.all(np.abs(np.sum(session.euler.glyphs.batched_wxyzs * want, axis=1)) > 1 - 1e-5)
    # Back to a kappa class: SARR returns; a harmonic component it lacks falls back to s_gamma.
    session.set_class("tless:II")
    assert session.settings.component == "s_gamma" and tuple(panel.component.options[:6]) == COMPONENTS


def _set_of_rows(a: np.ndarray, b: np.ndarray, atol: float) -> bool:
    """Whether every row of ``a`` has a row of ``b`` within ``atol`` and the counts agree."""
    a, b = np.asarray(a, float).reshape(len(a), -1), np.asarray(b, float).reshape(len(b), -1)
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    return len(a) == len(b) and bool(np.all(d.min(axis=1) < atol)) and bool(np.all(d.min(axis=0) < atol))


@pytest.mark.parametrize("name, scipy_group, order", [("tless:II", "C2", 2), ("group:O", "O", 24), ("group:I", "I", 60), ("group:Cinf", None, 24), ("group:Dinf", None, 48)])
def test_selecting_a_pose_shows_its_whole_orbit_as_ghost_glyphs(session, panel, name, scipy_group, order):
    from scipy.spatial.transform import Rotation

    from sarr_viz.symmetry import resolve_group, visual_distance

    session.set_space("so3", 30.0)
    session.set_class(name)
    info = session.select_glyph(3)
    ghosts = next(h for h in session.euler.orbit if h.name.endswith("/orbit/ghosts"))
    q = np.asarray(ghosts.batched_wxyzs, np.float64)
    assert len(q) == order and session.orbit_shown == order
    R = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    if scipy_group is not None:  # exactly {R g : g in G}, G as scipy builds it
        want = info.R @ Rotation.create_group(scipy_group).as_matrix()
        assert _set_of_rows(R, want, 1e-5)
        # Each ghost sits at the Euler angles of its own R g (compared as rotations: at gimbal
        # lock the angles are not unique).
        at = _scipy_rotations(np.radians(np.asarray(ghosts.batched_positions, np.float64) / lo.SCENE_UNITS_PER_DEG))
        assert _set_of_rows(at, want, 1e-4)
        assert f"|G| = {order}" in panel.inspect_note.content
    else:  # a sample of the continuous orbit: every ghost looks like R, and they are distinct
        group = resolve_group(name, prefer="group")
        assert np.max(np.degrees(visual_distance(info.R, R, group))) < 1e-3  # float32 quaternions
        gaps = np.degrees(np.arccos(np.clip((np.einsum("aij,bij->ab", R, R) - 1) / 2, -1, 1)))
        assert np.min(gaps + 360 * np.eye(order)) > 1.0
        assert "infinite" in panel.inspect_note.content
    assert len(np.unique(np.asarray(ghosts.batched_colors), axis=0)) > 1  # tinted by in-plane angle
    session.set_visible("orbit", False)
    assert not ghosts.visible
    session.select(None)
    assert session.euler.orbit == [] and session.orbit_shown == 0


def test_sphere_view_switches_without_rebuilding_and_shows_uniqueness(session, panel, monkeypatch):
    euler_points = session.euler.points
    session.set_view("sphere")
    sph = session.sphere
    assert session.view is sph and sph.active and not session.euler.active
    assert not euler_points.visible and sph.points.visible and len(sph.points.points) == 4000
    assert panel.view_kind.value == "Sphere" and not panel.psi.disabled
    np.testing.assert_allclose(sph.poses @ np.array([0.0, 0.0, 1.0]), sph.layout.directions, atol=1e-12)  # class II: z shown
    # Uniqueness on the sphere: the 2-fold turn about z takes psi to psi + 180 deg (same colours);
    # an asymmetric class gives different colours there.
    for name, same in (("tless:II", True), ("tless:I", False)):
        session.set_class(name)
        session.set_psi(30)
        c30 = np.asarray(sph.points.colors).copy()
        session.set_psi(210)
        c210 = np.asarray(sph.points.colors)
        agree = np.mean(np.all(c30 == c210, axis=1))
        assert (agree > 0.99) if same else (agree < 0.5), (name, agree)
    # Switching back and forth sends visibility only: no point cloud, mesh or label again.
    sent = _record(session, monkeypatch)
    session.set_view("euler")
    session.set_view("sphere")
    session.set_view("euler")
    assert sent and {type(m).__name__ for m in sent} == {"SetSceneNodeVisibilityMessage"}
    assert session.euler.points is euler_points and euler_points.visible and not sph.points.visible
    # Every change reaches both views (the hidden one too).
    before = (np.asarray(euler_points.colors).copy(), np.asarray(sph.points.colors).copy())
    session.set_component("c_gamma")
    assert not np.array_equal(before[0], euler_points.colors) and not np.array_equal(before[1], sph.points.colors)


def test_a_click_on_the_sphere_selects_that_pose_and_draws_its_orbit(session, panel):
    from scipy.spatial.transform import Rotation

    session.set_class("group:O")
    session.set_view("sphere")
    sph = session.sphere
    session.set_visible("glyphs", False)  # hit a point, not a glyph
    i = 1234
    d = sph.layout.directions[i]
    assert session.select_ray(3.0 * sph.layout.radius * d, -d) == i
    np.testing.assert_allclose(session.info.R, sph.poses[i], atol=1e-12)
    assert "sphere direction #1234" in panel.inspect_note.content and "|G| = 24" in panel.inspect_note.content
    markers = next(h for h in sph.orbit if h.name.endswith("/orbit/markers"))
    Rg = sph.poses[i] @ Rotation.create_group("O").as_matrix()
    want = (Rg @ sph.a) * sph.layout.radius * 1.01
    assert _set_of_rows(np.asarray(markers.points), want, 1e-5)  # the directions R g a of the 24 copies
    assert len(next(h for h in sph.orbit if h.name.endswith("ghosts")).batched_wxyzs) == 24
    assert len(next(h for h in session.euler.orbit if h.name.endswith("ghosts")).batched_wxyzs) == 24  # both views
    session.set_visible("glyphs", True)
    g = sph.glyph_positions()[5]
    session.select_ray(3.0 * g, -g / np.linalg.norm(g))
    np.testing.assert_allclose(session.info.R, sph.poses[sph.glyph_index[5]], atol=1e-12)


def test_predictions_on_the_sphere_join_shown_axis_directions_by_error_arcs(pred_server):
    from sarr_viz.colors import ERROR_CMAP, ERROR_RANGE_DEG, values_to_rgb

    srv, info = pred_server
    s = srv.headless_session()
    ps = s.load_predictions("gt.csv", "pred.csv", dataset="tless")
    s.show_all_instances(True)
    s.set_view("sphere")
    sph = s.sphere
    k = ps.filtered("all")
    R_gt = ps.result.gt.R[ps.task.gt_index[k]]
    R_pred = ps.result.pred.R[ps.task.pred_index[k]]
    # Each object's shown axis is its class's main axis (SPEC §2): II 2-fold z, IV continuous z, V 2-fold y.
    axis = {5: (0, 0, 1.0), 1: (0, 0, 1.0), 19: (0, 1.0, 0)}
    a = np.array([axis[int(o)] for o in ps.task.obj_id[k]])
    r = sph.layout.radius * 1.004
    nodes = {h.name.rsplit("/", 1)[1]: h for h in sph.prediction_cloud}
    np.testing.assert_allclose(nodes["all_gt"].points, np.einsum("kij,kj->ki", R_gt, a) * r, atol=1e-5)
    np.testing.assert_allclose(nodes["all_pred"].points, np.einsum("kij,kj->ki", R_pred, a) * r, atol=1e-5)
    seg = np.asarray(nodes["all_lines"].points, np.float64)
    np.testing.assert_allclose(np.linalg.norm(seg, axis=2), r, atol=1e-5)  # arcs on the sphere, not chords
    e = ps.task.error_deg[k]
    assert {tuple(c) for c in np.asarray(nodes["all_lines"].colors)[:, 0]} == {tuple(c) for c in values_to_rgb(e, ERROR_CMAP, *ERROR_RANGE_DEG)}
    assert len(s.euler.prediction_cloud) == 3 and not s.euler.prediction_cloud[0].visible  # kept, hidden


def test_lenient_load_reads_a_headerless_csv_and_a_malformed_t(tmp_path):
    from sarr_viz.app.server import ExplorerServer

    info = _write_prediction_files(tmp_path)
    lines = (tmp_path / "gt.csv").read_text().splitlines(keepends=True)
    (tmp_path / "gt_noheader.csv").write_text("".join(lines[1:]))
    rows = (tmp_path / "pred.csv").read_text().splitlines(keepends=True)
    f = rows[2].split(",")
    f[5] = "0 zero 0"  # line 3: t is not three numbers
    rows[2] = ",".join(f)
    (tmp_path / "pred_bad_t.csv").write_text("".join(rows))
    srv = ExplorerServer(port=0, environment_map=False, data_root=tmp_path)
    try:
        s = srv.headless_session()
        panel = srv.panel(s)
        strict = s.load_predictions("gt.csv", "pred.csv", dataset="tless")
        for gt, pred, what in (("gt_noheader.csv", "pred.csv", "no header row"), ("gt.csv", "pred_bad_t.csv", "pred_bad_t.csv:3")):
            assert s.guarded(lambda gt=gt, pred=pred: s.load_predictions(gt, pred, dataset="tless")) is None
            assert what in s.error, s.error
        panel.gt.value, panel.pred.value = "gt_noheader.csv", "pred_bad_t.csv"
        panel.lenient.value = True
        panel._load_predictions()
        ps = s.predictions
        assert ps is not None and ps.lenient and len(ps) == info["n"] and s.error is None
        assert abs(ps.task.ar_c - strict.task.ar_c) < 1e-9  # t is not scored: the same figures
        notes = " | ".join(ps.notes)
        assert "gt_noheader.csv: read leniently: no header row: read in BOP column order" in notes
        assert "pred_bad_t.csv: read leniently: 1 malformed t ignored (line 3)" in notes
        assert "no header row" in panel.pred_note.content and "malformed t ignored (line 3)" in panel.pred_note.content
    finally:
        srv.stop()


def _tetrahedron_ply() -> bytes:
    from sarr_viz.geometry import platonic_solid

    return platonic_solid("tetrahedron").export(file_type="ply")


def test_upload_offers_the_detected_group_and_says_what_its_kappa_misses(session, panel):
    session.upload_mesh("tet.ply", _tetrahedron_ply())
    det = session.upload_info().detection
    assert det.group.type_name == "T" and det.group.order == 12 and not det.kappa_exact
    note = panel.obj_note.content
    assert "detected group **T (order 12)" in note and "covers only part" in note and "4 of 12" in note
    assert "rule: strict" in note  # the detection report (det.summary())
    assert panel.use_detected_group.visible and not panel.use_detected.visible
    with pytest.raises(InputError, match="4 of 12"):
        session.use_detected_kappa()
    choice = session.use_detected_group()
    assert choice.group.type_name == "T" and choice.cls is None and session.settings.sym.startswith("group:T")
    assert session.settings.sym in panel.cls.options and session._glyph.name == "upload:tet.ply"
    session.select_glyph(0)
    assert session.orbit_shown == 12


def test_typed_group_spec_turns_the_glyph_and_bad_specs_are_one_line_errors(session, panel):
    from scipy.spatial.transform import Rotation

    panel.group_text.value = "T@0.1,0.2,0.3"
    session.guarded(lambda: session.set_group(panel.group_text.value))
    assert session.error is None and session.settings.sym.startswith("group:T@0.1,0.2,0.3")
    g = session._glyph
    assert g.name == "TETRAHEDRON@0.1,0.2,0.3"
    # The glyph has exactly the typed group's symmetry: every F g F^T maps its vertices onto themselves.
    F = Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix()
    V = np.asarray(g.vertices, np.float64)
    for h in F @ Rotation.create_group("T").as_matrix() @ F.T:
        assert _set_of_rows(V @ h.T, V, 1e-3)
    before = session.settings
    for bad, what in (("T@1,2", "T@1,2"), ("Q7", "Q7"), ("group:models/x.json", "not read from the browser")):
        assert session.guarded(lambda bad=bad: session.set_group(bad)) is None
        assert what in session.error and "\n" not in session.error and panel.error.visible
        assert session.settings == before


def test_initial_settings_take_groups_views_and_harmonic_components():
    from sarr_viz.app.server import initial_settings

    st = initial_settings("group:T", view="sphere")
    assert st.sym == "group:T" and st.space == "so3" and st.view == "sphere" and st.component.startswith("h:l3")
    assert initial_settings("group:O", component="h:l4 m0").component == "h:l4 m0"
    with pytest.raises(InputError, match="c_alpha"):
        initial_settings("group:T", component="c_alpha")
    with pytest.raises(InputError, match="unknown view"):
        initial_settings(view="cube")
    with pytest.raises(SymmetryError, match="Q7"):
        initial_settings("group:Q7")


# --------------------------------------------------------------------------------------
# The predictions overlay, readable (issue 21.3)


def test_shortest_way_segments_wrap_across_the_nearest_edge():
    rng = np.random.default_rng(3)
    low = lo.display_low("so3")
    a = rng.uniform(0, 1, (400, 3)) * 360 + np.asarray(low)
    b = rng.uniform(0, 1, (400, 3)) * 360 + np.asarray(low)
    seg, owner = lo.wrapped_segments(a, b, low)
    assert set(owner.tolist()) == set(range(400)) and len(seg) > 400  # some pairs wrap
    # Every piece lies in the box and is short: no line across the whole box.
    assert (seg >= np.asarray(low) - 1e-9).all() and (seg <= np.asarray(low) + 360 + 1e-9).all()
    length = np.abs(seg[:, 1] - seg[:, 0]).max(axis=1)
    assert length.max() <= 180 + 1e-9
    # The pieces of each pair add up to the shortest change on the torus.
    shortest = np.linalg.norm(np.mod(b - a + 180, 360) - 180, axis=1)
    total = np.bincount(owner, weights=np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), minlength=400)
    np.testing.assert_allclose(total, shortest, atol=1e-6)
    # First piece starts at the GT, last ends at the prediction.
    first = np.r_[True, owner[1:] != owner[:-1]]
    last = np.r_[owner[1:] != owner[:-1], True]
    np.testing.assert_allclose(seg[first, 0], a, atol=1e-9)
    np.testing.assert_allclose(seg[last, 1], b, atol=1e-9)


def test_overlay_colours_by_d_g_caps_samples_filters_by_range_and_highlights(pred_server):
    from sarr_viz.colors import ERROR_CMAP, ERROR_RANGE_DEG, values_to_rgb

    srv, info = pred_server
    s = srv.headless_session()
    panel = srv.panel(s)
    ps = s.load_predictions("gt.csv", "pred.csv", dataset="tless")
    s.show_all_instances(True)
    ov = s.overlay
    assert ov.color_by == "dG" and len(ov) == info["n"]
    np.testing.assert_allclose(ov.value, ps.task.visual_error_deg[ov.positions])
    lines = next(h for h in s.view.prediction_cloud if h.name.endswith("all_lines"))
    assert {tuple(c) for c in lines.colors[:, 0]} == {tuple(c) for c in values_to_rgb(ov.value, ERROR_CMAP, *ERROR_RANGE_DEG)}
    # No line crosses the whole box: every segment is at most half a turn per axis.
    seg = np.asarray(lines.points, np.float64) / lo.SCENE_UNITS_PER_DEG
    assert np.abs(seg[:, 1] - seg[:, 0]).max() <= 180 + 1e-3
    # e instead, and a cap with a fixed sample.
    ov = s.set_overlay(color_by="e", cap=5)
    assert ov.color_by == "e" and len(ov) == 5 and ov.total == info["n"]
    np.testing.assert_allclose(ov.value, ps.task.error_deg[ov.positions])
    assert "showing 5 of 12 instances" in panel.overlay_status.content
    assert np.array_equal(s.set_overlay(cap=5).positions, ov.positions)  # the same sample every time
    gt_cloud = next(h for h in s.view.prediction_cloud if h.name.endswith("all_gt"))
    assert len(gt_cloud.points) == 5
    # An error range keeps only the instances whose coloured error lies in it.
    ov = s.set_overlay(cap=2000, error_range=(20.0, 50.0))
    assert len(ov) == int(np.sum((info["err_deg"] >= 20) & (info["err_deg"] <= 50))) and ((ov.value >= 20) & (ov.value <= 50)).all()
    # The selected instance is highlighted where the overlay draws it.
    inst = s.select_instance(3)
    nodes = {h.name.rsplit("/", 1)[1]: h for h in s.view.prediction_highlight}
    assert {"selected_gt", "selected_gt_ring", "selected_pred", "selected_line"} <= set(nodes)
    np.testing.assert_allclose(nodes["selected_gt"].points[0], s.view.place(inst.R_gt_canonic), atol=1e-5)
    assert nodes["selected_gt_ring"].point_size > gt_cloud.point_size
    s.set_overlay(point_scale=2.0, line_width=4.0)
    lines = next(h for h in s.view.prediction_cloud if h.name.endswith("all_lines"))
    assert lines.thickness == 4.0
    for bad, msg in (({"color_by": "rgb"}, "dG or e"), ({"error_range": (50.0, 10.0)}, "error range"), ({"cap": 0}, "at least 1"),
                     ({"point_scale": 50.0}, "point size")):
        with pytest.raises(InputError, match=msg):
            s.set_overlay(**bad)
    s.show_all_instances(False)
    assert s.overlay is None and not s.view.prediction_highlight


def test_track_in_the_sphere_view_follows_the_frame_slider(tmp_path):
    """Issue 21.2: one object's predictions over a scene's frames, raw and tracked, with the frame slider."""
    from scipy.spatial.transform import Rotation as Rot

    from sarr_viz.app.server import ExplorerServer
    from sarr_viz.groups import group_distance
    from sarr_viz.io.bop import PoseTable, write_results
    from sarr_viz.symmetry import class_for_object

    n = 20
    truth = Rot.from_rotvec(np.radians(3.0) * np.arange(n)[:, None] * np.array([0.3, 0.5, 0.2])).as_matrix()
    flip = Rot.from_rotvec(np.pi * (np.arange(n) % 3 == 1)[:, None] * np.array([0, 0, 1.0])).as_matrix()  # class II copies
    t = np.tile([10.0, 0.0, 700.0], (n, 1))
    ids = np.arange(n)
    write_results(tmp_path / "gt.csv", PoseTable(np.ones(n, int), ids, np.full(n, 5), truth, t=t))
    write_results(tmp_path / "pred.csv", PoseTable(np.ones(n, int), ids, np.full(n, 5), truth @ flip, score=np.ones(n), t=t))
    srv = ExplorerServer(port=0, environment_map=False, data_root=tmp_path)
    try:
        s = srv.headless_session()
        panel = srv.panel(s)
        s.load_predictions("gt.csv", "pred.csv", dataset="tless")
        path = s.show_track(1, 5)
        assert s.settings.view == "sphere" and path.n_tracks == 1 and path.flips.sum() > 0 and not path.tracked_flips.any()
        group = class_for_object(5, "tless").group()
        assert np.degrees(group_distance(path.tracked, path.raw, group)).max() < 1e-6
        nodes = {h.name.rsplit("/", 1)[1]: h for h in s.sphere.track_nodes}
        assert {"raw_path", "tracked_path", "raw_spokes", "tracked_spokes", "raw_current", "tracked_current"} <= set(nodes)
        assert len(nodes["tracked_spokes"].points) == n  # every frame drawn at the last frame
        assert "Flips so far: raw" in panel.track_note.content and "tracked 0" in panel.track_note.content
        s.set_track_frame(4)
        nodes = {h.name.rsplit("/", 1)[1]: h for h in s.sphere.track_nodes}
        assert len(nodes["tracked_spokes"].points) == 5 and "frame 5/20" in panel.track_note.content
        np.testing.assert_allclose(nodes["tracked_current"].points[0] / np.linalg.norm(nodes["tracked_current"].points[0]),
                                   path.tracked[4] @ np.array([0, 0, 1.0]), atol=1e-5)
        s.set_shown_axis("x")  # the tracked spokes move with the axis, raw ones jump at the flips
        s.clear_track()
        assert not s.sphere.track_nodes and s.track is None
        with pytest.raises(InputError, match="no scene 9"):
            s.show_track(9, 5)
    finally:
        srv.stop()



def test_track_of_another_object_reuses_the_tracked_file(tmp_path, monkeypatch):
    """The file is tracked once (seconds on Vidal's T-LESS file): the next object's track shows
    without linking the file again, and is the one track_path gives from scratch."""
    from scipy.spatial.transform import Rotation

    from sarr_viz import track
    from sarr_viz.app.server import ExplorerServer
    from sarr_viz.io.bop import PoseTable, read_results, write_results
    from sarr_viz.mapping import ClassMap

    n = 12
    R = Rotation.random(2 * n, random_state=7).as_matrix()
    t = np.tile([10.0, 0.0, 700.0], (2 * n, 1)) + np.repeat([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0]], n, axis=0)
    ids, obj = np.tile(np.arange(n), 2), np.repeat([5, 6], n)
    write_results(tmp_path / "gt.csv", PoseTable(np.ones(2 * n, int), ids, obj, R, t=t))
    write_results(tmp_path / "pred.csv", PoseTable(np.ones(2 * n, int), ids, obj, R, score=np.ones(2 * n), t=t))
    srv = ExplorerServer(port=0, environment_map=False, data_root=tmp_path)
    try:
        s = srv.headless_session()
        s.load_predictions("gt.csv", "pred.csv", dataset="tless")
        s.show_track(1, 5)
        frames = s.track_frames()
        assert s.track_frames() is frames  # once per track: the panel asks on every sync

        def no_linking(*args, **kwargs):
            raise AssertionError("the file was linked again")

        monkeypatch.setattr(track, "link_tracks", no_linking)
        path = s.show_track(1, 6)
        monkeypatch.undo()
        want = track.track_path(read_results(tmp_path / "pred.csv"), ClassMap.from_args(dataset="tless"), 1, 6)
        np.testing.assert_allclose(path.tracked, want.tracked, atol=1e-9)
        np.testing.assert_array_equal(path.im_id, want.im_id)
        np.testing.assert_array_equal(s.track_frames(), np.unique(want.im_id))  # the new track's own frames
        s.clear_track()
        assert len(s.track_frames()) == 0
    finally:
        srv.stop()


# --------------------------------------------------------------------------------------
# Rough edges found in a real browser (issue 21.4)


def test_typed_kappa_with_an_invalid_fold_warns_as_map_does_and_detected_kappa_says_so(session, panel):
    session.set_kappa("1,3,1")
    assert "its fold is not valid on SO(3)" in session.kappa_message and "sarr-viz map refuses it" in session.kappa_message
    assert "its fold is not valid on SO(3)" in panel.cls_note.content
    session.set_kappa("1,1,6")
    assert "fold is not valid" not in session.kappa_message and session.kappa_message.startswith("typed κ")
    session.set_kappa("1,1,2", source="detected")
    assert session.kappa_message.startswith("detected κ = (1,1,2) is the shipped class **tless:II**")


def test_group_errors_in_the_browser_do_not_offer_group_files(session):
    from sarr_viz.errors import SymmetryError

    with pytest.raises(SymmetryError) as exc:
        session.set_group("Q7")
    assert "invalid group 'Q7'" in str(exc.value) and "FILE.json" not in str(exc.value)


def test_canonic_beta_is_shown_in_the_box_range(session):
    from sarr_viz.app.inspect import choice_pose_info, pose_markdown
    from sarr_viz.sarr import euler_to_matrix

    session.set_class("CUBOID")  # kappa 2,2,2 on so3: beta folds into [0, 180)
    e = np.radians([10.0, -140.0, 20.0])
    info = choice_pose_info(session.choice, euler_to_matrix(e), e)
    row = next(line for line in pose_markdown(info, session.choice).splitlines() if line.startswith("| canonic"))
    betas = [float(v) for v in row.split("|")[3:4]]
    assert -180.0 <= betas[0] < 180.0
    assert abs(np.mod(info.canonic_deg[1] + 180, 360) - 180 - betas[0]) < 0.06


def test_sphere_selection_follows_the_in_plane_angle(session):
    session.set_view("sphere")
    session.select_direction(7)
    R0 = session.info.R.copy()
    session.set_psi(40.0)
    np.testing.assert_allclose(session.info.R, session.sphere.poses[7], atol=1e-12)
    assert not np.allclose(session.info.R, R0) and "ψ = 40°" in session.selected_label
    session.select(3)  # a grid pose: the in-plane angle no longer moves it
    R1 = session.info.R.copy()
    session.set_psi(80.0)
    np.testing.assert_allclose(session.info.R, R1)


def test_orbit_dims_the_other_glyphs_and_counts_the_stacks_on_the_sphere(session, panel):
    from sarr_viz.app.scene import DIMMED_OPACITY

    session.set_group("O")
    session.set_view("sphere")
    session.select_direction(11)
    assert session.orbit_shown == 24 and session.orbit_stacks == [4] * 6
    assert "stack on **6 directions** (4 each" in panel.inspect_note.content
    assert session.sphere.glyphs.opacity == DIMMED_OPACITY and session.euler.glyphs.opacity == DIMMED_OPACITY
    session.select(None)
    assert session.sphere.glyphs.opacity is None and session.euler.glyphs.opacity is None
    session.set_view("euler")
    session.select(5)
    assert "stack on" not in panel.inspect_note.content  # the Euler box shows each copy at its own angles


def test_inspect_names_the_pair_that_gives_l_where_p4_fails(session):
    """Issue 21.4: the pair named for a P4 failure is the one the check took L from."""
    from sarr_viz.sarr import forward_from_euler
    from sarr_viz.symmetry import visual_distance

    session.set_space("so3", 30.0)
    session.set_class("tless:V")
    session.set_check(True)
    res = session._check
    p4 = session.violations("p4")
    pairs = [int(i) for i in p4 if res.p4.partner[int(i)] >= 0]
    assert pairs
    i = pairs[0]
    j = int(res.p4.partner[i])
    session.select(i)
    assert f"L comes from the pair with grid pose #{j} " in session.why
    e = res.grid.euler
    gap = np.linalg.norm(forward_from_euler(e[j], "tless:V") - forward_from_euler(e[i], "tless:V"))
    d = float(visual_distance(res.grid.matrices[i], res.grid.matrices[j], "tless:V"))
    np.testing.assert_allclose(gap / d, res.p4.lipschitz[i], rtol=1e-6)  # that pair's ratio is L


def test_canvas_notes_also_show_as_a_status_line_in_the_panel(session, panel):
    """Issue 21.4: the canvas notes (clipped or under toasts in a browser) are a status line too."""
    session.set_group("T")
    assert panel.status.visible and "T has no kappa" in panel.status.content
    session.set_class("tless:II")
    assert "has no kappa" not in panel.status.content
    session.set_view("sphere")
    assert session.sphere.notes["slice"].text.split(":")[0] in panel.status.content  # the shown view's notes


def test_depth_caption_says_nearest_the_identity_for_a_group_without_a_kappa(session, panel):
    """Issue 21.4: no "canonic" depth image is offered where the group has no canonic pose."""
    session.select(5)
    if session.depth_rgb is None:
        pytest.skip(f"no offscreen renderer here: {session.depth_error}")
    assert panel.depth.label == "depth: selected | canonic"
    session.set_group("T")
    session.select(7)
    assert session.depth_rgb is not None and panel.depth.label == "depth: selected | nearest the identity"
