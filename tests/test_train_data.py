"""The BOP loader and the appendix C.1 preprocessing, on tiny datasets made in the test."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from sarr_viz import sarr
from sarr_viz.errors import InputError
from sarr_viz.io import bop_dataset as bd
from sarr_viz.representations import get_representation
from sarr_viz.train.data import BopDataset, Preprocessing, holdout_split, resize_pad

# --------------------------------------------------------------------------------------
# Hand-made BOP data: flat depth patches with known values


def _write_split(root: Path, split: str, images: list[dict], K=None, models: dict | None = None, classes: dict | None = None) -> None:
    """images: [{"scene": s, "im": i, "depth": (H, W) mm, "inst": [(obj_id, R, t, mask, mask_visib)]}]."""
    K = np.array([[100.0, 0, 20], [0, 100.0, 15], [0, 0, 1]]) if K is None else K
    scenes: dict[int, dict] = {}
    for img in images:
        sc = scenes.setdefault(img["scene"], {"gt": {}, "info": {}, "cam": {}})
        d = root / split / f"{img['scene']:06d}"
        (d / "depth").mkdir(parents=True, exist_ok=True)
        bd.write_depth(bd.image_path(d, "depth", img["im"]), img["depth"], 0.1)
        (d / "mask").mkdir(exist_ok=True)
        (d / "mask_visib").mkdir(exist_ok=True)
        sc["gt"][img["im"]] = []
        sc["info"][img["im"]] = []
        for gi, (oid, R, t, m, mv) in enumerate(img["inst"]):
            bd.write_mask(bd.mask_path(d, "mask", img["im"], gi), m)
            bd.write_mask(bd.mask_path(d, "mask_visib", img["im"], gi), mv)
            sc["gt"][img["im"]].append({"R": R, "t": t, "obj_id": oid})
            sc["info"][img["im"]].append(bd.gt_info_from_masks(m, mv, img["depth"]))
        sc["cam"][img["im"]] = {"K": K, "depth_scale": 0.1}
    for s, sc in scenes.items():
        d = root / split / f"{s:06d}"
        bd.write_scene_gt(d / "scene_gt.json", sc["gt"])
        bd.write_scene_gt_info(d / "scene_gt_info.json", sc["info"])
        bd.write_scene_camera(d / "scene_camera.json", sc["cam"])
    if models is not None:
        (root / "models").mkdir(exist_ok=True)
        bd.write_models_info(root / "models" / "models_info.json", models)
    if classes is not None:
        (root / "classes.json").write_text(json.dumps(classes))


def _plane(value: float, box=(5, 25, 8, 32), shape=(30, 40)):
    depth = np.zeros(shape, np.float32)
    m = np.zeros(shape, bool)
    y0, y1, x0, x1 = box
    m[y0:y1, x0:x1] = True
    depth[m] = value
    return depth, m


@pytest.fixture
def flat(tmp_path) -> Path:
    """Two objects (classes II and IV) as flat planes at 500 and 700 mm, with holes and outliers."""
    return write_flat(tmp_path)


def write_flat(root: Path) -> Path:
    """The :func:`flat` dataset in ``root`` (also used by tests/test_bad_input_train.py)."""
    R = sarr.euler_to_matrix(np.array([[0.3, 0.0, 1.0], [1.2, 0.0, 2.5], [0.2, 0.1, 4.0]]))
    images = []
    d, m = _plane(500.0)
    d[10, 12] = 0.0  # invalid (no depth)
    d[12, 14] = 300.0  # outside the depth range
    images.append({"scene": 1, "im": 0, "depth": d, "inst": [(1, R[0], [0, 0, 500.0], m, m)]})
    d, m = _plane(500.0, box=(10, 20, 4, 36))  # wide and short: padding above and below
    images.append({"scene": 1, "im": 1, "depth": d, "inst": [(1, R[1], [0, 0, 500.0], m, m)]})
    d, m = _plane(700.0)
    images.append({"scene": 2, "im": 0, "depth": d, "inst": [(2, R[2], [0, 0, 700.0], m, m)]})
    models = {1: {"diameter": 100.0, "min_x": -50, "min_y": -50, "min_z": -50, "size_x": 100, "size_y": 100, "size_z": 100},
              2: {"diameter": 50.0, "min_x": -25, "min_y": -25, "min_z": -25, "size_x": 50, "size_y": 50, "size_z": 50}}
    _write_split(root, "train", images, models=models, classes={"1": "tless:II", "2": "tless:IV"})
    return root


def test_resize_pad_keeps_aspect():
    out = resize_pad(np.ones((20, 40), np.float32), 32)
    assert out.shape == (32, 32)
    assert np.allclose(out[8:24], 1.0) and np.all(out[:8] == 0) and np.all(out[24:] == 0)
    tall = resize_pad(np.ones((50, 10), np.float32), 25)
    assert np.allclose(tall[:, 10:15], 1.0) and np.all(tall[:, :10] == 0) and np.all(tall[:, 15:] == 0)
    same = np.random.default_rng(0).random((16, 16)).astype(np.float32)
    assert np.array_equal(resize_pad(same, 16), same)


def test_fill_clamp_invert(flat):
    ds = BopDataset(flat, "train", depth_range=(400.0, 600.0), standardize=False, size=24)
    p = ds.patch(0)
    # Crop = the mask's box (20 x 24), so the object fills the width; fill/invert: 500 mm -> 0.5 everywhere.
    assert p.shape == (24, 24)
    inner = p[3:21, 2:22]
    assert np.allclose(inner, 0.5, atol=1e-6)  # the hole and the 300 mm outlier were filled with the mean
    assert p.max() <= 1.0 and p.min() >= 0.0
    # The wide patch (10 x 32) is padded above and below with the background value 0.
    q = ds.patch(1)
    assert np.all(q[:6] == 0) and np.all(q[-6:] == 0) and np.allclose(q[9:15], 0.5)
    # 700 mm lies beyond the range: clamped to 600 -> 0 (as far as the background).
    assert np.allclose(ds.patch(2), 0.0)


def test_divide_by_class_centre_depth(flat):
    """Dividing by the class's mean t_z puts objects at different distances on one scale."""
    plain = BopDataset(flat, "train", depth_range=(400.0, 800.0), standardize=False, size=24)
    div = BopDataset(flat, "train", depth_range=(400.0, 800.0), standardize=False, size=24, divide_center_depth=True)
    assert div.preprocessing.center_depth == {1: 500.0, 2: 700.0}
    assert div.preprocessing.center_depth_all == pytest.approx(1700.0 / 3)
    a, b = plain.patch(0)[12, 12], plain.patch(2)[12, 12]
    assert a == pytest.approx(0.75) and b == pytest.approx(0.25)
    c, d = div.patch(0)[12, 12], div.patch(2)[12, 12]
    assert c == pytest.approx(d, abs=1e-6)  # both at the mean centre depth now
    assert c == pytest.approx((800 - 1700 / 3) / 400, abs=1e-5)


