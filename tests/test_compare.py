"""``sarr-viz compare`` and ``predict`` end to end on a tiny rendered glyph dataset:
render -> train -> predict -> the CSV ``sarr-viz eval`` scores -> compare.json / compare.md."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from sarr_viz.errors import InputError  # noqa: E402

pytestmark = pytest.mark.render

TRAIN = dict(input_size=16, width=4, depth=1, stages=2, epochs=1, batch_size=8, threads=1, tensorboard=False)


def _tiny_preset():
    from sarr_viz.train.compare import ComparePreset

    return ComparePreset(classes=("II", "IV"), n_train=12, n_val=4, n_test=6, render_size=32, inplane_deg=10.0, train=dict(TRAIN))


def _run_compare(tmp_path_factory, name: str, **kw):
    """``(out, CompareResult)`` of a tiny compare in a fresh folder (skips without EGL)."""
    from sarr_viz.render import RenderError
    from sarr_viz.train.compare import compare

    out = tmp_path_factory.mktemp(name)
    try:
        res = compare(out, device="cpu", progress=False, **kw)
    except RenderError as exc:  # pragma: no cover - machines without EGL
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    return out, res


@pytest.fixture(scope="module")
def compared(tmp_path_factory):
    return _run_compare(tmp_path_factory, "cmp", preset=_tiny_preset(), seeds=2, representations=["sarr", "trig|C"])


def test_compare_json_shape_and_table(compared):
    out, res = compared
    doc = json.loads((out / "compare.json").read_text())
    assert set(doc) == {"rows", "config"}
    rows = doc["rows"]
    # The paper's order: default forms, canonic forms, SARR last.
    assert [(r["representation"], r["form"]) for r in rows] == [("trig", "canonic"), ("sarr", "canonic")]
    for r in rows:
        assert {"representation", "form", "ar_c", "ar_s", "seeds"} <= set(r)
        assert [s["seed"] for s in r["seeds"]] == [0, 1]
        assert 0 <= r["ar_c"] <= 100 and 0 <= r["ar_s"] <= 100 and r["ar_c_std"] >= 0
        assert r["ar_c"] == pytest.approx(sum(s["ar_c"] for s in r["seeds"]) / 2)
        assert set(r["per_class"]) == {"II", "IV"}
    assert doc["config"]["classes"] == ["II", "IV"] and doc["config"]["train"]["epochs"] == 1
    assert doc["config"]["n_test_instances"] == 2 * 6
    md = (out / "compare.md").read_text()
    assert md == res.markdown
    lines = md.splitlines()
    assert lines[0].startswith("| Representation | AR_C | AR_S |")
    assert lines[2].startswith("| trig\\|C | ") and "±" in lines[2]  # escaped pipe, mean ± std
    assert lines[3].startswith("| **SARR** | ")
    assert all(line.count(" | ") == lines[0].count(" | ") for line in lines[2:4])


def test_predictions_are_scored_by_sarr_viz_eval(compared, tmp_path):
    from sarr_viz.cli import main
    from sarr_viz.io.bop import read_results

    out, res = compared
    pred = out / "runs" / "trig_C" / "seed1" / "pred_test.csv"
    table = read_results(pred)
    assert len(table) == 12 and set(table.obj_id.tolist()) == {1, 2}
    gt = read_results(out / "gt_test.csv")
    assert (table.t == gt.t).all()  # the ground-truth translation
    js = tmp_path / "eval.json"
    rc = main(["eval", "--gt", str(out / "gt_test.csv"), "--pred", str(pred), "--classes", str(out / "data" / "classes.json"),
               "--task", "siso", "--json", str(js)])
    assert rc == 0
    siso = json.loads(js.read_text())["siso"]
    row = next(r for r in res.rows if r["label"] == "trig|C")
    assert siso["ar_c"] == pytest.approx(row["seeds"][1]["ar_c"])
    assert siso["ar_s"] == pytest.approx(row["seeds"][1]["ar_s"])


def test_compare_resumes_without_retraining(compared):
    from sarr_viz.train.compare import compare

    out, res = compared
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("runs/*/seed*/best.pt")}
    again = compare(out, preset=_tiny_preset(), seeds=2, representations=["sarr", "trig|C"], device="cpu", progress=False)
    assert [r["ar_c"] for r in again.rows] == [r["ar_c"] for r in res.rows]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # Other settings in the same folder are refused rather than mixed in.
    with pytest.raises(InputError, match=r"result\.json: made with other settings"):
        compare(out, preset=_tiny_preset(), seeds=1, representations=["sarr"], train_overrides={"epochs": 2}, progress=False)


def test_a_harmonic_run_records_its_c1_columns(monkeypatch):
    """harmonic's runs carry its C1 setting in their signature (the other rows' do not change),
    so a run made with two C1 columns is not reused as today's three."""
    from sarr_viz import harmonic
    from sarr_viz.representations import get_representation
    from sarr_viz.train.compare import _run_signature

    monkeypatch.setattr(harmonic, "C1_COLUMNS", 2)
    two = _run_signature("base", get_representation("harmonic"))
    monkeypatch.setattr(harmonic, "C1_COLUMNS", 3)
    three = _run_signature("base", get_representation("harmonic"))
    assert two != three and "harmonic_c1_columns" in three
    assert _run_signature("base", get_representation("sarr")) == "base"


