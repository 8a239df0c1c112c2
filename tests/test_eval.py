"""sarr_viz.evaluate and ``sarr-viz eval``: hand-made cases with known answers, bad input, the
published T-LESS figures."""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz.cli import main
from sarr_viz.errors import InputError
from sarr_viz.evaluate import evaluate, load_visibility
from sarr_viz.io.bop import PoseTable, read_results
from sarr_viz.metrics import average_recall
from sarr_viz.sarr import canonicalize

from .conftest import random_rotations


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def table(keys, R, path: str = "", t=None, score=None) -> PoseTable:
    keys = np.asarray(keys, dtype=np.int64).reshape(-1, 3)
    return PoseTable(
        scene_id=keys[:, 0], im_id=keys[:, 1], obj_id=keys[:, 2], R=np.asarray(R, float), t=t, score=score, path=path
    )


CLASSES = {18: "tless:I", 5: "tless:II", 1: "tless:IV"}


@pytest.fixture
def case():
    """Image (1,1) holds two instances of object 18 (A, B) and one of object 5; image (1,2)
    one of object 18 with no prediction.  Predictions list B's estimate first."""
    A, B, C, D = np.eye(3), rot("x", 90.0), rot("y", 30.0), rot("z", 45.0)
    gt = table([[1, 1, 18], [1, 1, 18], [1, 1, 5], [1, 2, 18]], [A, B, C, D], "gt.csv")
    pred = table(
        [[1, 1, 18], [1, 1, 18], [1, 1, 5]],
        [B @ rot("z", 1.0), A @ rot("y", 3.0), C @ rot("z", 180.0) @ rot("x", 12.0)],
        "pred.csv",
    )
    return gt, pred


def test_vivo_matches_swapped_instances_and_scores_missing_180(case):
    gt, pred = case
    res = evaluate(gt, pred, CLASSES, task="vivo")
    v = res["vivo"]
    assert v.pred_index.tolist() == [1, 0, 2, -1]
    # obj 5: flipped about z (its 2-fold axis) then 12 deg about x: e ~ 180, d_G = 12.
    np.testing.assert_allclose(v.error_deg[[0, 1, 3]], [3.0, 1.0, 180.0], atol=1e-9)
    assert v.error_deg[2] > 160
    np.testing.assert_allclose(v.visual_error_deg, [3.0, 1.0, 12.0, 180.0], atol=1e-9)
    # recalls on e: thresholds 2 5 10 15 25 40 -> [1, 2, 2, 2, 2, 2] of 4
    np.testing.assert_allclose(v.recalls("c"), np.array([1, 2, 2, 2, 2, 2]) / 4)
    assert v.ar_c == pytest.approx(100 * 11 / 24)
    np.testing.assert_allclose(v.recalls("s"), np.array([1, 2, 2, 3, 3, 3]) / 4)
    assert v.ar_s == pytest.approx(100 * 14 / 24)
    assert any("no prediction" in w and "gt.csv:5" in w for w in res.warnings)


def test_siso_takes_first_instance_and_first_prediction(case):
    gt, pred = case
    s = evaluate(gt, pred, CLASSES, task="siso")["siso"]
    # groups: (1,1,5), (1,1,18), (1,2,18); SiSo instance of (1,1,18) is A (first), scored against
    # the first prediction listed (B's estimate): ~90 deg off.
    assert sorted(s.gt_index.tolist()) == [0, 2, 3]
    e = dict(zip(s.gt_index.tolist(), s.error_deg.tolist()))
    assert e[0] == pytest.approx(np.degrees(Rotation.from_matrix(rot("x", 90.0) @ rot("z", 1.0)).magnitude()))
    assert e[3] == 180.0
    assert s.n_missing == 1


def test_siso_most_visible_uses_visibility(case):
    gt, pred = case
    res = evaluate(gt, pred, CLASSES, task="siso", siso="most-visible", gt_info=np.array([0.3, 0.9, 0.5, 0.5]))
    s = res["siso"]
    assert 1 in s.gt_index.tolist() and 0 not in s.gt_index.tolist()
    e = dict(zip(s.gt_index.tolist(), s.error_deg.tolist()))
    assert e[1] == pytest.approx(1.0)