def test_auto_depth_range_and_standardisation(flat):
    ds = BopDataset(flat, "train", size=24, stats_samples=100)
    lo, hi = ds.preprocessing.depth_range
    # From t_z and the diameters: 500 - 0.6 * 100 and 700 + 0.6 * 50.
    assert lo == math.floor(440.0) and hi == math.ceil(730.0)
    imgs = torch.stack([ds[i]["image"] for i in range(len(ds))])
    assert float(imgs.mean()) == pytest.approx(0.0, abs=1e-4)
    assert float(imgs.std(unbiased=False)) == pytest.approx(1.0, abs=1e-3)
    # The statistics follow the scope: one object's patches have their own.
    one = BopDataset(flat, "train", size=24, objects=[2])
    assert one.preprocessing.mean != pytest.approx(ds.preprocessing.mean)


def test_items_targets_and_labels(flat):
    ds = BopDataset(flat, "train", size=24, representation="trig|C")
    assert [c.name for c in ds.classes] == ["tless:II", "tless:IV"]
    item = ds[2]
    assert item["image"].shape == (1, 24, 24) and item["image"].dtype == torch.float32
    assert item["R"].dtype == torch.float64 and item["target"].shape == (6,)
    assert int(item["obj_id"]) == 2 and int(item["scene_id"]) == 2 and int(item["im_id"]) == 0 and int(item["gt_idx"]) == 0
    assert int(item["class_index"]) == 1 and torch.isinf(item["kappa"][2])
    # tless:IV turns freely about z: the canonic pose keeps the z axis and has gamma = 0, and the
    # target is (sin, cos) of its XYZ Euler angles (checked with scipy, not with the code under test).
    from scipy.spatial.transform import Rotation

    R, Rc = item["R"].numpy(), item["R_canonic"].numpy()
    assert np.allclose(Rc[:, 2], R[:, 2], atol=1e-9) and np.allclose(Rc.T @ Rc, np.eye(3), atol=1e-9)
    angles = Rotation.from_matrix(Rc).as_euler("XYZ")
    assert abs(angles[2]) < 1e-9
    assert np.allclose(item["target"].numpy(), np.concatenate([np.sin(angles), np.cos(angles)]), atol=1e-6)
    assert float(item["visib_fract"]) == 1.0
    with pytest.raises(IndexError):
        ds[3]