def test_predict_cli_dataset_star_columns(compared, tmp_path):
    from sarr_viz.cli import main
    from sarr_viz.io.bop import read_results
    from sarr_viz.train.config import load_config
    from sarr_viz.train.loop import train

    out, _ = compared
    cfg = load_config(overrides={**TRAIN, "dataset": str(out / "data"), "scope": "dataset*", "out": str(tmp_path / "star"),
                                 "progress": False})
    train(cfg)
    pred = tmp_path / "p.csv"
    assert main(["predict", "-c", str(tmp_path / "star" / "last.pt"), "--split", "test", "--out", str(pred), "--no-progress"]) == 0
    t = read_results(pred)
    assert len(t) == 12 and set(t.extra) == {"pred_sym_cls", "gt_sym_cls", "sym_cls_predicted"}
    assert set(t.extra["pred_sym_cls"]) <= {"II", "IV"} and t.extra["gt_sym_cls"] == ["II"] * 6 + ["IV"] * 6
    assert all(0 < s <= 1 for s in t.score.tolist())  # the predicted class's probability


def test_jobs_train_in_processes_with_the_same_numbers(compared, tmp_path_factory):
    """``jobs=2``: each representation in its own process, every run's figures as trained one at a time."""
    _, res = compared
    out, par = _run_compare(tmp_path_factory, "cmp_jobs", preset=_tiny_preset(), seeds=1, representations=["sarr", "trig|C"],
                            jobs=2)
    assert sorted(p.parent.parent.name for p in out.glob("runs/*/seed0/result.json")) == ["SARR", "trig_C"]
    for a, b in zip(res.rows, par.rows, strict=True):
        assert a["label"] == b["label"]
        assert b["seeds"][0]["ar_c"] == a["seeds"][0]["ar_c"] and b["seeds"][0]["ar_s"] == a["seeds"][0]["ar_s"]
    assert json.loads((out / "compare.json").read_text())["rows"] == par.rows  # written once, by the parent


def test_bad_input_is_refused_before_rendering(tmp_path, capsys):
    from sarr_viz.cli import main
    from sarr_viz.train.compare import compare

    with pytest.raises(InputError, match="unknown representation 'spin'"):
        compare(tmp_path / "a", preset=_tiny_preset(), representations=["sarr", "spin"])
    with pytest.raises(InputError, match="unknown config key 'epoch'"):
        compare(tmp_path / "b", preset=_tiny_preset(), train_overrides={"epoch": 3})
    assert not (tmp_path / "a" / "data").exists() and not (tmp_path / "b" / "data").exists()
    assert main(["compare", "--out", str(tmp_path / "c"), "--seeds", "0"]) == 2
    assert "seeds must be >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["cpu", "groups-cpu", "groups-gpu"])