def test_most_visible_from_scene_gt_info_files(tmp_path, case):
    gt, pred = case
    gt = gt.replace(t=np.array([[0, 0, 500.0], [10, 0, 600.0], [0, 5, 700.0], [1, 1, 800.0]]))
    scene = tmp_path / "000001"
    scene.mkdir()
    # scene_gt order differs from the CSV: B's entry comes first; matched by obj_id and translation.
    scene_gt = {
        "1": [
            {"obj_id": 18, "cam_R_m2c": np.eye(3).ravel().tolist(), "cam_t_m2c": [10, 0, 600.0]},
            {"obj_id": 5, "cam_R_m2c": np.eye(3).ravel().tolist(), "cam_t_m2c": [0, 5, 700.0]},
            {"obj_id": 18, "cam_R_m2c": np.eye(3).ravel().tolist(), "cam_t_m2c": [0, 0, 500.0]},
        ],
        "2": [{"obj_id": 18, "cam_R_m2c": np.eye(3).ravel().tolist(), "cam_t_m2c": [1, 1, 800.0]}],
    }
    info = {"1": [{"visib_fract": 0.8}, {"visib_fract": 0.4}, {"visib_fract": 0.2}], "2": [{"visib_fract": 1.0}]}
    (scene / "scene_gt.json").write_text(json.dumps(scene_gt))
    (scene / "scene_gt_info.json").write_text(json.dumps(info))
    np.testing.assert_allclose(load_visibility(gt, tmp_path), [0.2, 0.8, 0.4, 1.0])
    s = evaluate(gt, pred, CLASSES, task="siso", siso="most-visible", gt_info=scene / "scene_gt_info.json")["siso"]
    assert 1 in s.gt_index.tolist()
    # Without scene_gt.json, the entries align by position and the counts must agree.
    (scene / "scene_gt.json").unlink()
    np.testing.assert_allclose(load_visibility(gt, tmp_path), [0.8, 0.4, 0.2, 1.0])
    with pytest.raises(InputError, match="has 1 instances but the ground truth 2 rows"):
        load_visibility(gt.subset([0, 1, 2, 3, 3]), tmp_path)


def test_most_visible_without_info_needs_a_visibility_score(case):
    gt, pred = case
    with pytest.raises(InputError, match="needs --gt-info"):
        evaluate(gt, pred, CLASSES, siso="most-visible")
    gt = gt.replace(score=np.array([0.1, 0.7, 1.0, 1.0]))
    s = evaluate(gt, pred, CLASSES, task="siso", siso="most-visible")["siso"]
    assert 1 in s.gt_index.tolist()


def test_nan_and_unknown_key_predictions_warn_or_fail_under_strict(case):
    gt, pred = case
    R = pred.R.copy()
    R[1] = np.nan
    extra = table([[7, 7, 18]], [np.eye(3)], "pred.csv")
    bad = table(np.concatenate([pred.keys(), extra.keys()]), np.concatenate([R, extra.R]), "pred.csv")
    res = evaluate(gt, bad, CLASSES, task="vivo")
    v = res["vivo"]
    # A's best finite prediction is gone: B takes its own, A is left with the nan row (180).
    assert v.error_deg[1] == pytest.approx(1.0)
    assert v.error_deg[0] == 180.0
    assert any("nan rotations" in w and "pred.csv:3" in w for w in res.warnings)
    assert any("no ground truth" in w and "pred.csv:5" in w for w in res.warnings)
    with pytest.raises(InputError, match=r"pred.csv:3.*--strict"):
        evaluate(gt, bad, CLASSES, strict=True)


