"""The explorer's API without a browser: file allow-list, scene maths, sessions, server, CLI.

Sessions here are bound to the server-wide scene and GUI (``headless_session``), which is
the same code a browser tab runs, minus the websocket client.
"""

from __future__ import annotations

import io
import math
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sarr_viz.app import scene as sc
from sarr_viz.app.files import MAX_UPLOAD_BYTES, FileAccess, check_upload, load_uploaded_mesh
from sarr_viz.errors import InputError, SymmetryError

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data" / "reference" / "tless"


def _ply_bytes(extents=(30.0, 20.0, 10.0)) -> bytes:
    import trimesh

    return trimesh.creation.box(extents=extents).export(file_type="ply")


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


def test_upload_checks_name_size_and_content():
    assert check_upload("../../evil name.PLY", b"x") == "evil_name.PLY"
    with pytest.raises(InputError, match="unsupported file type .exe"):
        check_upload("model.exe", b"x")
    with pytest.raises(InputError, match="is empty"):
        check_upload("model.ply", b"")
    with pytest.raises(InputError, match="the limit is"):
        check_upload("model.ply", b"x" * 11, max_bytes=10)
    assert MAX_UPLOAD_BYTES >= 8 * 1024 * 1024
    name, mesh = load_uploaded_mesh("box.ply", _ply_bytes())
    assert name == "box.ply" and len(mesh.faces) == 12
    np.testing.assert_allclose(mesh.bounds[1] - mesh.bounds[0], (30, 20, 10), atol=1e-6)
    with pytest.raises(InputError, match="upload garbage.ply"):
        load_uploaded_mesh("garbage.ply", b"this is not a mesh at all")


# --------------------------------------------------------------------------------------
# scene.py: layout, glyphs, planes, picking


def test_layout_of_T_is_one_contiguous_sheet_in_degrees():
    lay = sc.layout_grid("T", 5.0)
    assert len(lay) == 1296 and lay.positions.dtype == np.float32
    np.testing.assert_allclose(lay.lo, (-85, 0, 0))
    np.testing.assert_allclose(lay.hi, (85, 0, 355))
    np.testing.assert_allclose(lay.spacing, (10, 0, 5))
    assert list(lay.flat) == [False, True, False]
    # Positions are the displayed degrees times the scene scale, and the angles are the grid's.
    np.testing.assert_allclose(lay.positions, lay.angles_deg * sc.SCENE_UNITS_PER_DEG, rtol=1e-6, atol=1e-6)
    back = np.radians(lay.angles_deg)
    np.testing.assert_allclose(np.cos(back), np.cos(lay.grid.euler), atol=1e-9)
    np.testing.assert_allclose(np.sin(back), np.sin(lay.grid.euler), atol=1e-9)