def test_presets_compare_every_representation_with_one_block_per_class(name, tmp_path):
    """cpu and the group presets: all 14 representations, each with one output block per class
    (as harmonic has); ``--train class_heads=false`` is the paper's shared output, a run of its own."""
    from sarr_viz.representations import every_representation
    from sarr_viz.train.compare import PRESETS, _base_config, _representations, _signature

    preset = PRESETS[name]
    labels = [r.label for r in _representations(None, preset)]
    assert labels == [r.label for r in every_representation()] and len(labels) == 14
    assert {"harmonic", "matrix|min", "6d|min", "SARR"} <= set(labels)
    heads = _base_config(tmp_path, preset, None, "dataset", "cpu", False)
    shared = _base_config(tmp_path, preset, {"class_heads": "false"}, "dataset", "cpu", False)
    assert heads.class_heads and not shared.class_heads
    sig = [_signature({"preset": name, "train": c.to_dict()}) for c in (heads, shared)]
    assert sig[0] != sig[1]  # a shared-output run is never reused as a class-head one


def test_paper_preset_keeps_the_papers_eleven_with_one_shared_output(tmp_path):
    from sarr_viz.train.compare import PRESETS, _base_config, _representations

    labels = [r.label for r in _representations(None, PRESETS["paper"])]
    assert len(labels) == 11 and not {"harmonic", "matrix|min", "6d|min"} & set(labels)
    assert not _base_config(tmp_path, PRESETS["paper"], None, "dataset", "cpu", False).class_heads