# --------------------------------------------------------------------------------------
# Bad input


def test_unknown_object_id_names_scene_gt(flat):
    (flat / "classes.json").write_text(json.dumps({"1": "tless:II"}))
    with pytest.raises(InputError, match=r"train/000002/scene_gt.json: obj_id 2 is not in the class map .*known ids: 1"):
        BopDataset(flat, "train", depth_range=(400, 800))
    # Restricting to known objects is fine.
    assert len(BopDataset(flat, "train", depth_range=(400, 800), objects=[1])) == 2


def test_missing_class_map_and_models(flat):
    (flat / "classes.json").unlink()
    with pytest.raises(InputError, match="no class map"):
        BopDataset(flat, "train")
    assert len(BopDataset(flat, "train", class_map={"1": "II", "2": "1,1,inf"}, depth_range=(400, 800))) == 3
    (flat / "models" / "models_info.json").unlink()
    with pytest.raises(InputError, match=r"models/models_info.json: missing"):
        BopDataset(flat, "train", class_map="tless")
    bd.write_models_info(flat / "models" / "models_info.json", {1: {"diameter": 10.0}})
    with pytest.raises(InputError, match="obj_id 2 has no entry .*missing model"):
        BopDataset(flat, "train", class_map="tless")


def test_wrong_size_depth_names_the_file(flat):
    ds = BopDataset(flat, "train", depth_range=(400.0, 800.0), fit=False)
    bad = bd.image_path(flat / "train" / "000001", "depth", 1)
    bd.write_depth(bad, np.full((20, 20), 500.0), 0.1)
    with pytest.raises(InputError, match=r"000001/depth/000001.png: image is 20x20 but its mask 000001_000000.png is 40x30"):
        ds[1]


def test_not_bop_and_missing_info(tmp_path, flat):
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="empty: not a BOP dataset"):
        BopDataset(tmp_path / "empty")
    (flat / "train" / "000002" / "scene_gt_info.json").unlink()
    with pytest.raises(InputError, match=r"000002/scene_gt_info.json: missing, but min_visib"):
        BopDataset(flat, "train", min_visib=0.5, depth_range=(400, 800))


# --------------------------------------------------------------------------------------
# On a rendered dataset (EGL)


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    import trimesh

    from sarr_viz.datasets import RenderConfig, parse_objects, render_dataset
    from sarr_viz.render import RenderError, get_renderer

    try:
        get_renderer(8, 8).render_depth(trimesh.creation.box((1.0, 1.0, 1.0)), np.eye(3), [0, 0, 10])
    except RenderError as exc:  # pragma: no cover
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    out = tmp_path_factory.mktemp("rendered")
    cfg = RenderConfig(objects=parse_objects("II,IV,V"), n=10, size=48, occluders=2, gray=True, seed=4)
    render_dataset(out, cfg, progress=False)
    import dataclasses

    render_dataset(out, dataclasses.replace(cfg, n=4, split="val", seed=5), progress=False)
    return out


@pytest.mark.render
def test_rendered_dataset_filters(rendered):
    idx = bd.read_split(rendered, "train")
    assert (idx.visib_fract < 0.99).sum() >= 3  # the occluders hide something
    th = float(np.quantile(idx.visib_fract, 0.25))
    ds = BopDataset(rendered, "train", size=32, min_visib=th)
    assert len(ds) == int((idx.visib_fract >= th).sum()) and len(ds) < 30
    assert (ds.index.visib_fract >= th).all()
    assert [c.short_name for c in BopDataset(rendered, "train", size=32, classes=["IV"]).classes] == ["IV"]
    assert set(BopDataset(rendered, "train", size=32, objects=[1, 3]).object_class) == {1, 3}
    assert len(BopDataset(rendered, "train", size=32, max_samples=7, seed=1)) == 7
    gray = BopDataset(rendered, "train", size=32, modality="gray")
    img = gray[0]["image"]
    assert img.shape == (1, 32, 32) and torch.isfinite(img).all() and float(img.std()) > 0.1