def test_display_angles_wrap_per_space():
    e = np.radians([[350.0, 190.0, -10.0], [-90.0, -200.0, 720.0]])
    np.testing.assert_allclose(sc.display_angles(e, "T"), [[-10, -170, 350], [-90, 160, 0]], atol=1e-9)
    np.testing.assert_allclose(sc.display_angles(e, "so3"), [[350, -170, 350], [270, 160, 0]], atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        sc.display_angles(np.zeros((2, 2)), "T")


def test_glyph_subset_takes_every_nth_value_and_glyphs_do_not_overlap():
    lay = sc.layout_grid("so3", 10.0)
    idx = sc.glyph_subset(lay, (4, 3, 6))
    assert len(idx) == 9 * 12 * 6
    ang = lay.angles_deg[idx]
    for axis, n in enumerate((4, 3, 6)):
        vals = np.unique(np.round(ang[:, axis], 6))
        assert np.allclose(np.diff(vals), 10.0 * n)
    radius_mm = 55.0
    k = sc.glyph_scale(radius_mm, lay, (4, 3, 6))
    from scipy.spatial import cKDTree

    d, _ = cKDTree(lay.positions[idx]).query(lay.positions[idx], k=2)
    assert 2 * radius_mm * k <= d[:, 1].min() + 1e-6  # bounding spheres never intersect
    assert 2 * radius_mm * k >= 0.5 * d[:, 1].min()  # and are not lost between the points


def test_boundary_planes_follow_kappa():
    T = sc.layout_grid("T", 5.0)
    S = sc.layout_grid("so3", 10.0)
    assert sc.boundary_planes((1, 1, 2), T) == [(2, 0.0), (2, 180.0)]
    assert sc.boundary_planes((1, 1, 4), T) == [(2, 0.0), (2, 90.0), (2, 180.0), (2, 270.0)]
    assert sc.boundary_planes((1, 1, math.inf), T) == []
    # Class V on SO(3): the alpha fold at 0 and 180 deg, and beta folded by 2.
    assert sc.boundary_planes((1, 2, 1), S) == [(0, 0.0), (0, 180.0), (1, -180.0), (1, 0.0)]
    # A plane perpendicular to T's flat beta axis would hide the data: none is drawn.
    assert all(axis != 1 for axis, _ in sc.boundary_planes((1, 2, 1), T))
    V, F = sc.planes_mesh(sc.boundary_planes((1, 1, 2), T), T)
    assert V.shape == (8, 3) and F.shape == (4, 3)
    assert np.allclose(V[:4, 2], 0.0) and np.allclose(V[4:, 2], 1.8)


def test_pick_along_ray_returns_front_most_hit():
    pts = np.array([[0, 0, 5.0], [0, 0, 2.0], [0.5, 0, 1.0], [0, 0, -1.0]], np.float32)
    assert sc.pick_along_ray((0, 0, 0), (0, 0, 1), pts, 0.1) == 1
    assert sc.pick_along_ray((0, 0, 0), (0, 0, 2), pts, 0.6) == 2
    assert sc.pick_along_ray((0, 0, 0), (1, 0, 0), pts, 0.1) is None
    assert sc.pick_along_ray((0, 0, 0), (0, 0, -1), pts, 0.1) == 3


def test_matrix_to_wxyz_matches_scipy_convention():
    from scipy.spatial.transform import Rotation

    R = Rotation.random(20, random_state=1)
    q = sc.matrix_to_wxyz(R.as_matrix())
    back = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(back, R.as_matrix(), atol=1e-12)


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


def _record(session, monkeypatch) -> list:
    sent: list = []
    api = session.view.scene
    orig = api._queue_scene_message
    monkeypatch.setattr(api, "_queue_scene_message", lambda m: (sent.append(m), orig(m))[1])
    return sent


def test_default_view_is_tless_II_on_T_with_glyphs(session):
    st = session.settings
    assert (st.sym, st.space, st.component, st.obj) == ("tless:II", "T", "s_gamma", "auto")
    assert session.view.points is not None and len(session.view.points.points) == 1296
    assert session.view.points.points.dtype == np.float32
    assert 100 <= len(session.view.glyph_index) <= 400
    assert session._glyph.name == "tless_II"
    assert session.gui.cls.value == "tless:II"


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
        # The app computes in float32: a value may land on the neighbouring colormap entry
        # (e.g. sin(2 * 180 deg) is +1e-16 in float64 and -9e-8 in float32), never further.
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
    session.set_class("tless:III")  # same glyph family changes the glyph mesh, never the points
    point_msgs = [m for m in sent if getattr(m, "name", "").endswith("/grid/points")]
    assert len(point_msgs) == 1 and list(point_msgs[0].updates) == ["colors"]
    assert not any(type(m).__name__ == "PointCloudMessage" for m in sent)
    assert session.view.points is points
    np.testing.assert_array_equal(points.points, positions)
    assert set(session.timings.last) >= {"component", "class", "class_colors"}


def test_custom_kappa_and_bad_kappa(session):
    cls = session.set_kappa("1,1,6")
    assert cls.kappa == (1.0, 1.0, 6.0) and session.settings.sym == "custom:1,1,6"
    assert "custom:1,1,6" in session.gui.cls.options
    assert sc.boundary_planes(cls.kappa, session.layout)[:2] == [(2, 0.0), (2, 60.0)]
    before = session.settings
    with pytest.raises(SymmetryError, match="banana"):
        session.set_kappa("1,1,banana")
    assert session.settings == before
    # Through the GUI path the error is shown and nothing raises.
    assert session.guarded(lambda: session.set_kappa("0,1,1")) is None
    assert "integer >= 1" in session.error and session.gui.error.visible
    session.guarded(lambda: session.set_class("tless:II"))
    assert session.error is None and not session.gui.error.visible


def test_select_fills_inspect_with_angles_sarr_canonic_and_depth(session):
    from sarr_viz.sarr import euler_to_matrix
    from sarr_viz.symmetry import visual_distance

    lay = session.layout
    i = int(np.flatnonzero(np.isclose(lay.angles_deg[:, 2], 250.0) & np.isclose(lay.angles_deg[:, 0], 25.0))[0])
    info = session.select(i)
    np.testing.assert_allclose(info.euler_deg, (25.0, 0.0, 250.0), atol=1e-9)
    np.testing.assert_allclose(info.canonic_deg, (25.0, 0.0, 70.0), atol=1e-9)  # gamma folded by 180
    assert visual_distance(info.R, euler_to_matrix(np.radians(info.canonic_deg)), "tless:II") < 1e-6
    assert info.d_G_deg < 1e-4
    assert f"pose #{i}" in session.gui.inspect_note.content
    assert session.view.selection  # markers and both poses in the scene
    if session.depth_rgb is None:
        pytest.skip(f"offscreen rendering unavailable: {session.depth_error}")
    h, w, _ = session.depth_rgb.shape
    left, right = session.depth_rgb[:, : (w - 4) // 2], session.depth_rgb[:, (w + 4) // 2 :]
    # The glyph is two-fold symmetric about z: raw and canonic pose render (almost) alike.
    assert (left != 255).any(axis=2).mean() > 0.05
    assert np.mean(np.any(np.abs(left.astype(int) - right.astype(int)) > 30, axis=2)) < 0.02
    session.select(None)
    assert session.info is None and not session.view.selection


def test_glyph_instances_and_rays_select_grid_poses(session):
    idx = session.view.glyph_index
    info = session.select_glyph(7)
    assert info.index == int(idx[7]) and session.selected == int(idx[7])
    with pytest.raises(InputError, match="does not exist"):
        session.select_glyph(len(idx))
    # A ray through a glyph's centre picks that glyph; one through a bare point picks it.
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
    assert len(session.view.glyph_index) == 6**3
    raw = session.view.glyphs.batched_wxyzs.copy()
    session.set_glyph_pose("canonic")
    can = session.view.glyphs.batched_wxyzs
    e = lay.grid.euler[session.view.glyph_index]
    want = sc.matrix_to_wxyz(euler_to_matrix(canonicalize_euler(e, "tless:II")))
    dots = np.abs(np.sum(can * want, axis=1))  # q and -q are the same rotation
    assert np.all(dots > 1 - 1e-5)
    moved = np.abs(np.sum(can * raw, axis=1)) < 1 - 1e-5
    assert moved.any() and not moved.all()  # gamma >= 180 deg folds, the rest stays
    with pytest.raises(InputError, match="not offered"):
        session.set_space("so3", 7.0)
    with pytest.raises(InputError, match="unknown space"):
        session.set_space("XYZ")


def test_check_overlay_counts_match_analysis(session):
    from sarr_viz.analysis import check
    from sarr_viz.app.session import _violation_masks

    session.set_space("so3", 20.0)
    session.set_class("CUBE")  # SARR is known not to hold for the cube on SO(3)
    counts = session.set_check(True)
    res = check("CUBE", "so3", 20.0)
    p2, p4 = _violation_masks(res)
    assert counts["p2"] == int(p2.sum()) > 0 and counts["n"] == 18**3
    rgb = session.view.points.colors
    assert np.all(rgb[p2] == sc.VIOLATION_COLOR)
    assert "P2 (uniqueness) violated" in session.gui.check_note.content
    session.set_check(False)
    assert not np.all(session.view.points.colors[p2] == sc.VIOLATION_COLOR)


def test_object_choice_upload_and_bad_upload(session):
    session.set_object("CUBOID")
    assert session._glyph.name == "CUBOID"
    key = session.upload_mesh("../my part.ply", _ply_bytes((40.0, 10.0, 10.0)))
    assert key == "upload:my_part.ply" and session.settings.obj == key
    assert key in session.gui.obj.options and len(session.view.glyph_index) > 0
    before = session.settings
    assert session.guarded(lambda: session.upload_mesh("x.ply", b"garbage")) is None
    assert "upload x.ply" in session.error and session.settings == before
    with pytest.raises(InputError, match="unknown asset"):
        session.set_object("NO_SUCH_ASSET")
    assert session.settings == before


@pytest.mark.skipif(not SHARED.is_dir(), reason="reference data ../shared/data not present")
def test_predictions_sorted_by_error_with_gt_and_prediction_meshes(session):
    ps = session.load_predictions(
        "data/reference/tless/tless_gt_bop19_canonic-test.csv",
        "data/reference/tless/predictions/vidal-sensors18_tless-test.csv",
        dataset="tless",
    )
    errs = [ps.instance(r).error_deg for r in range(len(ps))]
    assert len(ps) == 6423 and errs == sorted(errs, reverse=True)
    assert abs(ps.task.ar_c - 19.5) < 0.6  # the published ViVo AR_C of this submission
    names = [n for n, _, _ in ps.instance(0).poses()]
    assert names == ["ground truth", "canonic GT", "prediction"]
    assert len(session.view.prediction_nodes) == 9  # mesh, axes, label per pose
    inst = session.select_instance(len(ps) - 1)
    assert inst.error_deg == min(errs) and inst.label in session.gui.instances.value
    session.show_all_instances(True)
    gt_pos, pred_pos, ok = ps.euler_positions(session.layout.space)
    assert gt_pos.shape == (6423, 3) and ok.all()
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
        assert "bad_pred.csv:2" in s.error and s.gui.error.visible
        assert s.predictions is None
        # The server still answers.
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_cli_serve_prints_ready_line_and_stops_on_ctrl_c():
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "sarr_viz", "serve", "--port", str(port), "--no-envmap"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )
    try:
        line = proc.stdout.readline()
        assert line == f"sarr-viz explorer ready: http://127.0.0.1:{port}\n", (line, proc.poll())
        with socket.create_connection(("127.0.0.1", port), timeout=15):
            pass
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
        assert code == 0, (code, proc.stderr.read()[-2000:])
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_cli_serve_bad_mesh_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "broken.ply"
    bad.write_bytes(b"ply\nformat nonsense\n")
    r = subprocess.run(
        [sys.executable, "-m", "sarr_viz", "serve", "--port", str(_free_port()), "--mesh", str(bad)],
        capture_output=True, text=True, cwd=ROOT, timeout=60,
    )
    assert r.returncode == 2
    assert r.stderr.startswith("sarr-viz serve: error:") and "broken.ply" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