def test_train_cli_on_a_dataset_without_the_classes(compared, capsys):
    from sarr_viz.cli import main

    out, _ = compared
    rc = main(["train", "--dataset", str(out / "data"), "--classes", "II,III", "--out", str(out / "nope"), "--no-progress"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no objects of class III" in err[0] and "classes present: II" in err[0]
    assert not (out / "nope").exists()


def test_train_cli_resume_takes_the_checkpoints_config(compared, tmp_path):
    from sarr_viz.cli import main

    out, _ = compared
    run = tmp_path / "run"
    flags = ["--dataset", str(out / "data"), "--input-size", "16", "--width", "4", "--depth", "1", "--stages", "2",
             "--epochs", "1", "--batch-size", "8", "--threads", "1", "--no-progress", "--out", str(run)]
    assert main(["train", *flags]) == 0
    assert main(["train", "--out", str(run), "--resume", "--epochs", "2", "--no-progress"]) == 0
    lines = (run / "metrics.csv").read_text().splitlines()
    assert [line.split(",")[0] for line in lines[1:]] == ["1", "2"]
    assert main(["train", "--out", str(run), "--resume", "--epochs", "3", "--batch-size", "4"]) == 2


# --------------------------------------------------------------------------------------
# Any group (SPEC §9): the groups presets' machinery end to end, tiny


def _tiny_groups_preset():
    from sarr_viz.train.compare import ComparePreset

    return ComparePreset(classes=("II",), groups=("T", "O", "Cinf"), n_train=12, n_val=4, n_test=6, render_size=32,
                         train={**TRAIN, "best_metric": "ar_s", "class_heads": True},
                         representations=("trig", "sarr", "6d|min", "harmonic"))


@pytest.fixture(scope="module")
def compared_groups(tmp_path_factory):
    return _run_compare(tmp_path_factory, "cmpg", preset=_tiny_groups_preset(), seeds=1)


def test_groups_compare_rows_per_representation_and_group(compared_groups):
    out, res = compared_groups
    doc = json.loads((out / "compare.json").read_text())
    rows = doc["rows"]
    keys = {"representation", "form", "group", "ar_s", "median_dg", "acc5", "acc15", "ar_c", "seeds"}
    assert all(keys <= set(r) for r in rows)
    got = [(r["label"], r["group"]) for r in rows]
    groups = ["tless", "T", "O", "Cinf"]
    # SARR needs a kappa: it runs on tless, O (4,4,4) and Cinf (1,1,inf), not on T.
    assert got == [("trig", g) for g in groups] + [("SARR", g) for g in ("tless", "O", "Cinf")] + \
        [("6d|min", g) for g in groups] + [("harmonic", g) for g in groups]
    for r in rows:
        assert 0 <= r["ar_s"] <= 100 and 0 <= r["acc5"] <= r["acc15"] <= 100 and 0 <= r["median_dg"] <= 180
        assert len(r["seeds"][0]["curve"]) == 91 and r["seeds"][0]["curve"] == sorted(r["seeds"][0]["curve"])
        # AR_C needs a canonic ground truth: none for T (no kappa) nor O (its 4,4,4 fold is not valid).
        assert (r["ar_c"] is None) == (r["group"] in ("T", "O"))
    sarr_run = json.loads((out / "runs" / "SARR" / "seed0" / "result.json").read_text())
    assert sarr_run["objects"] == [1, 3, 4]  # the objects with a kappa
    # As the group presets: one output block per class for every representation.
    for slug, size in (("SARR", 6), ("6d_min", 6), ("trig", 6)):
        ckpt = torch.load(out / "runs" / slug / "seed0" / "best.pt", map_location="cpu", weights_only=False)
        assert ckpt["config"]["class_heads"] is True
        n_classes = 3 if slug == "SARR" else 4
        assert ckpt["model_spec"]["out_dim"] == n_classes * size
    md = (out / "compare.md").read_text()
    assert md == res.markdown and "| Representation | tless | T | O | Cinf |" in md
    assert "| **SARR** | " in md and "| – |" in md.split("Median d_G")[0]  # no SARR cell for T
    assert (out / "compare_recall.png").stat().st_size > 10_000


def test_groups_compare_scores_agree_with_eval(compared_groups, tmp_path):
    """The harmonic row's figures for T are those `sarr-viz eval` gives on the run's CSV."""
    from sarr_viz.cli import main
    from sarr_viz.io.bop import read_results, write_results

    out, res = compared_groups
    pred = read_results(out / "runs" / "harmonic" / "seed0" / "pred_test.csv")
    gt = read_results(out / "gt_test.csv")
    write_results(tmp_path / "p.csv", pred.subset(np.flatnonzero(pred.obj_id == 2)))
    write_results(tmp_path / "g.csv", gt.subset(np.flatnonzero(gt.obj_id == 2)))
    js = tmp_path / "e.json"
    assert main(["eval", "--gt", str(tmp_path / "g.csv"), "--pred", str(tmp_path / "p.csv"), "--classes",
                 str(out / "data" / "classes.json"), "--task", "siso", "--json", str(js)]) == 0
    siso = json.loads(js.read_text())["siso"]
    row = next(r for r in res.rows if r["label"] == "harmonic" and r["group"] == "T")
    assert siso["ar_s"] == pytest.approx(row["ar_s"]) and siso["median_dg"] == pytest.approx(row["median_dg"])
    assert siso["acc15"] == pytest.approx(row["acc15"]) and siso["ar_c"] is None


def test_a_resumed_compare_scores_the_kept_predictions_again(compared_groups, tmp_path):
    """Resuming scores each finished run from its pred_test.csv (a metric fix applies without
    training): perfect predictions written there give AR_S 100 and nothing is trained again."""
    from sarr_viz.io.bop import read_results, write_results
    from sarr_viz.train.compare import compare

    shared, res = compared_groups
    out = tmp_path / "cmpg"  # a copy: the module's other tests read the fixture's folder as compare left it
    shutil.copytree(shared, out)
    run = out / "runs" / "trig" / "seed0"
    stamp = (run / "best.pt").stat().st_mtime_ns
    gt = read_results(out / "gt_test.csv")
    write_results(run / "pred_test.csv", gt)  # the ground truth itself as the prediction
    again = compare(out, preset=_tiny_groups_preset(), seeds=1, device="cpu", progress=False)
    trig = {r["group"]: r for r in again.rows if r["label"] == "trig"}
    assert all(r["ar_s"] == pytest.approx(100.0) and r["median_dg"] == pytest.approx(0.0, abs=1e-6) for r in trig.values())
    before = {(r["label"], r["group"]): r["ar_s"] for r in res.rows if r["label"] != "trig"}
    assert {(r["label"], r["group"]): r["ar_s"] for r in again.rows if r["label"] != "trig"} == before
    assert (run / "best.pt").stat().st_mtime_ns == stamp
