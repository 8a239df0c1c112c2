"""BOP dataset layout (read/write, exact formats) and the rendered dataset generator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sarr_viz import grids
from sarr_viz.errors import InputError, SarrVizError
from sarr_viz.io import bop_dataset as bd

from .conftest import random_rotations

# --------------------------------------------------------------------------------------
# Formats


def test_scene_gt_round_trip_and_bop_layout(tmp_path):
    R = random_rotations(3, seed=1)
    gt = {10: [{"R": R[0], "t": [1.5, -2.0, 700.0], "obj_id": 5}], 2: [{"R": R[1], "t": [0, 0, 650.25], "obj_id": 1},
                                                                       {"R": R[2], "t": [3, 4, 800], "obj_id": 30}]}
    p = tmp_path / "scene_gt.json"
    bd.write_scene_gt(p, gt)
    text = p.read_text()
    lines = text.splitlines()
    # The BOP toolkit's layout: braces alone, one image per line, numeric key order, sorted value keys.
    assert lines[0] == "{" and lines[-1] == "}" and len(lines) == 4
    assert lines[1].startswith('  "2": [{"cam_R_m2c": [') and lines[2].startswith('  "10": ')
    assert '"cam_t_m2c": [0.0, 0.0, 650.25], "obj_id": 1}' in lines[1]
    assert json.loads(text)["10"][0]["obj_id"] == 5
    back = bd.read_scene_gt(p)
    assert sorted(back) == [2, 10]
    assert np.array_equal(back[2][1]["R"], R[2]) and back[2][1]["obj_id"] == 30
    assert np.allclose(back[10][0]["t"], [1.5, -2.0, 700.0])


def test_camera_info_models_info_round_trip(tmp_path):
    K = np.array([[1075.65, 0, 367.06], [0, 1073.90, 247.06], [0, 0, 1]])
    bd.write_scene_camera(tmp_path / "scene_camera.json", {0: {"K": K, "depth_scale": 0.1}, 1: {"K": K, "depth_scale": 0.1}})
    cams = bd.read_scene_camera(tmp_path / "scene_camera.json")
    assert np.allclose(cams[1]["K"], K) and cams[0]["depth_scale"] == 0.1
    raw = json.loads((tmp_path / "scene_camera.json").read_text())
    assert raw["0"]["cam_K"] == [float(v) for v in K.reshape(9)]
    info = {0: [{"bbox_obj": [1, 2, 30, 40], "bbox_visib": [1, 2, 20, 40], "px_count_all": 1200, "px_count_valid": 700,
                 "px_count_visib": 800, "visib_fract": 0.6667}]}
    bd.write_scene_gt_info(tmp_path / "scene_gt_info.json", info)
    assert bd.read_scene_gt_info(tmp_path / "scene_gt_info.json")[0][0]["visib_fract"] == pytest.approx(0.6667)
    sym = np.eye(4)
    sym[:3, :3] = np.diag([-1.0, -1.0, 1.0])
    models = {1: {"diameter": 172.06, "min_x": -5.0, "min_y": -6.0, "min_z": -7.0, "size_x": 10.0, "size_y": 12.0, "size_z": 14.0,
                  "symmetries_discrete": [sym], "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}}
    bd.write_models_info(tmp_path / "models_info.json", models)
    raw = json.loads((tmp_path / "models_info.json").read_text())
    assert raw["1"]["symmetries_discrete"] == [[float(v) for v in sym.reshape(16)]]
    back = bd.read_models_info(tmp_path / "models_info.json")
    assert back[1]["diameter"] == 172.06 and back[1]["symmetries_discrete"].shape == (1, 4, 4)
    assert np.array_equal(back[1]["symmetries_continuous"][0]["axis"], [0, 0, 1])


@pytest.mark.parametrize("cls", ["tless:II", "tless:III", "itodd:II", "itodd:IX", "tless:IV"])
def test_models_info_symmetries_are_symmetries_of_the_glyph(cls):
    """The BOP symmetries written for a glyph map its surface onto itself (BOP's own test, SPEC §6)."""
    from sarr_viz.geometry import entry_for_mesh, glyph_for_class, load_asset
    from sarr_viz.symmetry import parse_kappa

    mesh = load_asset(glyph_for_class(cls))
    entry = entry_for_mesh(mesh, parse_kappa(cls))
    pts = np.asarray(mesh.sample(400, seed=0))
    mats = list(entry.get("symmetries_discrete", []))
    for s in entry.get("symmetries_continuous", []):
        axis = np.asarray(s["axis"], float)
        from scipy.spatial.transform import Rotation

        mats += [np.block([[Rotation.from_rotvec(axis * a).as_matrix(), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
                 for a in (0.7, 2.0)]
    assert mats, "a symmetric class lists symmetries"
    for T in mats:
        T = np.asarray(T).reshape(4, 4)
        moved = pts @ T[:3, :3].T + T[:3, 3]
        _, d, _ = mesh.nearest.on_surface(moved)
        assert d.max() < 0.05, (cls, d.max())  # mm: the glyphs are exactly symmetric
    hull = np.asarray(mesh.convex_hull.vertices)
    assert entry["diameter"] == pytest.approx(np.linalg.norm(hull[:, None] - hull[None], axis=-1).max(), rel=1e-9)
    lo = np.asarray(mesh.vertices).min(0)
    assert [entry["min_x"], entry["min_y"], entry["min_z"]] == pytest.approx(lo.tolist())


def test_depth_and_mask_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    depth = np.where(rng.random((30, 40)) > 0.3, rng.uniform(400, 1200, (30, 40)), 0).astype(np.float32)
    bd.write_depth(tmp_path / "d.png", depth, depth_scale=0.1)
    back = bd.read_depth(tmp_path / "d.png", 0.1)
    assert back.shape == (30, 40) and back.dtype == np.float32
    assert np.abs(back - depth).max() <= 0.05 + 1e-4
    assert np.array_equal(back == 0, depth == 0)
    from PIL import Image

    assert np.asarray(Image.open(tmp_path / "d.png")).dtype == np.uint16
    with pytest.raises(InputError, match="does not fit uint16"):
        bd.write_depth(tmp_path / "far.png", np.full((4, 4), 7000.0), depth_scale=0.1)
    mask = depth > 800
    bd.write_mask(tmp_path / "m.png", mask)
    assert np.array_equal(bd.read_mask(tmp_path / "m.png"), mask)
    assert set(np.unique(np.asarray(Image.open(tmp_path / "m.png")))) <= {0, 255}
    with pytest.raises(InputError, match="m_missing.png"):
        bd.read_mask(tmp_path / "m_missing.png")
    (tmp_path / "junk.png").write_bytes(b"not a png")
    with pytest.raises(InputError, match="junk.png: cannot read image"):
        bd.read_depth(tmp_path / "junk.png")


def test_gt_info_from_masks():
    m = np.zeros((10, 12), bool)
    m[2:6, 3:9] = True
    v = m.copy()
    v[2:6, 3:5] = False
    depth = np.where(v, 500.0, 0.0)
    depth[3, 6] = 0.0
    info = bd.gt_info_from_masks(m, v, depth)
    assert info["bbox_obj"] == [3, 2, 6, 4] and info["bbox_visib"] == [5, 2, 4, 4]
    assert info["px_count_all"] == 24 and info["px_count_visib"] == 16 and info["px_count_valid"] == 15
    assert info["visib_fract"] == pytest.approx(16 / 24)
    empty = bd.gt_info_from_masks(np.zeros((4, 4), bool), np.zeros((4, 4), bool))
    assert empty["bbox_obj"] == [-1, -1, 0, 0] and empty["visib_fract"] == 0.0


def test_reader_errors_name_the_file(tmp_path):
    p = tmp_path / "scene_gt.json"
    p.write_text('{"0": [{"cam_R_m2c": [1, 0, 0], "cam_t_m2c": [0, 0, 1], "obj_id": 1}]}')
    with pytest.raises(InputError, match=r"scene_gt.json: image 0, instance 0: cam_R_m2c must be 9 numbers"):
        bd.read_scene_gt(p)
    p.write_text('{"0": [\n{"cam_R_m2c": }]}')
    with pytest.raises(InputError, match=r"scene_gt.json:2: not valid JSON"):
        bd.read_scene_gt(p)
    c = tmp_path / "scene_camera.json"
    c.write_text('{"0": {"depth_scale": 0.1}}')
    with pytest.raises(InputError, match="scene_camera.json: image 0: needs cam_K"):
        bd.read_scene_camera(c)
    with pytest.raises(InputError, match="no such file"):
        bd.read_models_info(tmp_path / "models_info.json")


def test_not_a_bop_folder(tmp_path):
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "notes.txt").write_text("hello")
    with pytest.raises(InputError, match=rf"{tmp_path}: not a BOP dataset: expected <split>/<scene>/scene_gt.json"):
        bd.read_split(tmp_path)
    with pytest.raises(InputError, match="no such dataset folder"):
        bd.read_split(tmp_path / "nope")
    with pytest.raises(InputError, match=r"stuff: not a BOP dataset split"):
        bd.read_split(tmp_path, "stuff")


# --------------------------------------------------------------------------------------
# The rendered generator (needs EGL)


def _cfg(**kw):
    from sarr_viz.datasets import RenderConfig, parse_objects

    base = dict(objects=parse_objects("II,IV"), n=6, size=40, space="T")
    base.update(kw)
    return RenderConfig(**base)


@pytest.fixture(scope="module")
def egl():
    import trimesh

    from sarr_viz.render import RenderError, get_renderer

    try:
        get_renderer(8, 8).render_depth(trimesh.creation.box((1.0, 1.0, 1.0)), np.eye(3), [0, 0, 10])
    except RenderError as exc:  # pragma: no cover
        pytest.skip(f"offscreen rendering unavailable: {exc}")


@pytest.mark.render
def test_render_dataset_layout_and_content(tmp_path, egl):
    from sarr_viz.datasets import render_dataset

    out = tmp_path / "ds"
    s = render_dataset(out, _cfg(occluders=2), progress=False)
    assert s.rendered == 12 and s.skipped == 0
    assert json.loads((out / "classes.json").read_text()) == {"1": "tless:II", "2": "tless:IV"}
    models = bd.read_models_info(out / "models" / "models_info.json")
    assert sorted(models) == [1, 2] and (out / "models" / "obj_000001.ply").is_file()
    assert "symmetries_continuous" in models[2] and "symmetries_discrete" in models[1]
    idx = bd.read_split(out, "train")
    assert len(idx) == 12 and set(idx.obj_id.tolist()) == {1, 2} and list(idx.scene_id[:6]) == [1] * 6
    T = grids.tless_grid("T").matrices
    for i in range(len(idx)):
        # Poses come from T, the camera looks at the model origin, images are consistent.
        assert np.min(np.abs(T - idx.R[i]).reshape(len(T), -1).max(axis=1)) < 1e-9
        assert idx.t[i, 0] == 0 and idx.t[i, 1] == 0 and idx.t[i, 2] > 0
        scene = idx.scene_dir(i)
        depth = bd.read_depth(bd.image_path(scene, "depth", idx.im_id[i]), idx.depth_scale[i])
        full = bd.read_mask(bd.mask_path(scene, "mask", idx.im_id[i], 0))
        vis = bd.read_mask(bd.mask_path(scene, "mask_visib", idx.im_id[i], 0))
        assert depth.shape == (40, 40) and full.shape == (40, 40)
        assert not (vis & ~full).any() and vis.sum() > 0
        r = models[int(idx.obj_id[i])]["diameter"]
        obj_depth = depth[vis]
        assert obj_depth.min() > idx.t[i, 2] - r and obj_depth.max() < idx.t[i, 2] + r
        assert idx.visib_fract[i] == pytest.approx(vis.sum() / full.sum())
    assert np.allclose(idx.K[0], idx.K[-1])


@pytest.mark.render
def test_occluders_reduce_visibility(tmp_path, egl):
    from sarr_viz.datasets import render_dataset

    render_dataset(tmp_path / "occ", _cfg(n=20, occluders=3, seed=2), progress=False)
    idx = bd.read_split(tmp_path / "occ", "train")
    assert (idx.visib_fract < 0.98).sum() >= 3 and (idx.visib_fract > 0).all()
    render_dataset(tmp_path / "clean", _cfg(n=5), progress=False)
    assert np.allclose(bd.read_split(tmp_path / "clean", "train").visib_fract, 1.0)


@pytest.mark.render
def test_render_resumes_exactly_after_an_interruption(tmp_path, egl, monkeypatch):
    from sarr_viz import datasets

    cfg = _cfg(n=8, occluders=1, depth_noise_mm=1.0, inplane_deg=20.0, seed=3)
    datasets.render_dataset(tmp_path / "whole", cfg, progress=False, checkpoint_every=3)

    calls = {"n": 0}
    real = datasets.write_mask

    def flaky(path, mask, **kw):
        calls["n"] += 1
        if calls["n"] == 2 * 5 + 1:  # the first mask of image 5
            raise KeyboardInterrupt
        real(path, mask, **kw)

    monkeypatch.setattr(datasets, "write_mask", flaky)
    with pytest.raises(KeyboardInterrupt):
        datasets.render_dataset(tmp_path / "cut", cfg, progress=False, checkpoint_every=3)
    monkeypatch.setattr(datasets, "write_mask", real)
    # Images are committed in whole chunks: what was complete before image 5 stays listed.
    listed = len(bd.read_scene_gt(tmp_path / "cut" / "train" / "000001" / "scene_gt.json"))
    assert 1 <= listed <= 5
    # A kill -9 between writing a temporary and renaming it leaves one behind: the rerun removes it.
    stale = tmp_path / "cut" / "train" / "000001" / "depth" / ".000006.png.k9x2ab.tmp.png"
    stale.write_bytes(b"half a png")
    s = datasets.render_dataset(tmp_path / "cut", cfg, progress=False, checkpoint_every=3)
    assert s.skipped == listed and s.rendered == 16 - listed
    for f in sorted((tmp_path / "whole").rglob("*")):
        if f.is_file():
            g = tmp_path / "cut" / f.relative_to(tmp_path / "whole")
            assert g.is_file() and g.read_bytes() == f.read_bytes(), f
    assert not list((tmp_path / "cut").rglob("*.tmp*"))  # no temporaries, old or new


def _same_files(a: Path, b: Path) -> None:
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert fa == fb
    for rel in fa:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


@pytest.mark.render
def test_workers_render_byte_identical_and_resume(tmp_path, egl):
    from sarr_viz.datasets import render_dataset

    cfg = _cfg(n=9, occluders=1, depth_noise_mm=0.5, inplane_deg=15.0, gray=True, seed=5)
    one = render_dataset(tmp_path / "one", cfg, progress=False, workers=1, checkpoint_every=4)
    two = render_dataset(tmp_path / "two", cfg, progress=False, workers=2, checkpoint_every=4)
    assert (one.workers, two.workers, one.rendered, two.rendered) == (1, 2, 18, 18)
    _same_files(tmp_path / "one", tmp_path / "two")
    # Resume with workers: a run stopped after 3 images of object 2 continues to the same bytes.
    scene = tmp_path / "two" / "train" / "000002"
    for name, read, write in (("scene_gt.json", bd.read_scene_gt, bd.write_scene_gt),
                              ("scene_gt_info.json", bd.read_scene_gt_info, bd.write_scene_gt_info)):
        write(scene / name, {k: v for k, v in read(scene / name).items() if k < 3})
    (scene / "depth" / "000004.png").unlink()
    again = render_dataset(tmp_path / "two", cfg, progress=False, workers=2)
    assert (again.skipped, again.rendered) == (12, 6)
    _same_files(tmp_path / "one", tmp_path / "two")


@pytest.mark.render
def test_render_refuses_other_settings(tmp_path, egl):
    from sarr_viz.datasets import render_dataset

    render_dataset(tmp_path / "ds", _cfg(n=3), progress=False)
    with pytest.raises(InputError, match="other settings .*size"):
        render_dataset(tmp_path / "ds", _cfg(n=3, size=48), progress=False)
    s = render_dataset(tmp_path / "ds", _cfg(n=3, size=48), progress=False, overwrite=True)
    assert s.rendered == 6
    assert bd.read_depth(bd.image_path(tmp_path / "ds" / "train" / "000001", "depth", 0)).shape == (48, 48)


@pytest.mark.render
def test_a_failed_run_without_images_accepts_corrected_settings(tmp_path, egl, monkeypatch):
    from sarr_viz import datasets, render
    from sarr_viz.render import RenderError

    class NoGL:  # EGL failing at the first render, after the settings and models are written
        def __init__(self, *args):
            self.K = render.default_intrinsics(40, 40)

        def __getattr__(self, name):
            raise RenderError("cannot start the offscreen renderer (simulated)")

    monkeypatch.setattr(render, "get_renderer", NoGL)
    monkeypatch.setattr(datasets, "get_renderer", NoGL, raising=False)
    with pytest.raises(RenderError):
        datasets.render_dataset(tmp_path / "ds", _cfg(n=3), progress=False)
    assert (tmp_path / "ds" / "train" / "render_config.json").is_file()  # the settings were written, no image
    monkeypatch.undo()
    s = datasets.render_dataset(tmp_path / "ds", _cfg(n=3, size=48, objects=datasets.parse_objects("III")), progress=False)
    assert (s.rendered, s.skipped) == (3, 0)
    assert json.loads((tmp_path / "ds" / "classes.json").read_text()) == {"1": "tless:III"}


def test_parse_objects_and_config_errors(tmp_path):
    from sarr_viz.datasets import RenderConfig, parse_objects

    assert [o.cls for o in parse_objects("II,III,1,1,6,itodd:IX")] == ["II", "III", "1,1,6", "itodd:IX"]
    # A group's frame keeps its three numbers (digits of an axis are not taken for a kappa).
    assert [o.cls for o in parse_objects("II,group:O@0.1,0.2,0.3,group:C4@axis=0,0,1,1,1,6")] == \
        ["II", "group:O@0.1,0.2,0.3", "group:C4@axis=0,0,1", "1,1,6"]
    with pytest.raises(SarrVizError, match="unknown symmetry class .XII."):
        parse_objects("II,XII")
    with pytest.raises(InputError, match="three entries"):
        parse_objects("II,1,1")
    with pytest.raises(InputError, match="one mesh per object"):
        parse_objects("II,III", ["a.ply"])
    with pytest.raises(InputError, match="nope.ply: mesh file not found"):
        RenderConfig(objects=parse_objects("II", [str(tmp_path / "nope.ply")])).validate()
    with pytest.raises(InputError, match="--n"):
        RenderConfig(objects=parse_objects("II"), n=0).validate()


def test_sample_rotations():
    from sarr_viz.datasets import sample_rotations

    R = sample_rotations("T", 500, seed=1)
    T = grids.tless_grid("T").matrices
    keys = {tuple(np.round(r, 9).ravel()) for r in R}
    assert len(keys) == 500  # no repeats while the grid lasts
    assert all(np.min(np.abs(T - r).reshape(len(T), -1).max(1)) < 1e-12 for r in R[:50])
    assert np.array_equal(sample_rotations("T", 50, seed=1), sample_rotations("T", 50, seed=1))
    Rr = sample_rotations("random", 100, seed=0)
    assert np.allclose(Rr @ np.swapaxes(Rr, 1, 2), np.eye(3), atol=1e-9)


@pytest.mark.render
def test_cli_render_dataset(tmp_path, egl, capsys):
    from sarr_viz.cli import main

    rc = main(["render-dataset", "--classes", "III", "--n", "3", "--val-n", "2", "--size", "32", "--out", str(tmp_path / "d"), "--no-progress", "--gray"])
    assert rc == 0
    out = capsys.readouterr().out
    assert "3 images rendered" in out and "2 images rendered" in out
    assert len(bd.read_split(tmp_path / "d", "val")) == 2
    assert bd.image_path(tmp_path / "d" / "train" / "000001", "gray", 0).is_file()
    assert main(["render-dataset", "--classes", "II", "--mesh", str(tmp_path / "missing.ply"), "--out", str(tmp_path / "e")]) == 2
    assert "missing.ply: mesh file not found" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# Any rotation group (SPEC §9)


def test_parse_group_lists():
    from sarr_viz.datasets import parse_group_list, parse_objects

    assert parse_group_list("T,O,I,D6,Cinf,Dinf") == ["group:T", "group:O", "group:I", "group:D6", "group:Cinf", "group:Dinf"]
    # A frame's three numbers stay with their group; a bare I is the icosahedral group here.
    assert parse_group_list("T@0.1,0.2,0.3,I,C4@axis=1,0,0") == ["group:T@0.1,0.2,0.3", "group:I", "group:C4@axis=1,0,0"]
    objs = parse_objects("II", groups="I,O")
    assert [o.cls for o in objs] == ["II", "group:I", "group:O"]
    with pytest.raises(InputError, match="Q7"):
        parse_group_list("T,Q7")
    with pytest.raises(InputError, match="give one mesh per object"):
        parse_objects(None, ["a.ply"], groups="T,O")
    with pytest.raises(InputError, match="no objects to render"):
        parse_objects(None)


@pytest.mark.parametrize("spec", ["group:T", "group:O", "group:I", "group:D6", "group:Cinf", "group:Dinf", "group:O@0.3,0.2,0.1",
                                  "group:T@1,-0.5,2"])
def test_the_solid_of_a_group_has_exactly_that_group(spec):
    """What --groups renders: the shipped solid of the group's type, turned into its frame; the
    mesh's detected group is the group asked for, and models_info lists its BOP symmetries."""
    from sarr_viz.datasets import group_glyph
    from sarr_viz.geometry import entry_for_mesh
    from sarr_viz.geometry.detect import detect_symmetry
    from sarr_viz.groups import group_from_bop, same_group
    from sarr_viz.mapping import resolve_object_class

    group = resolve_object_class(spec).group()
    mesh = group_glyph(spec)
    assert same_group(detect_symmetry(mesh).group, group)
    entry = entry_for_mesh(mesh, group)
    assert same_group(group_from_bop(entry), group)


@pytest.mark.render
def test_render_groups_and_a_mesh_with_a_detected_group(tmp_path, egl, capsys):
    from sarr_viz.cli import main
    from sarr_viz.groups import group_from_bop, same_group
    from sarr_viz.mapping import ClassMap, GroupClass
    from sarr_viz.train.data import BopDataset

    out = tmp_path / "solids"
    rc = main(["render-dataset", "--classes", "II", "--groups", "T,O@0.3,0.2,0.1,I", "--n", "4", "--size", "32",
               "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    classes = json.loads((out / "classes.json").read_text())
    assert classes == {"1": "tless:II", "2": "group:T", "3": "group:O@0.3,0.2,0.1", "4": "group:I"}
    cmap = ClassMap.from_args(classes_file=out / "classes.json")
    assert isinstance(cmap(2), GroupClass) and cmap(3).kappa is None and cmap(1).kappa == (1.0, 1.0, 2.0)
    info = json.loads((out / "models" / "models_info.json").read_text())
    for oid in (2, 3, 4):
        assert same_group(group_from_bop(info[str(oid)]), cmap(oid).group())
    # Groups are posed uniformly on SO(3) (auto space), the class in T.
    idx = bd.read_split(out, "train")
    T = grids.tless_grid("T").matrices
    on_T = [np.min(np.abs(T - r).reshape(len(T), -1).max(1)) < 1e-9 for r in idx.R]
    assert all(on_T[i] == (idx.obj_id[i] == 1) for i in range(len(idx)))
    ds = BopDataset(out, "train", size=16)
    assert np.isnan(ds[4]["kappa"].numpy()).all() and np.allclose(ds[4]["R_canonic"].numpy(), ds[4]["R"].numpy())
    # A mesh alone: its group is detected and recorded.
    rc = main(["render-dataset", "--mesh", str(out / "models" / "obj_000003.ply"), "--n", "2", "--size", "32",
               "--out", str(tmp_path / "mesh"), "--no-progress"])
    assert rc == 0
    rec = json.loads((tmp_path / "mesh" / "classes.json").read_text())["1"]
    assert rec.startswith("group:O@") and same_group(ClassMap.from_args(classes_file=tmp_path / "mesh" / "classes.json")(1).group(),
                                                     cmap(3).group())


def test_units_of_render_dataset_meshes_bad_input(tmp_path, capsys):
    """``render-dataset --units``: the same choices and rule as ``detect --units``; a unit
    without meshes or an unknown unit is one line, exit 2, before any work."""
    from sarr_viz.cli import main
    from sarr_viz.datasets import RenderConfig, parse_objects

    with pytest.raises(InputError, match="unknown unit 'inch'"):
        parse_objects("II", [str(tmp_path / "a.ply")], units="inch")
    with pytest.raises(InputError, match="--units m is the unit of the --mesh files"):
        parse_objects("II", units="m")
    assert main(["render-dataset", "--classes", "II", "--units", "m", "--out", str(tmp_path / "u")]) == 2
    assert "--units m is the unit of the --mesh files" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["render-dataset", "--classes", "II", "--mesh", "a.ply", "--units", "inch", "--out", str(tmp_path / "u")])
    assert exc.value.code == 2 and "invalid choice: 'inch'" in capsys.readouterr().err
    assert not (tmp_path / "u").exists()
    # A config without a unit is stored as before (older folders resume); a unit is stored.
    assert "units" not in RenderConfig(objects=parse_objects("II")).to_json()["objects"][0]
    mesh = tmp_path / "box.ply"
    import trimesh

    trimesh.creation.box((0.08, 0.06, 0.04)).export(mesh)
    assert RenderConfig(objects=parse_objects("II", [str(mesh)], units="m")).to_json()["objects"][0]["units"] == "m"


@pytest.mark.render
def test_render_dataset_reads_a_metre_mesh_with_units(tmp_path, egl, capsys):
    """A mesh in metres with ``--units m``: detected and written in mm as its millimetre original,
    no warning; ``--units mm`` on it keeps mm and warns that 0.1 mm is implausible."""
    from sarr_viz.cli import main
    from sarr_viz.geometry import load_asset, mesh_diameter
    from sarr_viz.geometry.detect import detect_symmetry
    from sarr_viz.groups import same_group
    from sarr_viz.mapping import ClassMap

    mm = load_asset("tless_II")
    metre = mm.copy()
    metre.apply_scale(0.001)
    path = tmp_path / "part_m.ply"
    metre.export(path)
    capsys.readouterr()
    rc = main(["render-dataset", "--mesh", str(path), "--units", "m", "--n", "2", "--size", "32",
               "--out", str(tmp_path / "d"), "--no-progress"])
    out = capsys.readouterr()
    assert rc == 0 and "warning" not in out.err, out.err
    group = ClassMap.from_args(classes_file=tmp_path / "d" / "classes.json")(1).group()
    assert same_group(group, detect_symmetry(mm).group)
    import trimesh

    model = trimesh.load(tmp_path / "d" / "models" / "obj_000001.ply")
    assert abs(mesh_diameter(np.asarray(model.vertices)) - mesh_diameter(np.asarray(mm.vertices))) < 1e-3
    cfg = json.loads((tmp_path / "d" / "train" / "render_config.json").read_text())
    assert cfg["objects"][0]["units"] == "m"
    main(["render-dataset", "--mesh", str(path), "--units", "mm", "--n", "2", "--size", "32",
          "--out", str(tmp_path / "e"), "--no-progress"])
    assert "implausible for an object in millimetres" in capsys.readouterr().err
