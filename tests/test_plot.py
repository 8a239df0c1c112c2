"""``sarr-viz plot``: figures of the requested size and format, not blank, deterministic, and
the bad-input contract (one line, exit 2, no file).  Set ``SARR_UPDATE_GOLDEN=1`` to rewrite
the golden image after an intended change of the class II figure (then look at it)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import numpy as np
import pytest

from sarr_viz.cli import main
from sarr_viz.colors import values_to_rgb
from sarr_viz.io.bop import PoseTable, write_results
from sarr_viz.plot import default_component, plot_grid, symmetry_boundaries
from sarr_viz.plot.common import output_format, parse_size
from sarr_viz.plot.curves import find_jumps, sweep
from sarr_viz.sarr import euler_to_matrix

from .conftest import REFERENCE

GOLDEN = Path(__file__).resolve().parent / "golden" / "grid_II_small.png"


def _png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _twice(capsys, tmp_path: Path, *argv: str, ext: str = "png") -> Path:
    """Run one figure command twice (into two files): it succeeds and writes the same bytes; returns the first file."""
    a, b = tmp_path / f"twice_a.{ext}", tmp_path / f"twice_b.{ext}"
    for out in (a, b):
        rc, _, err = _run(capsys, *argv, "--out", str(out))
        assert rc == 0, err
    assert a.read_bytes() == b.read_bytes()
    return a


def _colour_present(img: np.ndarray, rgb: np.ndarray, tol: int = 12, min_pixels: int = 20) -> bool:
    d = np.abs(img.astype(int) - np.asarray(rgb, dtype=int)[None, None, :]).max(axis=-1)
    return int((d <= tol).sum()) >= min_pixels


# --------------------------------------------------------------------------------------
# Fig. 2 semantics


def test_default_component_follows_the_symmetry_axis_unless_constant():
    from sarr_viz.grids import make_grid
    from sarr_viz.sarr import forward

    assert default_component("II") == "s_gamma"
    assert default_component("III") == "s_gamma"
    assert default_component("V") == "s_beta"
    t1 = make_grid("T1")
    # On T1 beta = 0, so s_beta is constant 0: the figure falls back to a component that varies.
    assert default_component("V", forward(t1.matrices, "V")) == "s_gamma"
    t = make_grid("T")
    assert default_component("IV", forward(t.matrices, "IV")) == "s_alpha"  # s_gamma = 0 for a continuous z


def test_symmetry_boundaries():
    assert symmetry_boundaries("II") == {0: [], 1: [], 2: [180.0]}
    assert symmetry_boundaries("III")[2] == [90.0, 180.0, 270.0]
    assert symmetry_boundaries("IV") == {0: [], 1: [], 2: []}
    b = symmetry_boundaries("itodd:II")  # 2,2,2
    assert b[0] == [180.0] and b[1] == [0.0] and b[2] == [180.0]
    assert symmetry_boundaries("V")[0] == [180.0]  # the class-V fold of alpha


@pytest.mark.parametrize("size,dpi,expected", [("8x4", 100, (8.0, 4.0)), ("1200x600px", 150, (8.0, 4.0)), ("6,3", 72, (6.0, 3.0))])
def test_parse_size(size, dpi, expected):
    assert parse_size(size, dpi, (1, 1)) == pytest.approx(expected)


@pytest.mark.parametrize("bad", ["8", "ax4", "0x4", "-3x2", "100000x2"])
def test_parse_size_rejects(bad):
    from sarr_viz.errors import InputError

    with pytest.raises(InputError):
        parse_size(bad, 100, (1, 1))


def test_grid_png_has_requested_size_colours_and_colour_bar(tmp_path):
    out = tmp_path / "fig.png"
    plot_grid(out, sym="II", size="6x3", dpi=100)
    img = _png(out)
    assert img.shape == (300, 600, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    # The colour bar spans the whole fixed range: both ends of turbo are in the image.
    lo, hi = values_to_rgb(np.array([-1.0, 1.0]))
    assert _colour_present(img, lo) and _colour_present(img, hi)
    # The symmetry boundary (orange) is drawn.
    from sarr_viz.colors import BOUNDARY_COLOR

    assert _colour_present(img, np.array(BOUNDARY_COLOR), tol=20)


def test_grid_colours_are_the_sarr_values(tmp_path):
    """Dots carry the shared colour mapping of the component: s_gamma of II at gamma=45 deg is +1."""
    from sarr_viz.grids import make_grid
    from sarr_viz.plot.panels import euler_panel

    view = euler_panel(make_grid("T"), "II")
    i45 = np.flatnonzero(np.isclose(view.y, 45.0))
    i225 = np.flatnonzero(np.isclose(view.y, 225.0))
    s = view.component("s_gamma")
    assert view.values.shape == (len(view), 6) and view.representation.components[2] == "s_gamma"
    assert np.allclose(s[i45], 1.0) and np.allclose(s[i225], 1.0)  # uniqueness: gamma and gamma+180
    assert view.x.min() == pytest.approx(-85.0) and view.x.max() == pytest.approx(85.0)  # T2 left of T1


@pytest.mark.parametrize("ext,magic", [("png", b"\x89PNG"), ("pdf", b"%PDF"), ("svg", b"<?xml")])
def test_two_runs_give_identical_bytes(tmp_path, ext, magic):
    a, b = tmp_path / f"a.{ext}", tmp_path / f"b.{ext}"
    for p in (a, b):
        plot_grid(p, sym="II", size="4x2", dpi=60, glyphs=(ext == "png"))
    data = a.read_bytes()
    assert data.startswith(magic)
    assert data == b.read_bytes()
    assert b"Matplotlib" not in data and b"matplotlib.org" not in data  # no software version
    assert b"CreationDate" not in data and b"<dc:date>" not in data


def test_golden_class_II_figure(tmp_path):
    out = tmp_path / "small.png"
    plot_grid(out, sym="II", dpi=32)  # the default layout, at low resolution
    _compare_golden(out, GOLDEN)


def _compare_golden(out: Path, golden: Path) -> None:
    """``out`` looks like the golden image (``SARR_UPDATE_GOLDEN=1`` rewrites it: then look at it)."""
    if os.environ.get("SARR_UPDATE_GOLDEN") == "1":
        golden.parent.mkdir(exist_ok=True)
        golden.write_bytes(out.read_bytes())
    if not golden.is_file():
        pytest.fail(f"golden image {golden} missing: run with SARR_UPDATE_GOLDEN=1 and inspect it")
    new, ref = _png(out).astype(int), _png(golden).astype(int)
    assert new.shape == ref.shape
    diff = np.abs(new - ref).max(axis=-1)
    # Tolerance for font rasterisation differences between freetype builds.
    assert diff.mean() < 3.0, f"mean difference {diff.mean():.2f}"
    assert (diff > 60).mean() < 0.02, f"{100 * (diff > 60).mean():.2f}% of pixels differ strongly"


def test_so3_and_all_components(tmp_path, capsys):
    rc, out, _ = _run(capsys, "plot", "--class", "itodd:II", "--step", "30", "--beta=-30,30", "--out", str(tmp_path / "s.png"), "--size", "6x4", "--dpi", "50")
    assert rc == 0 and "wrote" in out
    assert _png(tmp_path / "s.png").shape == (200, 300, 3)
    rc, _, _ = _run(capsys, "plot", "--class", "II", "--component", "all", "--no-glyphs", "--out", str(tmp_path / "all.svg"))
    assert rc == 0 and (tmp_path / "all.svg").read_bytes().lstrip().startswith(b"<?xml")
    assert output_format(tmp_path / "all.svg") == "svg"


def test_mesh_glyph_from_file(tmp_path, capsys):
    import trimesh

    mesh = trimesh.creation.box((30.0, 20.0, 10.0))
    mesh.export(tmp_path / "box.ply")
    rc, _, err = _run(capsys, "plot", "--class", "II", "--mesh", str(tmp_path / "box.ply"), "--size", "5x2.5", "--dpi", "50", "--out", str(tmp_path / "m.png"))
    assert rc == 0, err
    (tmp_path / "bad.ply").write_text("not a mesh")
    rc, _, err = _run(capsys, "plot", "--class", "II", "--mesh", str(tmp_path / "bad.ply"), "--out", str(tmp_path / "m2.png"))
    assert rc == 2 and "bad.ply" in err and not (tmp_path / "m2.png").exists()


def test_glyph_simplification_keeps_a_dense_mesh_drawable(tmp_path):
    import trimesh

    from sarr_viz.plot.glyphs import MAX_GLYPH_FACES, glyph_polygons, load_glyph

    sphere = trimesh.creation.icosphere(subdivisions=6, radius=40.0)  # 81920 faces
    sphere.export(tmp_path / "dense.ply")
    g = load_glyph(mesh=tmp_path / "dense.ply")
    assert len(g.faces) <= MAX_GLYPH_FACES
    assert np.sqrt((g.vertices**2).sum(axis=1)).max() == pytest.approx(1.0)
    tri, shade, owner = glyph_polygons(g, euler_to_matrix(np.zeros((2, 3))))
    assert len(tri) > 50 and np.all((shade >= 0) & (shade <= 1)) and set(owner.tolist()) == {0, 1}
    # The projected outline of a sphere is a disc of radius ~1 whatever the pose.
    assert np.abs(tri).max() == pytest.approx(1.0, abs=0.05)


# --------------------------------------------------------------------------------------
# Bad input: one line, exit 2, nothing written


def _no_files(folder: Path) -> bool:
    return not any(folder.iterdir())


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["plot", "--class", "XIV"], "unknown symmetry class 'XIV'"),
        (["plot", "--class", "II", "--component", "s_delta"], "unknown component 's_delta'"),
        (["plot", "--class", "II", "--cmap", "nosuchmap"], "unknown colormap"),
        (["plot", "--class", "II", "--space", "Q"], "unknown rotation space"),
        (["plot", "--kappa", "1,1,0"], "invalid kappa"),
        (["plot", "curves", "--class", "XIV"], "unknown symmetry class"),
        # --repr harmonic: its component names, and a group it cannot express
        (["plot", "--group", "O", "--repr", "harmonic", "--component", "l9 m0"], "unknown component 'l9 m0'"),
        (["plot", "--group", "O", "--repr", "harmonic", "--component", "s_gamma"], "choose from l4 m-4"),
        (["plot", "--group", "SO3", "--repr", "harmonic"], "no harmonic components"),
        (["plot", "curves", "--group", "SO3", "--repr", "harmonic"], "no harmonic components"),
        (["plot", "curves", "--group", "T"], "`--repr harmonic`"),
        (["plot", "--class", "XIV", "--repr", "harmonic"], "unknown symmetry class 'XIV'"),
    ],
)
def test_bad_values_fail_in_one_line(tmp_path, capsys, argv, needle):
    out = tmp_path / "x.png"
    rc, _, err = _run(capsys, *argv, "--out", str(out))
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1
    assert _no_files(tmp_path)


@pytest.mark.may_skip  # as root (CI here) permissions are not enforced
def test_bad_output_paths(tmp_path, capsys):
    for target, needle in ((tmp_path / "fig.jpg", "unsupported figure format"), (tmp_path / "nodir" / "fig.png", "does not exist"), (tmp_path / "fig", "unsupported figure format")):
        rc, _, err = _run(capsys, "plot", "--class", "II", "--out", str(target))
        assert rc == 2 and needle in err and len(err.strip().splitlines()) == 1
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        if os.access(ro, os.W_OK):  # running as root: permissions are not enforced
            pytest.skip("cannot make a read-only folder as this user")
        rc, _, err = _run(capsys, "plot", "--class", "II", "--out", str(ro / "fig.png"))
        assert rc == 2 and "not writable" in err
    finally:
        ro.chmod(0o755)
    assert not any(p.is_file() for p in tmp_path.rglob("*"))


@pytest.mark.parametrize("ext", ["png", "svg"])
def test_failure_while_saving_leaves_no_partial_file(tmp_path, monkeypatch, ext):
    from matplotlib.figure import Figure
    from PIL import Image

    def boom(self, target, *a, **k):
        Path(target).write_bytes(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Image.Image, "save", boom)  # the PNG writer
    monkeypatch.setattr(Figure, "savefig", boom)  # the PDF/SVG writer
    with pytest.raises(RuntimeError):
        plot_grid(tmp_path / f"fig.{ext}", sym="II", size="3x2", dpi=40, glyphs=False)
    assert _no_files(tmp_path)


@pytest.mark.parametrize("kind", ["recall", "confusion", "overlay"])
def test_empty_csv(tmp_path, capsys, kind):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    header = tmp_path / "header.csv"
    header.write_text("scene_id,im_id,obj_id,score,R,t,time\n")
    for f in (empty, header):
        argv = {"recall": ["--gt", str(f), "--pred", str(f)], "confusion": ["--pred", str(f)], "overlay": ["--gt", str(f), "--pred", str(f), "--primitive", "CUBOID"]}[kind]
        rc, _, err = _run(capsys, "plot", kind, *argv, "--out", str(tmp_path / "o.png"))
        assert rc == 2 and str(f) in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.png").exists()


# --------------------------------------------------------------------------------------
# curves


def test_find_jumps():
    y = np.array([0.0, 0.1, 0.2, 0.9, 1.0, np.nan, 1.0])
    assert find_jumps(y, 0.35).tolist() == [2]


def test_sweep_about_the_symmetry_axis():
    """Class II, turn about z: SARR continuous and 180-periodic; trig|C jumps at 180; plain trig is not unique."""
    sw = sweep("II", axis=2, step_deg=0.5)
    th = sw.theta_deg
    S = sw.curves["sarr"]
    assert all(len(find_jumps(S[:, j], 0.35)) == 0 for j in range(6))
    i, j = np.searchsorted(th, [40.0, 220.0])
    assert np.allclose(S[i], S[j])  # unique: identical-looking poses give one value
    trig = sw.curves["trig"]
    assert not np.allclose(trig[i], trig[j])  # the plain representation is not unique
    jumps = find_jumps(sw.curves["trig_c"][:, 5], 0.35)  # cos(gamma|C): -1 -> +1
    assert th[jumps].tolist() == [179.5]
    assert th[find_jumps(sw.curves["euler_c"][:, 2], 45.0)].tolist() == [179.5]
    assert not sw.gimbal.any()


def test_curves_cli(tmp_path, capsys):
    rc, _, err = _run(capsys, "plot", "curves", "--class", "III", "--base", "30,0,0", "--size", "9x7", "--dpi", "60", "--out", str(tmp_path / "c.png"))
    assert rc == 0, err
    img = _png(tmp_path / "c.png")
    assert img.shape == (420, 540, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    from sarr_viz.plot.curves import _JUMP, plot_curves

    # The options reach the figure: the same bytes as the library call with that class, base
    # pose, size and dpi (saving is deterministic), and another base pose draws another figure.
    plot_curves(tmp_path / "lib.png", sym="III", base_deg=(30.0, 0.0, 0.0), size="9x7", dpi=60)
    assert (tmp_path / "lib.png").read_bytes() == (tmp_path / "c.png").read_bytes()
    plot_curves(tmp_path / "base0.png", sym="III", size="9x7", dpi=60)
    assert (tmp_path / "base0.png").read_bytes() != (tmp_path / "c.png").read_bytes()
    # Class III's plain and canonic trig rows jump somewhere on the three turns: red marks are drawn.
    assert _colour_present(img, np.array([int(_JUMP[i : i + 2], 16) for i in (1, 3, 5)]), tol=30, min_pixels=5)


# --------------------------------------------------------------------------------------
# check


def test_check_figure(tmp_path, capsys):
    rc, _, err = _run(capsys, "plot", "check", "--class", "V", "--space", "so3", "--step", "30", "--size", "10x5", "--dpi", "50", "--out", str(tmp_path / "k.png"))
    assert rc == 0, err
    img = _png(tmp_path / "k.png")
    assert img.shape == (250, 500, 3)
    from sarr_viz.plot.check import _BAD, _OK

    def hexrgb(h: str) -> np.ndarray:
        return np.array([int(h[i : i + 2], 16) for i in (1, 3, 5)])

    # Class V on SO(3): unique everywhere (green) but with jumps (red crosses) at the fold.
    assert _colour_present(img, hexrgb(_OK)) and _colour_present(img, hexrgb(_BAD), tol=30, min_pixels=5)


# --------------------------------------------------------------------------------------
# recall and confusion on synthetic tables with known answers


def _table(R: np.ndarray, keys: np.ndarray, extra: dict | None = None) -> PoseTable:
    n = len(R)
    return PoseTable(scene_id=keys[:, 0], im_id=keys[:, 1], obj_id=keys[:, 2], R=R, t=np.tile([0.0, 0.0, 500.0], (n, 1)), extra=extra or {})


def _about_z(deg) -> np.ndarray:
    deg = np.asarray(deg, dtype=float)
    return euler_to_matrix(np.stack([np.zeros_like(deg), np.zeros_like(deg), np.radians(deg)], axis=1))


@pytest.fixture
def synthetic(tmp_path):
    """Ten instances (one per image) and predictions off by known angles about z."""
    errs = np.array([1.0, 3.0, 4.0, 7.0, 12.0, 20.0, 30.0, 50.0, 90.0, 179.0])
    keys = np.stack([np.ones(10, int), np.arange(10), np.full(10, 5)], axis=1)
    base = euler_to_matrix(np.radians(np.stack([np.full(10, 30.0), np.zeros(10), np.linspace(0, 90, 10)], axis=1)))
    gt = tmp_path / "gt.csv"
    pred = tmp_path / "pred.csv"
    write_results(gt, _table(base, keys))
    write_results(pred, _table(base @ _about_z(errs), keys))
    return gt, pred, errs


def test_recall_curves_match_the_known_errors(synthetic, tmp_path, capsys):
    from sarr_viz.metrics import THRESHOLDS_DEG
    from sarr_viz.plot.recall import recall_curves

    gt, pred, errs = synthetic
    curves = recall_curves(gt, [pred, gt], labels=["pred", "perfect"])
    for task in ("siso", "vivo"):
        assert np.allclose(np.sort(curves.errors[task][0]), errs, atol=1e-6)
        expected_ar = 100.0 * np.mean([np.mean(errs < t) for t in THRESHOLDS_DEG])
        assert curves.ar[task][0] == pytest.approx(expected_ar)
        assert curves.ar[task][1] == pytest.approx(100.0)
    rc, _, err = _run(capsys, "plot", "recall", "--gt", str(gt), "--pred", str(pred), "--pred", str(gt), "--task", "vivo", "--size", "6x4", "--dpi", "50", "--out", str(tmp_path / "r.pdf"))
    assert rc == 0, err
    assert (tmp_path / "r.pdf").read_bytes().startswith(b"%PDF")
    rc, _, err = _run(capsys, "plot", "recall", "--gt", str(gt), "--pred", str(pred), "--label", "a", "--label", "b", "--out", str(tmp_path / "r2.png"))
    assert rc == 2 and "2 --label for 1 --pred" in err


def test_recall_on_the_published_predictions(tmp_path):
    """The legend's AR_C is the paper's: Vidal et al. 22.6 (SiSo) / 19.5 (ViVo) on the canonic T-LESS ground truth."""
    if not (REFERENCE / "tless_gt_bop19_canonic-test.csv").is_file():
        pytest.skip(f"reference data not found at {REFERENCE}")
    from sarr_viz.plot.recall import recall_curves

    c = recall_curves(REFERENCE / "tless_gt_bop19_canonic-test.csv", [REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv"])
    assert round(c.ar["siso"][0], 1) == 22.6 and round(c.ar["vivo"][0], 1) == 19.5


def test_confusion_counts_and_siso(tmp_path, capsys):
    from sarr_viz.plot.confusion import confusion_from_csv

    # Keys: image 0 has two rows (SiSo keeps the first), images 1-4 one each; one row has no class.
    keys = np.array([[1, 0, 5], [1, 0, 5], [1, 1, 5], [1, 2, 5], [1, 3, 9], [1, 4, 9]])
    gt_c = ["II", "II", "II", "I", "IV", "IV"]
    pr_c = ["II", "I", "I", "I", "IV", ""]
    f = tmp_path / "cls.csv"
    write_results(f, _table(_about_z(np.zeros(6)), keys), extra_columns={"gt_sym_cls": gt_c, "pred_sym_cls": pr_c})
    siso, vivo = confusion_from_csv(f)
    assert vivo.labels == ["I", "II", "IV"]
    assert vivo.counts.tolist() == [[1, 0, 0], [2, 1, 0], [0, 0, 1]] and vivo.skipped == 1
    assert siso.counts.tolist() == [[1, 0, 0], [1, 1, 0], [0, 0, 1]]  # image 0: the first row (II -> II)
    assert vivo.accuracy == pytest.approx(3 / 5)
    assert vivo.mean_class_accuracy == pytest.approx((1 + 1 / 3 + 1) / 3)
    rc, _, err = _run(capsys, "plot", "confusion", "--pred", str(f), "--dpi", "50", "--out", str(tmp_path / "cfm.png"))
    assert rc == 0, err
    rc, _, err = _run(capsys, "plot", "confusion", "--pred", str(f), "--gt-column", "nope", "--out", str(tmp_path / "cfm2.png"))
    assert rc == 2 and "no column 'nope'" in err and not (tmp_path / "cfm2.png").exists()


# --------------------------------------------------------------------------------------
# overlay (offscreen rendering)


@pytest.mark.render
def test_overlay_renders_gt_green_and_prediction_blue(synthetic, tmp_path, capsys):
    from sarr_viz.colors import GT_COLOR, PRED_COLOR
    from sarr_viz.render import RenderError, get_renderer

    try:
        import trimesh

        get_renderer(32, 32).render_depth(trimesh.creation.box((1.0, 1.0, 1.0)), np.eye(3), [0, 0, 10])
    except RenderError as exc:  # pragma: no cover - machines without EGL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    gt, pred, errs = synthetic
    out = tmp_path / "ov.png"
    rc, _, err = _run(capsys, "plot", "overlay", "--gt", str(gt), "--pred", str(pred), "--kappa", "1,1,2", "-n", "2", "--tile", "64", "--dpi", "60", "--out", str(out))
    assert rc == 0, err
    img = _png(out)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 30
    # Shaded renders change brightness, not hue: look for each object's hue.
    from matplotlib.colors import rgb_to_hsv

    hsv = rgb_to_hsv(img.reshape(-1, 3) / 255.0)

    def hue_present(rgb) -> bool:
        h = rgb_to_hsv(np.asarray(rgb, float)[None] / 255.0)[0, 0]
        d = np.abs((hsv[:, 0] - h + 0.5) % 1.0 - 0.5)
        return int(((d < 0.03) & (hsv[:, 1] > 0.3)).sum()) > 100

    assert hue_present(GT_COLOR) and hue_present(PRED_COLOR)
    from sarr_viz.plot.overlay import select_instances

    inst, missing = select_instances(gt, pred, None, select="worst", count=3)
    assert missing == 0 and [round(i.e_deg) for i in inst] == [179, 90, 50]


# --------------------------------------------------------------------------------------
# so3: orbits on the sphere, ground truth and predictions, the component map

GOLDEN_SO3 = Path(__file__).resolve().parent / "golden" / "so3_cube_II_small.png"


def _group(spec: str, prefer: Literal["class", "group"] = "class"):
    from sarr_viz.symmetry import resolve_group

    return resolve_group(spec, prefer=prefer)


def _distinct(points: np.ndarray, inplane: np.ndarray) -> int:
    key = np.concatenate([points, np.cos(inplane)[..., None], np.sin(inplane)[..., None]], axis=-1)
    return len(np.unique(np.round(key.reshape(-1, 5), 6), axis=0))


@pytest.mark.parametrize("spec,prefer,order", [("CUBE", "class", 24), ("O", "group", 24), ("II", "class", 2), ("III", "class", 4), ("group:I", "group", 60), ("D6", "group", 12), ("T", "group", 12)])
def test_orbit_of_a_finite_group_has_one_point_per_element(spec, prefer, order):
    from sarr_viz.plot.orbit import orbit_directions, parse_pose

    pts, psi = orbit_directions(parse_pose("20,30,40"), _group(spec, prefer))
    assert pts.shape == (order, 3) and psi.shape == (order,)
    assert _distinct(pts, psi) == order
    assert np.allclose(np.linalg.norm(pts, axis=-1), 1.0) and np.all((psi >= 0) & (psi < 2 * np.pi))


def test_cn_orbit_about_the_shown_axis_is_one_direction_with_n_in_plane_angles():
    from sarr_viz.plot.orbit import orbit_directions, parse_pose

    R = parse_pose("20,30,40")
    pts, psi = orbit_directions(R, _group("III"))  # C4 about z, the main axis
    assert np.allclose(pts, R[:, 2])  # every copy's z axis points where R's does
    assert np.allclose(np.sort((np.degrees(psi) - np.degrees(psi[0])) % 360.0), [0.0, 90.0, 180.0, 270.0], atol=1e-9)


def test_inplane_angle_follows_its_definition():
    from sarr_viz.plot.orbit import direction_inplane, lonlat, pose_from_direction, shown_axis

    a, b, label = shown_axis(_group("II"), "main")
    assert label == "z" and np.allclose(a, [0, 0, 1]) and np.allclose(b, [1, 0, 0])
    # z to the camera's x (longitude 0, latitude 0, north = camera z), model x to camera -y: 90 deg counter-clockwise.
    Q = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    d, psi = direction_inplane(Q, a, b)
    assert np.allclose(d, [1, 0, 0]) and np.degrees(psi) == pytest.approx(90.0)
    assert [float(np.degrees(v)) for v in lonlat(np.array([0.0, 1.0, 0.0]))] == pytest.approx([90.0, 0.0])
    # At the pole the reference is the camera's x axis: a turn about z by 30 deg has psi = 30 deg.
    _, psi = direction_inplane(_about_z([30.0])[0], a, b)
    assert np.degrees(psi) == pytest.approx(30.0)
    from scipy.spatial.transform import Rotation

    Rs = Rotation.random(500, random_state=3).as_matrix()
    for axis in ("x", "y", "z"):
        a, b, _ = shown_axis(_group("II"), axis)
        assert np.abs(pose_from_direction(*direction_inplane(Rs, a, b), a, b) - Rs).max() < 1e-9


def test_continuous_orbit_is_a_closed_curve():
    from sarr_viz.plot.orbit import orbit_directions, orbit_loops, parse_pose

    R = parse_pose("20,30,40")
    g = _group("IV")  # all turns about z
    pts, psi = orbit_directions(R, g, axis="x", n_continuous=360)
    assert orbit_loops(g) == 1 and pts.shape == (360, 3)
    assert np.allclose(pts @ R[:, 2], 0.0)  # the x axis sweeps the great circle perpendicular to R's z axis
    steps = np.degrees(np.arccos(np.clip(np.sum(pts * np.roll(pts, -1, axis=0), axis=-1), -1, 1)))
    assert np.allclose(steps, 1.0)  # closed: the last sample is one step from the first
    pts, psi = orbit_directions(R, _group("itodd:IX"), axis="x", n_continuous=90)  # Dinf: two closed curves
    assert pts.shape == (180, 3) and orbit_loops(_group("itodd:IX")) == 2


def test_map_polyline_breaks_at_the_seam_only():
    from sarr_viz.plot.orbit import map_polyline

    def at(lon_deg):
        lo = np.radians(np.asarray(lon_deg, float))
        return np.stack([np.cos(lo), np.sin(lo), np.zeros_like(lo)], axis=-1)

    lon, lat, src = map_polyline(at([160, 175, -175, -160]))
    assert np.isnan(lon).sum() == 1
    k = int(np.flatnonzero(np.isnan(lon))[0])
    assert lon[k - 1] == pytest.approx(np.pi) and lon[k + 1] == pytest.approx(-np.pi) and lat[k - 1] == pytest.approx(0.0, abs=1e-12)
    assert src.tolist() == [0, 1, 1, -1, 1, 2, 3]
    lon, _, _ = map_polyline(at([-20, -5, 5, 20]))  # crosses longitude 0, not the seam
    assert not np.isnan(lon).any()
    lon, _, _ = map_polyline(at(np.arange(0, 360, 10)), closed=True)  # the equator: one break, first point = last point
    assert np.isnan(lon).sum() == 1 and lon[0] == pytest.approx(lon[-1])


def _collection(fig, gid):
    found = [c for ax in fig.axes for c in ax.collections if c.get_gid() == gid]
    assert len(found) == 1, f"{len(found)} artists with gid {gid}"
    return found[0]


def test_plotted_orbits_have_order_points_and_closed_curves():
    from sarr_viz.plot.so3 import so3_figure

    fig = so3_figure(["CUBE", "II", "IV"], poses=["20,30,40"], axis="main", size="12x8", dpi=40)
    cube = _collection(fig, "orbit-0-0")
    assert len(cube.get_offsets()) == 24
    spokes = _collection(fig, "orbit-0-0-spokes")
    assert len(np.unique(np.round(spokes.get_colors(), 6), axis=0)) == 24  # one hue per copy
    assert len(_collection(fig, "orbit-1-0").get_offsets()) == 2
    assert len(np.unique(np.round(_collection(fig, "orbit-1-0-spokes").get_colors(), 6), axis=0)) == 2
    # Class IV about its own axis: one direction, the ring of every in-plane angle is a closed curve.
    segs = [np.asarray(s) for s in _collection(fig, "orbit-2-0-curves").get_segments()]
    assert len(segs) >= 300
    assert np.allclose(segs[-1][1], segs[0][0])
    for s, t in zip(segs[:-1], segs[1:]):  # each segment starts where the last ended, or across the seam
        assert np.allclose(s[1], t[0]) or (abs(abs(s[1][0]) - np.pi) < 1e-9 and abs(s[1][1] - t[0][1]) < 1e-9)


def test_so3_png_size_colours_and_identical_bytes(tmp_path, capsys):
    img = _png(_twice(capsys, tmp_path, "plot", "so3", "--group", "O", "--class", "II", "--size", "12x5", "--dpi", "50"))
    assert img.shape == (250, 600, 3)
    # The colour wheel: the cyclic hue map's red (0 deg) and cyan (180 deg) are both there.
    assert _colour_present(img, np.array([255, 0, 0]), tol=30, min_pixels=10) and _colour_present(img, np.array([0, 255, 255]), tol=40, min_pixels=10)
    for ext in ("svg", "pdf"):
        c, d = tmp_path / f"c.{ext}", tmp_path / f"d.{ext}"
        for p in (c, d):
            assert _run(capsys, "plot", "so3", "--kappa", "1,1,inf", "--axis", "x", "--pose", "10,20,30", "--size", "6x3", "--out", str(p))[0] == 0
        assert c.read_bytes() == d.read_bytes()


def test_golden_so3_figure(tmp_path):
    from sarr_viz.plot.so3 import plot_so3

    out = tmp_path / "so3.png"
    plot_so3(out, symmetries=["CUBE", "II"], dpi=40)
    _compare_golden(out, GOLDEN_SO3)


def test_ground_truth_and_predictions_on_the_sphere(synthetic, tmp_path, capsys):
    from sarr_viz.plot.orbit import instance_panels

    gt, pred, errs = synthetic  # predictions off by known turns about z
    (p1,) = instance_panels(gt, pred, sym="1,1,1")
    assert np.allclose(np.sort(p1.error_deg), errs, atol=1e-6)
    (p2,) = instance_panels(gt, pred, sym="1,1,2")  # a half-turn about z looks the same: d_G = min(e, 180 - e)
    assert np.allclose(np.sort(p2.error_deg), np.sort(np.minimum(errs, 180.0 - errs)), atol=1e-6)
    # SiSo pairing as sarr-viz eval: a second ground-truth row of a key is not an instance.
    keys = np.array([[1, 0, 5], [1, 0, 5], [1, 1, 5]])
    R = _about_z([10.0, 50.0, 20.0])
    write_results(tmp_path / "g.csv", _table(R, keys))
    write_results(tmp_path / "p.csv", _table(_about_z([10.0, 20.0, 25.0]), keys))
    (p3,) = instance_panels(tmp_path / "g.csv", tmp_path / "p.csv", sym="1,1,1")
    assert p3.rows.tolist() == [0, 2] and np.allclose(p3.error_deg, [0.0, 5.0], atol=1e-6)
    out = tmp_path / "gt.png"
    rc, _, err = _run(capsys, "plot", "so3", "--gt", str(gt), "--pred", str(pred), "--kappa", "1,1,2", "--size", "6x3", "--dpi", "50", "--out", str(out))
    assert rc == 0, err
    assert _png(out).shape == (150, 300, 3)


def test_ground_truth_panels_per_class_on_tless():
    if not (REFERENCE / "tless_gt_bop19_canonic-test.csv").is_file():
        pytest.skip(f"reference data not found at {REFERENCE}")
    from sarr_viz.mapping import ClassMap
    from sarr_viz.plot.orbit import instance_panels

    panels = instance_panels(REFERENCE / "tless_gt_bop19_canonic-test.csv", REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv", ClassMap.from_args(dataset="tless"))
    assert [p.title.split(" ")[0] for p in panels] == ["tless:I", "tless:II", "tless:III", "tless:IV", "tless:V"]
    assert sum(len(p.rows) for p in panels) == 4904  # the SiSo instances of sarr-viz eval
    from sarr_viz.evaluate import evaluate

    ref = evaluate(REFERENCE / "tless_gt_bop19_canonic-test.csv", REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv", "tless", task="siso")["siso"]
    ours = np.concatenate([p.error_deg for p in panels])
    assert np.median(ours) == pytest.approx(np.median(ref.visual_error_deg), abs=1e-9)


def test_sphere_map_shows_uniqueness_and_boundaries():
    from scipy.spatial.transform import Rotation

    from sarr_viz.plot.sphere import default_inplane, sphere_map

    g = _group("II")
    assert default_inplane(g) == (0.0, 180.0)
    m0, m180 = (sphere_map(g, "sarr", psi, step_deg=3.0) for psi in (0.0, 180.0))
    assert np.abs(m0.values - m180.values).max() < 1e-9  # symmetric copies: SARR is unique
    c1 = _group("I")  # no symmetry: the same two slices differ
    assert np.abs(sphere_map(c1, "sarr", 0.0, step_deg=3.0).values - sphere_map(c1, "sarr", 180.0, step_deg=3.0).values).max() > 0.5
    assert len(sphere_map(_group("IV"), "sarr", 0.0, step_deg=3.0).boundaries) == 0  # nothing folds on a continuous axis
    assert len(m0.boundaries) > 50
    # Each boundary edge of class II lies where gamma (scipy's intrinsic XYZ) passes 0 or 180 deg.
    lon_c = 0.5 * (m0.lon_edges[1:] + m0.lon_edges[:-1])
    lat_c = 0.5 * (m0.lat_edges[1:] + m0.lat_edges[:-1])
    gam = Rotation.from_matrix(m0.R.reshape(-1, 3, 3)).as_euler("XYZ", degrees=True)[:, 2].reshape(m0.R.shape[:2])
    checked = 0
    for (x0, y0), (x1, y1) in m0.boundaries:
        if abs(np.degrees(0.5 * (y0 + y1))) < 10.0 or abs(np.degrees(0.5 * (y0 + y1))) > 75.0:
            continue  # gimbal lock (latitude 0 here) and the poles: scipy's Euler branch may differ there
        if np.isclose(x0, x1):  # an edge between two columns of one row
            i = int(np.argmin(np.abs(lat_c - 0.5 * (y0 + y1))))
            j = int(np.argmin(np.abs(np.angle(np.exp(1j * (lon_c - x0 - 0.5 * (lon_c[1] - lon_c[0])))))))  # the cell right of the edge
            pair = (gam[i, (j - 1) % len(lon_c)], gam[i, j % len(lon_c)])
        else:  # an edge between two rows of one column
            j = int(np.argmin(np.abs(lon_c - 0.5 * (x0 + x1))))
            i = int(np.argmin(np.abs(lat_c - y0 - 0.5 * (lat_c[1] - lat_c[0]))))
            pair = (gam[i, j], gam[i + 1, j])
        assert np.floor(pair[0] / 180.0) != np.floor(pair[1] / 180.0), (np.degrees([x0, y0]), pair)
        checked += 1
    assert checked > 20


@pytest.mark.parametrize("group,spin", [("O", (90.0, 0.0)), ("I", None), ("T@0.1,0.2,0.3", None), ("tless:II", (0.0, 180.0))])
def test_harmonic_sphere_map_is_unique_without_boundaries(group, spin):
    """The harmonic embedding on the sphere: symmetric copies give one map, and nothing jumps."""
    from sarr_viz.plot.sphere import default_inplane, sphere_map

    g = _group(group, prefer="group")
    psis = spin or default_inplane(g)
    m0, m1 = (sphere_map(g, "harmonic", psi, step_deg=4.0) for psi in psis[:2])
    assert len(m0.boundaries) == 0
    assert np.abs(m0.values - m1.values).max() < 1e-9
    assert np.ptp(m0.values) > 0.3  # the component does vary over the sphere
    # Continuity: neighbouring cells differ little (no jump anywhere, gimbal lock included).
    assert np.abs(np.diff(m0.values, axis=1)).max() < 0.5


def test_harmonic_representation_refuses_so3(capsys, tmp_path):
    rc, _, err = _run(capsys, "plot", "sphere", "--group", "SO3", "--repr", "harmonic", "--out", str(tmp_path / "s.png"))
    assert rc == 2 and "no harmonic components" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "s.png").exists()


def test_jump_edges_on_a_ramp():
    from sarr_viz.plot.sphere import jump_edges

    raw = np.zeros((2, 8, 3))
    raw[..., 2] = np.linspace(0.1, 2 * np.pi - 0.1, 8)[None, :]  # gamma ramps once around
    canonic = raw.copy()
    canonic[..., 2] = np.mod(raw[..., 2], np.pi)  # kappa_z = 2
    across, up = jump_edges(canonic, raw)
    crossing = np.flatnonzero(np.floor(raw[0, :, 2] / np.pi) != np.floor(np.roll(raw[0, :, 2], -1) / np.pi))
    assert np.flatnonzero(across[0]).tolist() == crossing.tolist() and not up.any()


def test_sphere_figure_and_a_registered_representation(tmp_path, capsys):
    from sarr_viz.plot.sphere import Representation, register_representation, representation_names

    img = _png(_twice(capsys, tmp_path, "plot", "sphere", "--class", "II", "--step", "5", "--size", "8x3", "--dpi", "50"))
    assert img.shape == (150, 400, 3)
    from sarr_viz.colors import BOUNDARY_COLOR

    assert _colour_present(img, np.array(BOUNDARY_COLOR), tol=25, min_pixels=10)
    # The extension point: a representation is an encode function with component names.
    register_representation("axis_z", lambda group: Representation("axis_z", "axis", ("x", "y", "z"), ("$d_x$", "$d_y$", "$d_z$"), lambda R: np.asarray(R)[..., :, 2]))
    try:
        assert "axis_z" in representation_names()
        rc, _, err = _run(capsys, "plot", "sphere", "--group", "T", "--repr", "axis_z", "--component", "z", "--step", "5", "--dpi", "40", "--out", str(tmp_path / "t.png"))
        assert rc == 0, err
    finally:
        from sarr_viz.plot.representation import unregister_representation

        unregister_representation("axis_z")


def test_every_training_representation_is_drawable(tmp_path):
    """The figures draw the trainer's representations through their one class: a quaternion is
    scipy's (x, y, z, w) up to sign, a canonic form needs a kappa, and the sphere map takes it."""
    from scipy.spatial.transform import Rotation

    from sarr_viz.errors import SymmetryError
    from sarr_viz.plot.representation import representation
    from sarr_viz.plot.so3 import plot_sphere

    R = Rotation.random(50, random_state=3).as_matrix()
    q = representation("quaternion", "II")
    assert q.components == ("x", "y", "z", "w")
    ref = Rotation.from_matrix(R).as_quat()
    np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", q.encode(R), ref)), 1.0, atol=1e-12)
    assert representation("SARR", "II").title == "SARR" and representation("sarr|C", "II").canonic_angles is not None
    trig = representation("trig|C", "II")  # sin/cos of the canonic angles: kappa_z = 2 folds gamma into [0, 180)
    g = np.radians(np.arange(0.0, 360.0, 7.0))
    Rz = Rotation.from_euler("z", g[:, None]).as_matrix()
    np.testing.assert_allclose(trig.encode(Rz)[:, trig.index("s_gamma")], np.sin(np.mod(g, np.pi)), atol=1e-9)
    with pytest.raises(SymmetryError):
        representation("trig|C", "T")  # no kappa expresses T
    out = plot_sphere(tmp_path / "q.png", sym="II", repr_name="quaternion", component="w", step=10.0, dpi=40)
    assert out.is_file() and _png(out).shape[0] > 0


