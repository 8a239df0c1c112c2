"""The trainer: model, config, checkpoints, the loop (logs, non-finite losses, bad input).

Most tests train on :class:`Synth`, a tiny in-memory dataset (a point cloud splatted
into a 16x16 depth-like image at poses of the grid T), so they run in seconds without
rendering.  ``tests/test_train_resume.py`` and ``tests/test_train_ddp.py`` reuse it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from torch.utils.data import Dataset  # noqa: E402

from sarr_viz.errors import InputError  # noqa: E402


class Synth(Dataset):
    """``n`` samples: a fixed point cloud at poses drawn from T, splatted into ``size``^2 images.

    Object ids 1 and 2 (classes II and IV by default).  ``nan_every``: every k-th sample's
    image is nan (for the non-finite tests).  ``delay``: seconds of sleep per sample (so a
    subprocess can be killed mid-epoch).
    """

    def __init__(self, n: int, size: int = 16, seed: int = 0, obj_ids=(1, 2), nan_every: int = 0, delay: float = 0.0):
        from sarr_viz.grids import tless_grid

        rng = np.random.default_rng(seed)
        g = tless_grid("T").matrices
        self.R = g[rng.integers(0, len(g), n)]
        self.obj = np.asarray(obj_ids)[rng.integers(0, len(obj_ids), n)]
        self.pts = np.random.default_rng(123).normal(size=(80, 3)) * [1.0, 0.6, 0.3]
        self.size, self.nan_every, self.delay = size, nan_every, delay

    def __len__(self) -> int:
        return len(self.R)

    def __getitem__(self, i: int) -> dict:
        if self.delay:
            import time

            time.sleep(self.delay)
        P = self.pts @ self.R[i].T
        s = self.size
        img = np.zeros((s, s), np.float32)
        u = np.clip(((P[:, 0] / 3 + 0.5) * s).astype(int), 0, s - 1)
        v = np.clip(((P[:, 1] / 3 + 0.5) * s).astype(int), 0, s - 1)
        np.maximum.at(img, (v, u), (P[:, 2] + 2).astype(np.float32))
        if self.nan_every and i % self.nan_every == 0:
            img[:] = np.nan
        return {
            "image": torch.from_numpy(img)[None],
            "R": torch.from_numpy(self.R[i]),
            "obj_id": int(self.obj[i]),
            "scene_id": 1,
            "im_id": int(i),
            "t": torch.tensor([0.0, 0.0, 700.0], dtype=torch.float64),
        }


def synth_data(n_train: int = 48, n_val: int = 16, classes=("II", "IV"), **kw):
    """Objects 1, 2, ... of these classes (class names, kappa or group specs such as ``group:T``)."""
    from sarr_viz.mapping import resolve_object_class
    from sarr_viz.train.data import TrainData

    cls = tuple(resolve_object_class(c) for c in classes)
    obj = {i + 1: c for i, c in enumerate(cls)}
    ids = tuple(obj)
    return TrainData(Synth(n_train, obj_ids=ids, **kw), Synth(n_val, seed=1, obj_ids=ids), cls, obj, source="<synth>")


def tiny_config(out: Path, **kw):
    from sarr_viz.train.config import load_config

    base = dict(out=str(out), epochs=2, batch_size=8, width=4, depth=1, stages=2, input_size=16,
                progress=False, tensorboard=False, threads=1)
    base.update(kw)
    return load_config(overrides=base)


# --------------------------------------------------------------------------------------
# Model


def test_model_any_input_size_and_heads():
    from sarr_viz.train.model import ModelSpec, build_model, count_parameters

    m = build_model(ModelSpec(width=4, depth=1, stages=3, out_dim=9, n_classes=5))
    for shape in ((2, 1, 16, 16), (3, 1, 24, 40), (1, 1, 64, 64)):
        rot, logits = m(torch.zeros(shape))
        assert rot.shape == (shape[0], 9) and logits.shape == (shape[0], 5)
    rot, logits = build_model(ModelSpec(width=4, depth=1, stages=2, out_dim=4))(torch.zeros(2, 1, 16, 16))
    assert rot.shape == (2, 4) and logits is None
    small = count_parameters(build_model(ModelSpec(width=4, depth=1)))
    big = count_parameters(build_model(ModelSpec(width=8, depth=2)))
    assert big > 4 * small
    with pytest.raises(ValueError, match=r"\(B, 1, H, W\)"):
        m(torch.zeros(2, 3, 16, 16))


def test_backbone_seam_and_unknown_backbone():
    from torch import nn

    from sarr_viz.train.model import BACKBONES, ModelSpec, build_model, register_backbone

    @register_backbone("tiny-test")
    def _tiny(in_channels, width, depth, stages):
        net = nn.Sequential(nn.Conv2d(in_channels, width, 3), nn.AdaptiveAvgPool2d(1), nn.Flatten())
        net.out_features = width
        return net

    try:
        rot, _ = build_model(ModelSpec(backbone="tiny-test", width=5, out_dim=6))(torch.zeros(2, 1, 12, 12))
        assert rot.shape == (2, 6)
    finally:
        BACKBONES.pop("tiny-test")
    with pytest.raises(InputError, match="unknown backbone 'nope'"):
        build_model(ModelSpec(backbone="nope"))


# --------------------------------------------------------------------------------------
# Config


def test_config_file_then_flags_and_paper_defaults(tmp_path):
    from sarr_viz.train.config import TrainConfig, load_config

    d = TrainConfig()
    assert (d.lr, d.lr_factor, d.lr_patience, d.lr_threshold, d.lr_cooldown, d.loss_reduction) == (6e-4, 0.5, 2, 0.15, 1, "sum")
    f = tmp_path / "run.toml"
    f.write_text('representation = "trig|C"\nbatch_size = 16\nclasses = ["II", "IV"]\namp = true\n')
    cfg = load_config(f, {"batch_size": "32", "objects": None})
    assert (cfg.representation, cfg.batch_size, cfg.classes, cfg.amp) == ("trig|C", 32, ("II", "IV"), True)
    assert cfg.rep.label == "trig|C"
    j = tmp_path / "run.json"
    j.write_text(json.dumps({"scope": "dataset*", "objects": [3, 4]}))
    cfg = load_config(j, {"classes": "I,II"})
    assert (cfg.scope, cfg.objects, cfg.classes) == ("dataset*", (3, 4), ("I", "II"))


@pytest.mark.parametrize(
    "content, overrides, match",
    [
        ("epochz = 3\n", {}, r"run\.toml: unknown config key 'epochz' \(did you mean 'epochs'\?\)"),
        ("batch_size = 'many'\n", {}, r"run\.toml: batch_size = 'many': expected an integer"),
        ("", {"scope": "galaxy"}, r"scope = 'galaxy': expected one of"),
        ("", {"representation": "spinor"}, r"unknown representation 'spinor'"),
        ("", {"scope": "symmetry"}, r"give exactly one class"),
        ("", {"scope": "object"}, r"give objects"),
        ("", {"lr": "-1"}, r"lr = -1.0: must be a positive number"),
        ("[model]\nwidth = 3\n", {}, r"is a section; the config is flat"),
    ],
)
def test_config_bad_input_is_one_line(tmp_path, content, overrides, match):
    from sarr_viz.train.config import load_config

    f = tmp_path / "run.toml"
    f.write_text(content)
    with pytest.raises(InputError, match=match) as exc:
        load_config(f, overrides)
    assert "\n" not in str(exc.value)


def test_cli_unknown_key_exits_2_before_training(tmp_path, capsys):
    from sarr_viz.cli import main

    f = tmp_path / "bad.json"
    f.write_text('{"dataset": "x", "lerning_rate": 0.1}')
    assert main(["train", "--config", str(f), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown config key 'lerning_rate'" in err[0]
    assert not (tmp_path / "run").exists()


# --------------------------------------------------------------------------------------
# Checkpoints


def test_checkpoint_atomic_and_mismatch_errors(tmp_path, monkeypatch):
    from sarr_viz.train import checkpoint as ck
    from sarr_viz.train.model import ModelSpec

    p = tmp_path / "last.pt"
    spec = ModelSpec(width=4, depth=1, out_dim=6).to_dict()
    ck.save_checkpoint(p, {"representation": "SARR", "model_spec": spec, "x": 1})
    assert ck.load_checkpoint(p)["x"] == 1

    # A save that fails half-way leaves the old checkpoint and no temporary file.
    def broken(obj, f, *a, **k):
        Path(f).write_bytes(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(ck.torch, "save", broken)
    with pytest.raises(OSError):
        ck.save_checkpoint(p, {"x": 2})
    monkeypatch.undo()
    assert ck.load_checkpoint(p)["x"] == 1
    assert [q.name for q in tmp_path.iterdir()] == ["last.pt"]

    ckpt = ck.load_checkpoint(p)
    ck.check_compatible(ckpt, "SARR", spec)
    with pytest.raises(InputError, match=r"trained with representation 'SARR', but the config asks for 'euler'"):
        ck.check_compatible(ckpt, "euler", spec)
    with pytest.raises(InputError, match=r"checkpoint model has width = 4, but the config gives width = 8"):
        ck.check_compatible(ckpt, "SARR", {**spec, "width": 8})
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match=r"junk\.pt: not a readable checkpoint"):
        ck.load_checkpoint(tmp_path / "junk.pt")


# --------------------------------------------------------------------------------------
# The loop


def test_train_logs_checkpoints_and_learns(tmp_path):
    from sarr_viz.train.checkpoint import load_checkpoint
    from sarr_viz.train.loop import METRIC_COLUMNS, train

    cfg = tiny_config(tmp_path / "run", epochs=4, width=8, lr=3e-3)
    res = train(cfg, synth_data(64, 32))
    out = tmp_path / "run"
    assert {p.name for p in out.iterdir()} >= {"last.pt", "best.pt", "metrics.csv", "metrics.jsonl", "config.json", "summary.json"}
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[0].split(",") == list(METRIC_COLUMNS) and len(rows) == 5
    recs = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["epoch"] for r in recs] == [1, 2, 3, 4] and recs[-1]["step"] == 4 * 8
    assert all(0 <= r["val_ar_c"] <= 100 and 0 <= r["val_ar_s"] <= 100 for r in recs)
    assert recs[-1]["train_loss"] < recs[0]["train_loss"]  # it learns something
    ck = load_checkpoint(out / "last.pt")
    assert ck["epoch"] == 4 and ck["step"] == 32 and ck["representation"] == "SARR"
    assert set(ck["rng"]) >= {"python", "numpy", "torch"}
    best = load_checkpoint(out / "best.pt")
    assert best["best_metric"] == pytest.approx(max(r["val_ar_c"] for r in recs))
    assert res.best_metric == best["best_metric"]


def test_scheduler_is_the_papers(tmp_path):
    from sarr_viz.train.checkpoint import load_checkpoint
    from sarr_viz.train.loop import train

    train(tiny_config(tmp_path / "r", epochs=1), synth_data(16, 8))
    sch = load_checkpoint(tmp_path / "r" / "last.pt")["scheduler"]
    assert (sch["factor"], sch["patience"], sch["threshold"], sch["cooldown"], sch["mode"], sch["threshold_mode"]) == (
        0.5, 2, 0.15, 1, "min", "rel")


def test_nonfinite_steps_are_skipped_and_counted(tmp_path):
    from sarr_viz.train.loop import train

    # Batches of 8 from 48 samples with every 7th image nan: most batches hold one.
    cfg = tiny_config(tmp_path / "r", epochs=1, batch_size=4, max_nonfinite=50)
    res = train(cfg, synth_data(48, 8, nan_every=7))
    rec = res.history[0]
    assert 1 <= rec["nonfinite_skipped"] < 12 and math.isfinite(rec["train_loss"])
    # The weights stayed finite: the bad steps were not applied.
    from sarr_viz.train.checkpoint import load_checkpoint

    sd = load_checkpoint(tmp_path / "r" / "last.pt")["model"]
    assert all(torch.isfinite(v).all() for v in sd.values() if v.is_floating_point())


def test_nonfinite_in_a_row_stops_with_clear_message(tmp_path):
    from sarr_viz.train.loop import TrainingError, train

    with pytest.raises(TrainingError, match=r"non-finite for 3 steps in a row .*max_nonfinite"):
        train(tiny_config(tmp_path / "r", max_nonfinite=3), synth_data(48, 8, nan_every=1))


def test_dataset_star_class_head_and_prediction_columns(tmp_path):
    from torch.utils.data import DataLoader

    from sarr_viz.io.bop import read_results, write_results
    from sarr_viz.representations import get_representation
    from sarr_viz.train.checkpoint import load_checkpoint, model_from_checkpoint
    from sarr_viz.train.loop import train
    from sarr_viz.train.predict import run_inference

    data = synth_data(48, 16)
    res = train(tiny_config(tmp_path / "r", scope="dataset*", epochs=1), data)
    assert res.history[0]["val_class_acc"] is not None
    model, rep, classes, object_class, cfg = model_from_checkpoint(load_checkpoint(tmp_path / "r" / "last.pt"))
    assert rep == get_representation("sarr") and model.spec.n_classes == 2 and cfg.scope == "dataset*"
    inf = run_inference(model, DataLoader(data.val, batch_size=5), rep, classes, object_class, torch.device("cpu"), use_class_head=True)
    assert len(inf) == 16 and inf.pred_class is not None
    # Each row is decoded with the kappa of its *predicted* class: re-decoding the network's
    # outputs with the class head's argmax gives the same rotations.
    from sarr_viz.mapping import canonicalize_where_valid

    assert np.isfinite(inf.R).all()
    with torch.no_grad():
        rot, logits = model(torch.stack([data.val[i]["image"] for i in range(len(data.val))]))
    pred = logits.argmax(-1).numpy()
    assert np.array_equal(pred, inf.pred_class)
    syms = [classes[int(k)] for k in pred]
    again = rep.decode(rot.double(), syms).numpy()
    if rep.symmetric:  # the default forms' predictions are canonicalised after decoding
        again = canonicalize_where_valid(again, syms)
    np.testing.assert_allclose(inf.R, again, atol=1e-6)
    path = tmp_path / "pred.csv"
    write_results(path, inf.prediction_table(), extra_columns=inf.extra_columns())
    table = read_results(path)
    assert set(table.extra) == {"pred_sym_cls", "gt_sym_cls", "sym_cls_predicted"}
    assert set(table.extra["gt_sym_cls"]) <= {"II", "IV"}
    assert table.extra["gt_sym_cls"] == [classes[i].short_name for i in inf.gt_class.tolist()]
    np.testing.assert_allclose(table.t, np.tile([0, 0, 700.0], (16, 1)))


def test_bad_input_before_training(tmp_path):
    from sarr_viz.train.loop import train

    # A dataset without the configured classes.
    with pytest.raises(InputError, match=r"no objects of class III in the dataset \(classes present: II, IV\)"):
        train(tiny_config(tmp_path / "a", classes="II,III"), synth_data(8, 4))
    assert not (tmp_path / "a").exists()
    # An existing run is not overwritten silently.
    train(tiny_config(tmp_path / "b", epochs=1), synth_data(8, 4))
    with pytest.raises(InputError, match=r"last\.pt exists: pass --resume"):
        train(tiny_config(tmp_path / "b", epochs=1), synth_data(8, 4))
    # Resuming with another representation or network size.
    with pytest.raises(InputError, match=r"trained with representation 'SARR', but the config asks for 'euler\|C'"):
        train(tiny_config(tmp_path / "b", epochs=2, representation="euler|C"), synth_data(8, 4), resume=True)
    with pytest.raises(InputError, match=r"checkpoint model has width = 4, but the config gives width = 6"):
        train(tiny_config(tmp_path / "b", epochs=2, width=6), synth_data(8, 4), resume=True)
    with pytest.raises(InputError, match=r"trained with batch_size = 8, but the config gives 4"):
        train(tiny_config(tmp_path / "b", epochs=2, batch_size=4), synth_data(8, 4), resume=True)
    # The figure that picks best.pt: a resume comparing AR_S with a best AR_C would keep a wrong best.pt.
    with pytest.raises(InputError, match=r"trained with best_metric = 'ar_c', but the config gives 'ar_s'"):
        train(tiny_config(tmp_path / "b", epochs=2, best_metric="ar_s"), synth_data(8, 4), resume=True)


def test_best_pt_by_ar_s_where_no_class_has_a_canonic_pose(tmp_path):
    """Only T and I (no kappa): validation AR_C is nan every epoch, so AR_S picks best.pt under
    the default best_metric, not the training loss."""
    from sarr_viz.train.checkpoint import load_checkpoint
    from sarr_viz.train.loop import train

    res = train(tiny_config(tmp_path / "g", epochs=3, representation="harmonic", lr=3e-3),
                synth_data(24, 12, classes=("group:T", "group:I")))
    recs = [json.loads(line) for line in (tmp_path / "g" / "metrics.jsonl").read_text().splitlines()]
    assert all(r["val_ar_c"] is None or math.isnan(r["val_ar_c"]) for r in recs)
    assert load_checkpoint(tmp_path / "g" / "best.pt")["best_metric"] == pytest.approx(max(r["val_ar_s"] for r in recs))
    assert res.best_metric == pytest.approx(max(r["val_ar_s"] for r in recs))


@pytest.mark.parametrize("name", ["euler", "matrix", "6d", "quaternion", "trig", "euler|C", "quaternion|C", "harmonic",
                                  "matrix|min", "6d|min"])
def test_every_representation_trains_one_step(tmp_path, name):
    from sarr_viz.train.loop import train

    res = train(tiny_config(tmp_path / "r", epochs=1, representation=name), synth_data(16, 8))
    assert math.isfinite(res.history[0]["train_loss"]) and 0 <= res.history[0]["val_ar_c"] <= 100


GROUP_MIX = ("II", "IV", "group:T", "O", "group:I", "Dinf", "group:SO3")


@pytest.mark.parametrize("name", ["harmonic", "6d|min", "matrix|min"])
def test_one_network_on_a_mix_of_groups(tmp_path, name):
    """Per-sample groups: a T-LESS class, T, O, I, Dinf and a sphere in one network; the
    checkpoint rebuilds the same representation (harmonic: the same output blocks) and every
    prediction is a rotation."""
    from torch.utils.data import DataLoader

    from sarr_viz import harmonic
    from sarr_viz.mapping import resolve_object_class
    from sarr_viz.train.checkpoint import class_from_record, class_to_record, load_checkpoint, model_from_checkpoint
    from sarr_viz.train.loop import train
    from sarr_viz.train.predict import run_inference, score_inference

    data = synth_data(56, 21, classes=GROUP_MIX)
    res = train(tiny_config(tmp_path / "r", epochs=2, representation=name, best_metric="ar_s"), data)
    assert all(math.isfinite(h["train_loss"]) and 0 <= h["val_ar_s"] <= 100 for h in res.history)
    ckpt = load_checkpoint(tmp_path / "r" / "best.pt")
    model, rep, classes, object_class, _ = model_from_checkpoint(ckpt)
    assert classes == data.classes and object_class == dict(data.object_class)
    if name == "harmonic":
        assert [b[0] for b in rep.blocks] == [c.name for c in data.classes]
        assert model.spec.out_dim == sum(harmonic.dim(resolve_object_class(c).group()) for c in GROUP_MIX)
    inf = run_inference(model, DataLoader(data.val, batch_size=8), rep, classes, object_class, torch.device("cpu"))
    assert len(inf) == 21 and np.allclose(inf.R @ np.swapaxes(inf.R, 1, 2), np.eye(3), atol=1e-6)
    scores = score_inference(inf, object_class)
    assert 0 <= scores["ar_s"] <= 100 and 0 <= scores["ar_c"] <= 100  # AR_C over the objects with a kappa
    # Class records round-trip, groups without a kappa included.
    for c in data.classes:
        assert class_from_record(class_to_record(c)) == c


def test_a_harmonic_checkpoint_records_its_c1_columns(tmp_path, monkeypatch):
    """A harmonic network on class I (C1) records how many C1 columns it was trained with; under
    the other setting the checkpoint is refused in one line naming the setting, also one written
    before the setting was recorded (told by its model's output size), and loads with it."""
    from sarr_viz import harmonic
    from sarr_viz.train.checkpoint import load_checkpoint, model_from_checkpoint
    from sarr_viz.train.loop import train

    monkeypatch.setattr(harmonic, "C1_COLUMNS", 2)
    train(tiny_config(tmp_path / "r", epochs=1, representation="harmonic"), synth_data(16, 8, classes=("I", "II")))
    ckpt = load_checkpoint(tmp_path / "r" / "last.pt")
    assert ckpt["representation_settings"] == {"harmonic_c1_columns": 2}
    model, rep, *_ = model_from_checkpoint(ckpt)
    assert model.spec.out_dim == rep.size == 6 + harmonic.dim("C2")
    monkeypatch.setattr(harmonic, "C1_COLUMNS", 3)
    old = {k: v for k, v in ckpt.items() if k != "representation_settings"}  # as written before issue 23
    for c in (ckpt, old):
        with pytest.raises(InputError, match=r"last\.pt: trained with harmonic_c1_columns = 2, today 3; set sarr_viz\.harmonic\.C1_COLUMNS = 2"):
            model_from_checkpoint({**c, "path": str(tmp_path / "r" / "last.pt")})
    monkeypatch.setattr(harmonic, "C1_COLUMNS", 2)
    assert model_from_checkpoint(old)[1].size == 6 + harmonic.dim("C2")


@pytest.mark.parametrize("name", ["6d|min", "sarr"])
def test_class_heads_give_each_class_its_own_outputs(tmp_path, name):
    """class_heads: one rotation block per class; a sample's loss and decoding read its class's block."""
    from torch.utils.data import DataLoader

    from sarr_viz.representations import get_representation
    from sarr_viz.train.checkpoint import load_checkpoint, model_from_checkpoint
    from sarr_viz.train.loop import train
    from sarr_viz.train.losses import class_outputs
    from sarr_viz.train.predict import run_inference

    data = synth_data(24, 8, classes=("II", "IV", "O"))
    res = train(tiny_config(tmp_path / "r", epochs=1, representation=name, class_heads=True), data)
    assert math.isfinite(res.history[0]["train_loss"])
    model, rep, classes, object_class, cfg = model_from_checkpoint(load_checkpoint(tmp_path / "r" / "last.pt"))
    assert cfg.class_heads and model.spec.out_dim == 3 * get_representation(name).size
    inf = run_inference(model, DataLoader(data.val, batch_size=4), rep, classes, object_class, torch.device("cpu"), class_heads=True)
    # The same rotations as decoding each sample's block by hand.
    batch = next(iter(DataLoader(data.val, batch_size=8)))
    with torch.no_grad():
        rot, _ = model.eval()(batch["image"])
    idx = np.array([classes.index(object_class[int(o)]) for o in batch["obj_id"]])
    own = class_outputs(rot.double(), idx, 3, True)
    assert torch.equal(own[1], rot.double()[1].reshape(3, -1)[idx[1]])
    R = rep.decode(own, [classes[i] for i in idx] if rep.needs_symmetry else None).numpy()
    if name == "sarr":
        np.testing.assert_allclose(inf.R, R, atol=1e-6)


@pytest.mark.parametrize("name", ["sarr", "trig|C"])
def test_kappa_representations_refuse_groups_without_one_before_training(tmp_path, name):
    from sarr_viz.train.loop import train

    with pytest.raises(InputError, match=r"needs a per-axis kappa, but group:T \(T\), group:I \(I\) \(obj_id 3, 5\) have none"):
        train(tiny_config(tmp_path / "r", representation=name), synth_data(8, 4, classes=GROUP_MIX))
    assert not (tmp_path / "r").exists()
    # O (4,4,4) and Dinf (2,2,inf) have a kappa: they train (O's fold is SPEC §3's known failure).
    res = train(tiny_config(tmp_path / "ok", representation=name, epochs=1), synth_data(8, 4, classes=("II", "O", "Dinf")))
    assert math.isfinite(res.history[0]["train_loss"])


# --------------------------------------------------------------------------------------
# CPU threads, help, reports


def test_cpu_budget_is_the_free_cores():
    from sarr_viz.resources import cpu_budget

    assert cpu_budget(cores=2, load=0.3).free == 2
    assert cpu_budget(cores=2, load=1.7).free == 1  # another job holds most of a core
    assert cpu_budget(cores=2, load=7.0).free == 1  # never below one
    assert cpu_budget(cores=16, load=2.2).free == 14
    assert cpu_budget(processes=2, cores=16, load=0.0).per_process == 8  # torchrun's local ranks share them
    assert cpu_budget(cores=4, load=float("nan")).free == 4
    b = cpu_budget()
    assert 1 <= b.free <= b.cores


@pytest.mark.parametrize("load, expect", [(1.7, "1 CPU thread (auto: 2 cores available, load 1.7, 1 free)"),
                                          (0.2, "2 CPU threads (auto: 2 cores available, load 0.2, 2 free)")])
def test_default_threads_follow_the_free_cores_and_are_logged(tmp_path, monkeypatch, capsys, load, expect):
    from sarr_viz import resources
    from sarr_viz.train.loop import train

    monkeypatch.setattr(resources, "available_cores", lambda: 2)
    monkeypatch.setattr(resources, "machine_load", lambda: load)
    before = torch.get_num_threads()
    try:
        train(tiny_config(tmp_path / "r", epochs=1, threads=0), synth_data(8, 4))
        assert torch.get_num_threads() == int(expect[0])
    finally:
        torch.set_num_threads(before)
    err = capsys.readouterr().err
    assert expect in err and "0 data-loader workers (auto)" in err
    train(tiny_config(tmp_path / "s", epochs=1, threads=1, workers=0), synth_data(8, 4))
    err = capsys.readouterr().err
    assert "1 CPU thread (as asked)" in err and "0 data-loader workers\n" in err
    torch.set_num_threads(before)


def test_train_help_gives_each_default_once():
    import argparse

    from sarr_viz.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["train"]
    helps = {a.dest: a.help for a in sub._actions if a.help}
    assert all(h.count("default") <= 1 for h in helps.values()), [h for h in helps.values() if h.count("default") > 1]
    assert helps["classes"].endswith("(default: all in the dataset)")
    assert helps["epochs"].endswith("(default: 40)") and "(default: '')" not in " ".join(helps.values())
    sub.format_help()  # no stray % for argparse


def test_dataset_star_harmonic_decodes_with_the_predicted_classs_block(tmp_path):
    """dataset* with harmonic (one output block per class): the class head's prediction picks
    the block and the group it is decoded with (and the kappa it is canonicalized with), also
    where the prediction is wrong."""
    from torch.utils.data import DataLoader

    from sarr_viz import harmonic
    from sarr_viz.mapping import canonicalize_where_valid
    from sarr_viz.train.checkpoint import load_checkpoint, model_from_checkpoint
    from sarr_viz.train.loop import train
    from sarr_viz.train.predict import run_inference

    data = synth_data(24, 9, classes=("I", "II", "T"))
    res = train(tiny_config(tmp_path / "r", scope="dataset*", representation="harmonic", epochs=1), data)
    assert res.history[0]["val_class_acc"] is not None and math.isfinite(res.history[0]["train_loss"])
    model, rep, classes, object_class, cfg = model_from_checkpoint(load_checkpoint(tmp_path / "r" / "last.pt"))
    dims = [harmonic.dim(c.group()) for c in classes]
    assert cfg.scope == "dataset*" and model.spec.n_classes == 3 and model.spec.out_dim == sum(dims) and len(set(dims)) == 3
    model.eval()
    batch = next(iter(DataLoader(data.val, batch_size=9)))
    truth = np.array([classes.index(object_class[int(o)]) for o in batch["obj_id"]])
    wrong = (truth + 1) % 3  # a class head that always names the class after the true one

    class Forced(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return model(x)[0], 9.0 * torch.nn.functional.one_hot(torch.as_tensor(wrong), 3).float()

    inf = run_inference(Forced(), [batch], rep, classes, object_class, torch.device("cpu"), use_class_head=True)
    assert inf.pred_class is not None and inf.pred_class.tolist() == wrong.tolist()
    assert inf.gt_class.tolist() == truth.tolist()
    with torch.no_grad():
        rot = model(batch["image"])[0].double().numpy()
    starts = np.cumsum([0, *dims])
    for i, k in enumerate(wrong):
        R = harmonic.decode(rot[i, starts[k] : starts[k + 1]], classes[k].group())
        np.testing.assert_allclose(inf.R[i], canonicalize_where_valid(R[None], [classes[k]])[0], atol=1e-9)