@pytest.mark.render
def test_dataloader_workers_agree(rendered):
    ds = BopDataset(rendered, "train", size=32, representation="sarr")
    direct = torch.stack([ds[i]["image"] for i in range(8)])
    for workers in (0, 2):
        batch = next(iter(DataLoader(ds, batch_size=8, shuffle=False, num_workers=workers)))
        assert batch["image"].shape == (8, 1, 32, 32) and batch["target"].shape == (8, 6)
        assert torch.equal(batch["image"], direct)
        assert batch["kappa"].shape == (8, 3) and batch["obj_id"].dtype == torch.int64
        # The representation decodes the targets back to the canonic ground truth, per-sample kappa.
        back = get_representation("sarr").decode(batch["target"].double(), batch["kappa"])
        assert np.abs(back.numpy() - batch["R_canonic"].numpy()).max() < 1e-4


@pytest.mark.render
def test_trainer_seams(rendered):
    from sarr_viz.train.config import TrainConfig
    from sarr_viz.train.data import predict_dataset_from_checkpoint, train_data_from_config

    cfg = TrainConfig(dataset=str(rendered), input_size=32, min_visib=0.0, classes=(), scope="dataset")
    data = train_data_from_config(cfg)
    assert len(data.train) == 30 and len(data.val) == 12
    assert [c.short_name for c in data.classes] == ["II", "IV", "V"] and set(data.object_class) == {1, 2, 3}
    assert data.val.preprocessing is data.train.preprocessing and data.train.preprocessing.fitted
    # No 'val' split: a fraction of the training images is held out instead.
    held = train_data_from_config(TrainConfig(dataset=str(rendered), input_size=32, min_visib=0.0, val_split="", val_fraction=0.2))
    assert len(held.train) + len(held.val) == 30 and len(held.val) == 6
    keys_tr = {(int(s), int(i)) for s, i in zip(held.train.index.scene_id, held.train.index.im_id)}
    keys_va = {(int(s), int(i)) for s, i in zip(held.val.index.scene_id, held.val.index.im_id)}
    assert not keys_tr & keys_va
    with pytest.raises(InputError, match="no such BOP split"):
        train_data_from_config(TrainConfig(dataset=str(rendered), val_split="test"))
    # Prediction repeats the training preprocessing exactly from the checkpoint's record.
    ckpt = {"data_meta": json.loads(json.dumps(data.meta)), "config": cfg.to_dict(),
            "object_class": {str(k): {"name": v.name, "kappa": v.kappa_str} for k, v in data.object_class.items()}}
    pred = predict_dataset_from_checkpoint(ckpt, None, "val")
    assert len(pred) == len(data.val)
    for i in (0, 5, 11):
        assert torch.equal(pred[i]["image"], data.val[i]["image"])
    one = TrainConfig(dataset=str(rendered), input_size=32, scope="object", objects=(2,), min_visib=0.0)
    assert set(train_data_from_config(one).object_class) == {2}


def test_holdout_split_by_image():
    class Idx:
        scene_id = np.array([1, 1, 1, 2, 2, 2, 2, 3])
        im_id = np.array([0, 0, 1, 0, 1, 1, 2, 0])

    tr, va = holdout_split(Idx, 0.34, seed=0)
    assert sorted(np.concatenate([tr, va]).tolist()) == list(range(8))
    keys = Idx.scene_id * 100 + Idx.im_id
    assert not set(keys[tr]) & set(keys[va]) and len(set(keys[va])) == 2


def test_preprocessing_round_trip_and_errors():
    pp = Preprocessing(size=32, depth_range=(100.0, 900.0), center_depth={3: 500.0}, mean=0.2, std=0.5, fitted=True)
    again = Preprocessing.from_dict(json.loads(json.dumps(pp.to_dict())))
    assert again == pp
    with pytest.raises(InputError, match="unknown preprocessing keys"):
        Preprocessing.from_dict({"size": 32, "colour": 1})
    with pytest.raises(InputError, match="depth range"):
        Preprocessing(depth_range=(900.0, 100.0))
    with pytest.raises(InputError, match="modality"):
        Preprocessing(modality="rgbd")  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# Checkpoints on a BOP dataset: where predict finds the data, and what it warns about