def test_euler_figures_take_a_group_that_a_kappa_expresses(tmp_path, capsys):
    from sarr_viz.plot.panels import resolve_class

    assert resolve_class(group="D6").kappa == (2.0, 2.0, 6.0)  # C6 about z, Rx(pi), and Ry(pi) = Rz(pi) Rx(pi)
    rc, _, err = _run(capsys, "plot", "--group", "D6", "--no-glyphs", "--size", "5x2.5", "--dpi", "40", "--out", str(tmp_path / "d6.png"))
    assert rc == 0, err


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["plot", "so3", "--group", "Q7"], "invalid group 'Q7'"),
        (["plot", "so3", "--pose", "30,0"], "invalid pose '30,0'"),
        (["plot", "so3", "--pose", "a,b,c"], "invalid pose 'a,b,c'"),
        (["plot", "so3", "--axis", "w"], "unknown axis 'w'"),
        (["plot", "so3", "--hue-cmap", "viridis"], "not cyclic"),
        (["plot", "so3", "--gt", "no/such/gt.csv", "--kappa", "1,1,2"], "no/such/gt.csv"),
        (["plot", "so3", "--gt", "no/such/gt.csv"], "a class map (--dataset/--classes) or one symmetry"),
        (["plot", "--group", "T"], "plot so3 --group T"),
        (["plot", "--group", "T"], "`--repr harmonic`"),
        (["plot", "curves", "--group", "I"], "plot so3 --group I"),
        (["plot", "sphere", "--group", "T"], "no per-axis kappa"),
        (["plot", "sphere", "--class", "II", "--inplane", "x"], "invalid in-plane angles"),
        (["plot", "sphere", "--class", "II", "--component", "q"], "unknown SARR component 'q'"),
    ],
)
def test_bad_so3_input_fails_in_one_line(tmp_path, capsys, argv, needle):
    out = tmp_path / "x.png"
    rc, _, err = _run(capsys, *argv, "--out", str(out))
    assert rc == 2
    assert needle in err and len(err.strip().splitlines()) == 1
    assert _no_files(tmp_path)