def test_symmetric_flip_fails_ar_c_passes_ar_s_and_canonicalize_pred_fixes_it():
    R = random_rotations(50, seed=11)
    keys = [[1, i, 5] for i in range(50)]
    gt_c = canonicalize(R, "tless:II")
    gt = table(keys, gt_c)
    flipped = table(keys, gt_c @ rot("z", 180.0))
    res = evaluate(gt, flipped, CLASSES)
    for name in ("siso", "vivo"):
        assert res[name].ar_c == 0.0
        assert res[name].ar_s == pytest.approx(100.0)
    fixed = evaluate(gt, flipped, CLASSES, canonicalize_pred=True)
    assert fixed["siso"].ar_c == pytest.approx(100.0) and fixed["vivo"].ar_c == pytest.approx(100.0)


def test_ar_s_does_not_depend_on_canonicalization():
    # d_G is invariant under the symmetry group, so mapping either side to its canonic pose
    # must leave every visual error unchanged (AR_C changes).
    rng = np.random.default_rng(14)
    objs = rng.choice([18, 5, 1, 19], size=400)
    keys = np.stack([np.ones(400), np.arange(400) // 2, objs], 1)
    gt = table(keys, random_rotations(400, seed=15))
    noise = Rotation.from_rotvec(rng.normal(0, 0.1, (400, 3))).as_matrix()
    pred = table(keys, gt.R @ noise)
    cmap = {18: "tless:I", 5: "tless:II", 1: "tless:IV", 19: "tless:V"}
    base = evaluate(gt, pred, cmap)
    both = evaluate(gt, pred, cmap, canonicalize_gt=True, canonicalize_pred=True)
    for name in ("siso", "vivo"):
        np.testing.assert_allclose(both[name].visual_error_deg, base[name].visual_error_deg, atol=1e-6)
    assert both["vivo"].ar_c != base["vivo"].ar_c


def test_canonicalize_gt_and_targets():
    R = random_rotations(6, seed=12)
    keys = [[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 2, 5], [1, 3, 5], [1, 3, 5]]
    raw = table(keys, R)
    canon = np.stack([canonicalize(R[i], CLASSES[k[2]]) for i, k in enumerate(keys)])
    pred = table(keys, canon)
    targets = [(1, 1, 1, 2), (1, 3, 5, 1)]
    res = evaluate(raw, pred, CLASSES, canonicalize_gt=True, targets=targets)
    assert len(res["vivo"]) == 3 and res["vivo"].gt_index.tolist() == [0, 1, 2]
    assert res.gt.keys().tolist() == [[1, 1, 1], [1, 1, 1], [1, 3, 5]]
    assert res["vivo"].ar_c == pytest.approx(100.0)
    assert res["siso"].ar_c == pytest.approx(100.0)
    # Scored on the raw rotations instead, the z-symmetric objects mostly miss.
    assert evaluate(raw, pred, CLASSES, targets=targets)["vivo"].ar_c < 100.0
    with pytest.raises(InputError, match="need symmetry classes"):
        evaluate(raw, pred, None, canonicalize_gt=True)


def test_breakdown_ranking_and_json_shape(case, tmp_path):
    gt, pred = case
    res = evaluate(gt, pred, CLASSES)
    d = res.to_dict()
    assert list(d) == ["siso", "vivo"]
    for task in d.values():
        for key in ("ar_c", "mean_error_deg", "recalls", "per_object", "per_class", "ar_s"):
            assert key in task
        assert list(task["recalls"]) == ["2", "5", "10", "15", "25", "40"]
    v = res["vivo"]
    assert d["vivo"]["ar_c"] == v.ar_c
    assert d["vivo"]["mean_error_deg"] == pytest.approx(v.error_deg.mean())
    assert set(d["vivo"]["per_object"]) == {"5", "18"}
    assert d["vivo"]["per_object"]["18"]["n"] == 3
    assert d["vivo"]["per_object"]["18"]["ar_c"] == pytest.approx(average_recall(v.error_deg[v.obj_id == 18]))
    assert d["vivo"]["per_class"]["tless:II"]["kappa"] == "1,1,2"
    assert d["vivo"]["per_class"]["tless:I"]["objects"] == [18]
    order = v.ranking()
    assert np.all(np.diff(v.error_deg[order]) <= 0)
    assert "AR_C" in res.format_table() and "obj 18" in res.format_table()
    out = tmp_path / "r.json"
    res.write_json(out)
    assert json.loads(out.read_text())["vivo"]["ar_c"] == pytest.approx(v.ar_c)


def test_without_class_map_only_ar_c():
    R = random_rotations(3, seed=13)
    res = evaluate(table([[1, 1, 1], [1, 2, 1], [1, 3, 1]], R), table([[1, 1, 1], [1, 2, 1]], R[:2]), None)
    assert res["siso"].ar_s is None and res["siso"].per_class() == {}
    assert res["siso"].ar_c == pytest.approx(100 * 2 / 3)


# ---------------------------------------------------------------- CLI and bad input


def write_csv(path: Path, text: str) -> Path:
    path.write_bytes(text.replace("\n", "\r\n").encode())
    return path


HEADER = "scene_id,im_id,obj_id,score,R,t,time\n"
I9 = "1 0 0 0 1 0 0 0 1"


def test_cli_prints_table_and_writes_json(tmp_path, capsys):
    gt = write_csv(tmp_path / "gt.csv", HEADER + f"1,1,5,1,{I9},0 0 500,-1\n1,2,5,1,{I9},,-1\n")
    Rf = " ".join(f"{v:.9f}" for v in rot("z", 180.0).ravel())
    pred = write_csv(tmp_path / "pred.csv", HEADER.rstrip("\n") + ',pred_sym_cls\n' + f'1,1,5,0.5,{Rf},,1.0,"II"\n')
    out = tmp_path / "res.json"
    rc = main(["eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless", "--json", str(out)])
    cap = capsys.readouterr()
    assert rc == 0
    assert "SiSo: 2 instances" in cap.out and "ViVo: 2 instances" in cap.out
    assert "no prediction" in cap.err
    data = json.loads(out.read_text())
    assert data["siso"]["ar_c"] == 0.0 and data["siso"]["ar_s"] == pytest.approx(50.0)
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless", "--strict"]) == 2
    assert "gt.csv:3" in capsys.readouterr().err


@pytest.mark.parametrize(
    "text, where",
    [
        ("a,b,c\n1,2,3\n", ":1: not a BOP results CSV"),
        ("scene_id,im_id,obj_id,score,t,time\n1,1,5,1,0 0 0,1\n", "missing column(s) R"),
        (HEADER + f"1,1,5,1,{I9},0 0 1,-1\n1,1,5,1,{I9}\n", ":3: row has 5 fields"),
    ],
)
def test_cli_bad_csv_one_line_error_exit_2(tmp_path, capsys, text, where):
    good = write_csv(tmp_path / "gt.csv", HEADER + f"1,1,5,1,{I9},0 0 500,-1\n")
    bad = write_csv(tmp_path / "bad.csv", text)
    assert main(["eval", "--gt", str(good), "--pred", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.csv" in err and where in err and "Traceback" not in err and len(err.splitlines()) == 1


def test_cli_unknown_object_names_file_and_line(tmp_path, capsys):
    gt = write_csv(tmp_path / "gt.csv", HEADER + f"1,1,5,1,{I9},0 0 500,-1\n")
    pred = write_csv(tmp_path / "pred.csv", HEADER + f"1,1,5,1,{I9},,-1\n1,1,99,1,{I9},,-1\n")
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless"]) == 2
    err = capsys.readouterr().err
    assert "pred.csv:3" in err and "unknown obj_id 99" in err


# ---------------------------------------------------------------- the published case


def test_published_vidal_figures(reference_dir):
    pred = read_results(reference_dir / "predictions" / "vidal-sensors18_tless-test.csv")
    canonic = evaluate(reference_dir / "tless_gt_bop19_canonic-test.csv", pred, "tless")
    assert len(canonic["vivo"]) == 6423 and len(canonic["siso"]) == 4904
    assert round(canonic["siso"].ar_c, 1) == 22.6
    assert round(canonic["vivo"].ar_c, 1) == 19.5
    assert canonic.warnings == []
    ours = evaluate(
        reference_dir / "gt_tless-test.csv",
        pred,
        "tless",
        canonicalize_gt=True,
        targets=reference_dir / "test_targets_bop19.json",
    )
    assert round(ours["siso"].ar_c, 1) == 22.6
    assert round(ours["vivo"].ar_c, 1) == 19.5
    # Our canonic ground truth agrees with the authors' row by row, so every SiSo error does too.
    assert np.abs(ours["siso"].error_deg - canonic["siso"].error_deg).max() < 0.01
    # ViVo: upright instances of a z-continuous object share one canonic pose, so the matching
    # may pair them either way; the errors agree as a set.
    assert np.abs(np.sort(ours["vivo"].error_deg) - np.sort(canonic["vivo"].error_deg)).max() < 0.01
    # Scoring the raw (ambiguous) ground truth instead gives different figures: the choice matters.
    raw = evaluate(reference_dir / "gt_tless-test.csv", pred, "tless", targets=reference_dir / "test_targets_bop19.json")
    assert round(raw["siso"].ar_c, 1) != 22.6


# ---------------------------------------------------------------- predictions that are not rotations, lenient input


def _rows(R_list, obj=5):
    return "".join(f"1,{i + 1},{obj},1,{' '.join(repr(float(v)) for v in R.ravel())},0 0 500,-1\n" for i, R in enumerate(R_list))


@pytest.mark.parametrize(
    "bad, why",
    [(lambda R: 2 * R, "off SO(3) by 3"), (lambda R: R @ np.diag([1.0, 1.0, -1.0]), "det -1 < 0"), (lambda R: 0.5 * R, "off SO(3)")],
)
def test_non_rotation_predictions_fail_strict_and_score_180_lenient(tmp_path, capsys, bad, why):
    R = random_rotations(3, seed=31)
    gt = write_csv(tmp_path / "gt.csv", HEADER + _rows(R))
    pred = write_csv(tmp_path / "pred.csv", HEADER + _rows([R[0], bad(R[1]), R[2]]))
    # Before: 2R scored d_G 0 (AR_S 100) with e = 75 deg, silently.
    with pytest.raises(InputError, match=rf"pred.csv:3: R is not a rotation matrix: {re.escape(why)}.*--lenient") as exc:
        evaluate(gt, pred, "tless")
    assert "--repair" not in str(exc.value)
    res = evaluate(gt, pred, "tless", lenient=True)
    for name in ("siso", "vivo"):
        np.testing.assert_allclose(res[name].error_deg, [0, 180, 0], atol=1e-6)
        np.testing.assert_allclose(res[name].visual_error_deg, [0, 180, 0], atol=1e-6)
    w = [m for m in res.warnings if "not rotation matrices" in m]
    assert len(w) == 1 and "1 predictions" in w[0] and "pred.csv:3" in w[0] and "scored 180 deg" in w[0]
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pred.csv:3" in err[0]
    assert main(["eval", "--gt", str(gt), "--pred", str(pred), "--dataset", "tless", "--lenient"]) == 0
    assert "not rotation matrices" in capsys.readouterr().err


def test_canonicalize_pred_with_a_bad_rotation_suggests_an_option_eval_has(tmp_path):
    R = random_rotations(2, seed=32)
    gt = write_csv(tmp_path / "gt.csv", HEADER + _rows(R))
    pred = write_csv(tmp_path / "pred.csv", HEADER + _rows([R[0], 3 * R[1]]))
    with pytest.raises(InputError) as exc:
        evaluate(gt, pred, "tless", canonicalize_pred=True)
    assert "--repair" not in str(exc.value) and "--lenient" in str(exc.value)


def test_lenient_eval_ignores_unused_fields_and_scores_malformed_r_180(tmp_path):
    R = random_rotations(3, seed=33)
    gt = write_csv(tmp_path / "gt.csv", HEADER + _rows(R))
    rows = _rows(R).splitlines()
    rows[0] = rows[0].replace("0 0 500", "7")             # t with one number: eval does not use t
    rows[2] = rows[2].replace(rows[2].split(",")[4], "1")  # R with one number: missing
    pred = write_csv(tmp_path / "pred.csv", "\n".join(rows) + "\n")  # and no header row
    with pytest.raises(InputError, match="not a BOP results CSV"):
        evaluate(gt, pred, "tless")
    res = evaluate(gt, pred, "tless", lenient=True)
    np.testing.assert_allclose(res["vivo"].error_deg, [0, 0, 180], atol=1e-6)
    summary = [w for w in res.warnings if "read leniently" in w]
    assert len(summary) == 1
    assert "no header row" in summary[0] and "malformed t ignored (line 1)" in summary[0] and "(line 3)" in summary[0]
    # A table read leniently by the caller (the explorer does this) carries its report along.
    with pytest.warns(UserWarning):
        table = read_results(pred, lenient=True)
    assert any("read leniently" in w for w in evaluate(gt, table, "tless").warnings)
    with pytest.raises(InputError, match="contradict"):
        evaluate(gt, pred, "tless", strict=True, lenient=True)


def test_eval_checks_the_json_output_before_scoring(tmp_path, capsys):
    gt = write_csv(tmp_path / "gt.csv", HEADER + f"1,1,5,1,{I9},0 0 500,-1\n")
    (tmp_path / "out").mkdir()
    assert main(["eval", "--gt", str(gt), "--pred", str(gt), "--json", str(tmp_path / "out")]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and "it is a folder" in cap.err and len(cap.err.strip().splitlines()) == 1
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    assert main(["eval", "--gt", str(gt), "--pred", str(gt), "--json", str(null)]) == 0
    assert stat.S_ISCHR(os.stat(null).st_mode)


# --------------------------------------------------------------------------------------
# Any group (SPEC §9): class maps with group specs, AR_S / median d_G / accuracy for every group


def _group_case():
    """Objects 1 (O), 2 (T in a tilted frame), 3 (tless:II), 4 (the icosahedral group), ten
    instances each.  Predictions: a symmetric copy of the pose turned by a known angle about x."""
    from sarr_viz.mapping import resolve_object_class

    specs = {"1": "O", "2": "T@0.1,0.2,0.3", "3": "tless:II", "4": "group:I"}
    R = random_rotations(40, seed=30)
    obj = np.repeat([1, 2, 3, 4], 10)
    off = np.tile([0.5, 1.0, 3.0, 4.0, 7.0, 12.0, 14.0, 20.0, 26.0, 30.0], 4)  # degrees, below half of any turn of I
    els = {o: resolve_object_class(specs[str(o)]).group().elements for o in (1, 2, 3, 4)}
    g = np.stack([els[o][k % len(els[o])] for k, o in enumerate(obj)])
    pred_R = R @ g @ np.stack([rot("x", a) for a in off])
    keys = np.stack([np.ones(40), np.arange(40), obj], 1)
    return specs, table(keys, R, "gt.csv"), table(keys, pred_R, "pred.csv"), off


def test_group_class_map_gives_ar_s_median_and_accuracy_for_every_group():
    specs, gt, pred, off = _group_case()
    res = evaluate(gt, pred, specs, task="siso")
    s = res["siso"]
    # d_G is the known offset for every group (the copy R g is the same pose).
    np.testing.assert_allclose(s.visual_error_deg, off, atol=1e-6)
    assert s.ar_s == pytest.approx(average_recall(off)) and s.median_dg == pytest.approx(np.median(off))
    assert s.accuracy(5.0) == pytest.approx(40.0) and s.accuracy(15.0) == pytest.approx(70.0)
    pc = s.per_class()
    assert set(pc) == {"group:O", "group:T@0.1,0.2,0.3", "tless:II", "group:I"}
    # AR_C only where a canonic pose exists: tless:II (1,1,2). T and I have no kappa, and O's
    # 4,4,4 fold is not valid on SO(3) (its canonic pose need not look like the pose): nan -> null.
    assert pc["group:O"]["kappa"] == "4,4,4" and pc["group:T@0.1,0.2,0.3"]["kappa"] == "none"
    assert np.isnan(pc["group:O"]["ar_c"])
    assert pc["group:T@0.1,0.2,0.3"]["group"] == "T" and pc["group:I"]["group"] == "I"
    assert np.isnan(pc["group:T@0.1,0.2,0.3"]["ar_c"]) and np.isnan(pc["group:I"]["ar_c"])
    assert not np.isnan(pc["tless:II"]["ar_c"])
    assert s.ar_c == pytest.approx(average_recall(s.error_deg[s.obj_id == 3]))
    for d in pc.values():
        assert d["acc15"] == pytest.approx(70.0) and d["median_dg"] == pytest.approx(np.median(off[:10]))
    text = res.format_table(per_object=False)
    assert "group:T@0.1,0.2,0.3 (T)" in text and "median d_G" in text and "AR_C over the 10 instances" in text


def test_cli_classes_file_with_group_specs(tmp_path, capsys):
    from sarr_viz.io.bop import write_results

    specs, gt, pred, off = _group_case()
    write_results(tmp_path / "gt.csv", gt)
    write_results(tmp_path / "pred.csv", pred)
    (tmp_path / "classes.json").write_text(json.dumps(specs))
    out = tmp_path / "res.json"
    rc = main(["eval", "--gt", str(tmp_path / "gt.csv"), "--pred", str(tmp_path / "pred.csv"), "--classes",
               str(tmp_path / "classes.json"), "--task", "siso", "--json", str(out), "--canonicalize-gt"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    # O's fold is not valid: its ground truth is canonicalized for AR_C only (a warning says so); d_G is not affected.
    assert "group:O (kappa 4,4,4)" in cap.err and "mapped anyway" in cap.err
    siso = json.loads(out.read_text())["siso"]
    assert siso["ar_s"] == pytest.approx(average_recall(off), abs=1e-6) and siso["acc5"] == pytest.approx(40.0)
    assert siso["median_dg"] == pytest.approx(np.median(off), abs=1e-6)
    assert siso["per_class"]["group:I"]["ar_c"] is None  # JSON null
    # A bad spec names the file, the object and the value.
    (tmp_path / "bad.json").write_text(json.dumps({"1": "O", "2": "Q7"}))
    assert main(["eval", "--gt", str(tmp_path / "gt.csv"), "--pred", str(tmp_path / "pred.csv"), "--classes",
                 str(tmp_path / "bad.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.json: object 2" in err[0] and "Q7" in err[0]


def test_ar_c_leaves_out_a_kappa_whose_fold_is_not_valid():
    """Predictions equal to the truth up to each object's symmetry score AR_S 100 and, where a
    canonic pose exists, AR_C 100; the cube's 4,4,4 fold (not valid on SO(3)) gives no AR_C
    instead of a meaningless one that would pull the overall figure down."""
    from sarr_viz.mapping import ClassMap, canonicalize_where_valid, resolve_object_class

    n = 120
    R = random_rotations(n, seed=5)
    obj = np.repeat([1, 2], n // 2)
    cls = {1: resolve_object_class("O"), 2: resolve_object_class("tless:IV")}
    g = cls[1].group().elements[np.random.default_rng(0).integers(24, size=n)]
    P = np.where((obj == 1)[:, None, None], R @ g, R)
    classes = [cls[o] for o in obj]

    def tab(M):
        return PoseTable(scene_id=np.ones(n, int), im_id=np.arange(n), obj_id=obj, R=M, score=np.ones(n), t=np.zeros((n, 3)))

    s = evaluate(tab(canonicalize_where_valid(R, classes)), tab(canonicalize_where_valid(P, classes)),
                 ClassMap(cls, None, "test"), task="siso")["siso"]
    assert s.ar_s == pytest.approx(100.0) and s.ar_c == pytest.approx(100.0)
    pc = s.per_class()
    assert np.isnan(pc["group:O"]["ar_c"]) and pc["tless:IV"]["ar_c"] == pytest.approx(100.0)