def train_flat(dataset: str | Path, out: Path) -> Path:
    """A one-epoch tiny network on the flat dataset; returns its ``last.pt``."""
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import train

    cfg = load_config(overrides=dict(dataset=str(dataset), val_split="", val_fraction=0.0, min_visib=0.0, out=str(out),
                                     epochs=1, batch_size=2, width=4, depth=1, stages=2, input_size=16, progress=False,
                                     tensorboard=False, threads=1))
    train(cfg)
    return out / "last.pt"


def test_checkpoint_names_its_dataset_resolved(flat, tmp_path, monkeypatch):
    from sarr_viz.train.checkpoint import load_checkpoint
    from sarr_viz.train.predict import predict

    monkeypatch.chdir(flat.parent)
    ckpt_path = train_flat(flat.name, tmp_path / "run")  # a relative --dataset
    ck = load_checkpoint(ckpt_path)
    assert Path(ck["data_meta"]["dataset"]) == flat.resolve() and Path(ck["config"]["dataset"]) == flat.resolve()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # predict from another folder, without --dataset
    res = predict(ckpt_path, split="train", out="pred.csv", progress=False)
    assert len(res.table) == 3 and (elsewhere / "pred.csv").is_file()


def test_predict_warns_when_the_dataset_gives_its_objects_other_classes(flat, tmp_path, capsys):
    import shutil

    from sarr_viz.cli import main
    from sarr_viz.train.predict import predict

    ckpt_path = train_flat(flat, tmp_path / "run")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same dataset: no warning
        predict(ckpt_path, split="train", out=tmp_path / "same.csv", progress=False)
    other = tmp_path / "other"
    shutil.copytree(flat / "train", other / "train")
    (other / "classes.json").write_text(json.dumps({"1": "tless:IV", "2": "tless:II"}))  # ids mean other objects
    with pytest.warns(UserWarning, match=r"obj_id 1 is IV \(1,1,inf\) there, II \(1,1,2\) in the checkpoint"):
        predict(ckpt_path, dataset=other, split="train", out=tmp_path / "other.csv", progress=False)
    capsys.readouterr()
    rc = main(["predict", "-c", str(ckpt_path), "--dataset", str(other), "--split", "train", "--out", str(tmp_path / "o2.csv"),
               "--no-progress"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 0 and len(err) == 1 and err[0].startswith("sarr-viz predict: warning: ") and "obj_id 2 is II" in err[0]


def test_loader_workers_default_from_the_free_cores(flat):
    from sarr_viz.resources import CpuBudget
    from sarr_viz.train.config import TrainConfig
    from sarr_viz.train.data import cache_in_memory, train_data_from_config
    from sarr_viz.train.loop import loader_workers

    data = train_data_from_config(TrainConfig(dataset=str(flat), input_size=16, min_visib=0.0, val_split="", val_fraction=0.0))
    assert data.reads_files
    assert loader_workers(-1, data, CpuBudget(cores=16, load=0.0, free=16)) == 4
    assert loader_workers(-1, data, CpuBudget(cores=16, load=0.0, free=16, processes=4)) == 1
    assert loader_workers(-1, data, CpuBudget(cores=2, load=0.3, free=2)) == 0
    assert loader_workers(3, data, CpuBudget(cores=2, load=0.3, free=2)) == 3  # as asked
    assert loader_workers(-1, cache_in_memory(data), CpuBudget(cores=16, load=0.0, free=16)) == 0  # nothing to read


def test_a_held_out_image_may_show_an_object_the_training_images_do_not(flat, tmp_path):
    """Regression: validation met an object missing from the training classes (KeyError)."""
    from sarr_viz.train.config import load_config
    from sarr_viz.train.data import train_data_from_config
    from sarr_viz.train.loop import train

    index = bd.read_split(flat, "train")
    seed = next(s for s in range(100) if set(index.obj_id[holdout_split(index, 0.34, s)[1]].tolist()) == {2})
    cfg = load_config(overrides=dict(dataset=str(flat), val_split="", val_fraction=0.34, min_visib=0.0, seed=seed,
                                     out=str(tmp_path / "r"), epochs=1, batch_size=2, width=4, depth=1, stages=2,
                                     input_size=16, progress=False, tensorboard=False, threads=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # no 'val' split: held out
        data = train_data_from_config(cfg)
        assert set(np.unique(data.train.index.obj_id).tolist()) == {1} and sorted(data.object_class) == [1, 2]
        assert [c.name for c in data.classes] == ["tless:II", "tless:IV"]
        res = train(cfg, data)
    assert 0 <= res.history[0]["val_ar_c"] <= 100