def test_so3_missing_prediction_file(synthetic, tmp_path, capsys):
    gt, _, _ = synthetic
    rc, _, err = _run(capsys, "plot", "so3", "--gt", str(gt), "--pred", str(tmp_path / "missing.csv"), "--kappa", "1,1,2", "--out", str(tmp_path / "o.png"))
    assert rc == 2 and "missing.csv" in err and len(err.strip().splitlines()) == 1 and not (tmp_path / "o.png").exists()


# --------------------------------------------------------------------------------------
# --repr harmonic: the Euler grid and the curves coloured by the harmonic embedding


def _dot_collections(ax):
    from matplotlib.collections import PathCollection

    return [c for c in ax.collections if isinstance(c, PathCollection)]


@pytest.mark.parametrize("spec,spin", [("O", 90.0), ("T", 180.0), ("D6@0.1,0.2,0.3", None)])
def test_harmonic_panels_give_symmetric_copies_one_value(spec, spin):
    """P2 on the figure's own data: R and R @ g get the same panel values, for every g in G,
    and on a slice the pose at gamma + 360/n (R @ Rz(360/n)) carries the pose's values."""
    from sarr_viz.plot.panels import euler_subject, grid_panels

    subject = euler_subject(group=spec, repr_name="harmonic")
    assert subject.rep.name == "harmonic" and subject.bounds == {0: [], 1: [], 2: []}
    gp = grid_panels(subject, step=30.0)
    assert gp.so3 and (subject.cls is None) == (spec != "O")  # O is G(4,4,4); T and a tilted D6 have no kappa
    for panel in gp.panels:
        assert panel.values.shape == (len(panel), len(subject.rep.components))
        for g in subject.group.elements:
            assert np.abs(subject.rep.encode(panel.R @ g) - panel.values).max() < 1e-9
        if spin is not None:  # the copy R Rz(spin) is the grid pose at gamma + spin
            key = {(round(a, 6), round(c % 360.0, 6)): i for i, (a, c) in enumerate(zip(panel.x, panel.y))}
            other = np.array([key[(round(a, 6), round((c + spin) % 360.0, 6))] for a, c in zip(panel.x, panel.y)])
            assert np.abs(panel.values[other] - panel.values).max() < 1e-9
    assert np.ptp(np.concatenate([p.values for p in gp.panels])) > 0.3  # not a constant picture


def test_harmonic_grid_of_a_group_without_kappa(tmp_path, capsys):
    """``--group T --repr harmonic``: drawn on the Euler grid, colours = the values on a range
    symmetric about 0, no boundary lines, legend says so; same bytes twice; SARR refuses T."""
    from matplotlib.colors import to_rgb

    from sarr_viz.plot.grid import BOUNDARY_RGB, grid_figure
    from sarr_viz.plot.panels import euler_subject, grid_panels

    img = _png(_twice(capsys, tmp_path, "plot", "--group", "T", "--repr", "harmonic", "--component", "l3 m0", "--size", "8x5", "--dpi", "50"))
    assert img.shape == (250, 400, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    fig = grid_figure(group="T", repr_name="harmonic", component="l3 m0", step=30.0, size="8x5", dpi=40, glyphs=False)
    subject = euler_subject(group="T", repr_name="harmonic")
    panels = grid_panels(subject, step=30.0).panels
    v = np.concatenate([p.component("l3 m0") for p in panels])
    m = np.abs(v).max()
    first = fig.axes[0]
    dots = _dot_collections(first)[0]
    expect = values_to_rgb(panels[0].component("l3 m0"), "turbo", -m, m) / 255.0
    assert np.allclose(dots.get_facecolors()[:, :3], expect, atol=1e-6)
    assert np.isclose(fig.axes[-1].get_ylim()[0], -m) and np.isclose(fig.axes[-1].get_ylim()[1], m)  # the colour bar
    assert "$h_{l3,m0}$" in fig.axes[-1].get_ylabel()
    lines = [to_rgb(ln.get_color()) for ax in fig.axes for ln in ax.lines]
    assert not any(np.allclose(c, BOUNDARY_RGB) for c in lines)  # no symmetry boundary drawn
    sarr = grid_figure(sym="II", step=30.0, size="8x5", dpi=40, glyphs=False)  # the same test sees SARR's
    assert any(np.allclose(to_rgb(ln.get_color()), BOUNDARY_RGB) for ax in sarr.axes for ln in ax.lines)
    assert any("no symmetry boundaries" in t.get_text() for leg in fig.legends for t in leg.get_texts())


def test_harmonic_grid_all_components_and_a_kappa_class(tmp_path, capsys):
    """``--component all``: one panel per harmonic component; a kappa class draws with --repr harmonic too."""
    from sarr_viz import harmonic
    from sarr_viz.plot.grid import grid_figure

    fig = grid_figure(group="O", repr_name="harmonic", component="all", step=30.0, glyphs=False, dpi=30)
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible() and ax.get_title()]
    assert len(titles) == harmonic.dim("O") == 9 and "$h_{l4,m-2}$" in titles
    rc, _, err = _run(capsys, "plot", "--class", "II", "--repr", "harmonic", "--size", "6x3", "--dpi", "40", "--out", str(tmp_path / "ii.png"))
    assert rc == 0, err
    assert _png(tmp_path / "ii.png").shape == (120, 240, 3)
    # ITODD VII's band 23 varies faster than the default 10-deg alpha step resolves: the title warns.
    from sarr_viz.plot.panels import euler_subject, grid_panels

    assert "colours alias" in grid_panels(euler_subject("itodd:VII", repr_name="harmonic")).note
    assert grid_panels(euler_subject("itodd:VII", repr_name="harmonic"), step=5.0).note == ""
    assert grid_panels(euler_subject("itodd:VII")).note == ""  # SARR's alpha is not folded: nothing to alias


def test_harmonic_curves_have_no_jumps_where_trig_c_jumps():
    """The harmonic rows change by at most L * step between samples (L = the largest band), the
    wrap 360 -> 0 included, also through gimbal lock; trig|C jumps there and SARR at gimbal lock."""
    from sarr_viz.plot.curves import JUMP_THRESHOLDS
    from sarr_viz.plot.representation import harmonic_representation

    rep = harmonic_representation("tless:II")
    assert rep.lipschitz == 2.0  # C2: bands 1 and 2
    for axis in range(3):
        sw = sweep("II", axis, base_deg=(20.0, 0.0, 0.0), step_deg=0.5, extra=rep)
        h = sw.curves["harmonic"]
        bound = sw.thresholds["harmonic"]
        assert bound == pytest.approx(2.0 * np.radians(0.5), rel=1e-5)
        closed = np.concatenate([h, h[:1]])
        assert all(len(find_jumps(closed[:, j], bound)) == 0 for j in range(h.shape[1]))
        assert np.abs(np.diff(closed, axis=0)).max() > 0.2 * bound  # the bound is not vacuous
        if axis == 2:  # the turn about the symmetry axis: trig|C jumps at the boundary, even at 0.35
            assert len(find_jumps(sw.curves["trig_c"][:, 5], JUMP_THRESHOLDS["trig_c"])) > 0
        if axis == 1:  # through gimbal lock: SARR jumps, the embedding does not
            assert sw.gimbal.any()
            assert any(len(find_jumps(sw.curves["sarr"][:, j], JUMP_THRESHOLDS["sarr"])) for j in range(6))
    # A group without a kappa: the trig row and the embedding only.
    sw = sweep(_group("T", prefer="group"), 2, step_deg=1.0, rows=("trig",), extra=harmonic_representation("T"))
    assert set(sw.curves) == {"trig", "harmonic"}
    i, j = np.searchsorted(sw.theta_deg, [30.0, 210.0])  # Rz(180) is in T
    assert np.abs(sw.curves["harmonic"][i] - sw.curves["harmonic"][j]).max() < 1e-9


def test_curves_with_the_harmonic_row(tmp_path, capsys):
    from sarr_viz.plot.curves import curves_figure

    img = _png(_twice(capsys, tmp_path, "plot", "curves", "--class", "II", "--repr", "harmonic", "--size", "9x8", "--dpi", "40"))
    svg = _twice(capsys, tmp_path, "plot", "curves", "--group", "T", "--repr", "harmonic", "--sweep-step", "2", "--size", "9x5", ext="svg")
    assert svg.read_bytes().lstrip().startswith(b"<?xml")
    assert img.shape == (320, 360, 3) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50
    fig = curves_figure(group="I", repr_name="harmonic", step_deg=2.0, dpi=30)
    rows = [ax.get_ylabel() for ax in fig.axes if ax.get_ylabel()]
    assert len(rows) == 2 and "harmonic embedding" in rows[1] and "13 components" in rows[1]
    verdicts = [t.get_text() for ax in fig.axes[3:6] for t in ax.texts]
    assert all(v.startswith("continuous") for v in verdicts), verdicts
