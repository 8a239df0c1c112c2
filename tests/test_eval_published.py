"""``sarr-viz eval --as-published`` (the authors' released semantics), ``--project``, AR_G and
the principled default explaining itself."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz.amgpd import amgpd_auc, load_grouped_primitives
from sarr_viz.cli import main
from sarr_viz.errors import InputError
from sarr_viz.evaluate import evaluate

from .conftest import REFERENCE, random_rotations
from .test_amgpd import _loop_distance

HEADER = "scene_id,im_id,obj_id,score,R,t,time\n"
GP = REFERENCE / "ES6D_tless_gp.json"


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def _r(R: np.ndarray) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(R).ravel())


def _csv(path, rows, header=HEADER):
    path.write_text(header + "".join(f"{s},{i},{o},1,{R if isinstance(R, str) else _r(R)},0 0 500,-1\n" for s, i, o, R in rows))
    return path


# ---------------------------------------------------------------- the published figures, from the authors' files


@pytest.mark.parametrize(
    "name, ar_c, ar_g",
    [("vidal-sensors18", (22.6, 19.5), (74.0, 71.5)), ("rotmat-canon-object", (38.8, 36.3), (64.1, 63.7))],
)
def test_as_published_reproduces_the_papers_ar_c_and_ar_g(reference_dir, name, ar_c, ar_g):
    res = evaluate(reference_dir / "tless_gt_bop19_canonic-test.csv", reference_dir / "predictions" / f"{name}_tless-test.csv",
                   "tless", as_published=True, grouped_primitives=reference_dir / "ES6D_tless_gp.json")
    for task, c, g in zip(("siso", "vivo"), ar_c, ar_g):
        assert abs(res[task].ar_c - c) < 0.05, (task, res[task].ar_c)
        assert abs(res[task].ar_g - g) < 0.05, (task, res[task].ar_g)  # type: ignore[operator]
    published = [w for w in res.warnings if w.startswith("--as-published")]
    assert len(published) <= 1
    if name.startswith("rotmat"):
        assert "6388 predictions that are not rotation matrices scored as given by the trace formula" in published[0]
        assert "AR_S on their SVD projection" in published[0]


def test_vidal_class_mean_and_json(reference_dir, tmp_path, capsys):
    out = tmp_path / "out.json"
    argv = ["eval", "--gt", str(reference_dir / "tless_gt_bop19_canonic-test.csv"), "--pred",
            str(reference_dir / "predictions" / "vidal-sensors18_tless-test.csv"), "--dataset", "tless",
            "--grouped-primitives", str(reference_dir / "ES6D_tless_gp.json"), "--json", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert re.search(r"AR_G  73\.99 \(A\(M\)GPD\(-S\) AUC over 4904 instances\)   class mean  74\.40", printed)
    d = json.loads(out.read_text())
    assert abs(d["siso"]["ar_g_class_mean"] - 74.4) < 0.05  # the "mean over classes is 74.4"
    assert d["vivo"]["n_ar_g"] == 6423 and abs(d["vivo"]["ar_g"] - 71.5) < 0.05
    assert set(d["siso"]["per_object"]["1"]) >= {"ar_g", "ar_g_2cm"} and "ar_g" in d["siso"]["per_class"]["tless:II"]
    assert 0 < d["siso"]["ar_g_2cm"] < d["siso"]["ar_g"]


def test_default_and_lenient_refuse_the_rotmat_file_naming_as_published(reference_dir, capsys):
    base = ["eval", "--gt", str(reference_dir / "tless_gt_bop19_canonic-test.csv"), "--pred",
            str(reference_dir / "predictions" / "rotmat-canon-object_tless-test.csv"), "--dataset", "tless"]
    for extra in ([], ["--lenient"]):
        assert main(base + extra) == 2
        cap = capsys.readouterr()
        err = cap.err.strip().splitlines()
        assert cap.out == "" and len(err) == 1 and "--as-published" in err[0], err
    assert "6388 of 6421 predictions are not rotation matrices" in err[0] and "--project" in err[0]
    # --project scores the SVD projection (counted), so AR_C rises above the as-published figure.
    res = evaluate(base[2], base[4], "tless", project=True)
    assert res["siso"].ar_c > 38.8 + 0.3
    assert any("6388 predictions are not rotation matrices" in w and "SVD projection (--project)" in w for w in res.warnings)


# ---------------------------------------------------------------- synthetic: the SiSo rules, the trace formula


def test_unsorted_file_the_two_siso_rules(tmp_path):
    """Key (1,1,5): a bad estimate, then another key's row, then a good one (two runs); key (1,2,5):
    a bad then a good estimate in one run."""
    R = random_rotations(3, seed=40)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 5, R[1]), (1, 3, 5, R[2])])
    pred = _csv(tmp_path / "pred.csv", [
        (1, 1, 5, R[0] @ rot("x", 90)), (1, 3, 5, R[2]), (1, 1, 5, R[0] @ rot("x", 1)),
        (1, 2, 5, R[1] @ rot("x", 60)), (1, 2, 5, R[1] @ rot("x", 2)),
    ])
    default = evaluate(gt, pred, task="siso")
    np.testing.assert_allclose(default["siso"].error_deg, [90, 60, 0], atol=1e-6)
    w = [m for m in default.warnings if "non-contiguous" in m]
    assert len(w) == 1 and w[0].startswith("1 (scene_id, im_id, obj_id) keys") and "pred.csv:4" in w[0]
    assert "the first row of each key in file order" in w[0]
    pub = evaluate(gt, pred, task="siso", as_published=True)
    np.testing.assert_allclose(pub["siso"].error_deg, [1, 60, 0], atol=1e-5)  # first of each run, then the best
    (note,) = [m for m in pub.warnings if m.startswith("--as-published")]
    assert "authors' rule" in note and "on 1 keys" in note and "pred.csv:4" in note
    # ViVo is the same under both (every candidate takes part in the assignment).
    np.testing.assert_allclose(evaluate(gt, pred, task="vivo", as_published=True)["vivo"].error_deg, [1, 2, 0], atol=1e-5)


def test_runs_compare_image_and_object_and_skip_nan_and_foreign_rows(tmp_path):
    """The authors compare (im_id, obj_id) with the previous kept row: a nan row or a row without ground
    truth does not end a run; a scene change with the same ids does not either (in their ground-truth
    reader too: scene 2's instance is no SiSo instance of theirs)."""
    R = random_rotations(2, seed=41)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (2, 1, 5, R[1])])
    pred = _csv(tmp_path / "pred.csv", [
        (1, 1, 5, R[0] @ rot("y", 30)), (1, 1, 5, "nan " * 8 + "nan"), (9, 9, 9, R[0]), (1, 1, 5, R[0]),
        (2, 1, 5, R[1]),  # same (im_id, obj_id) as the kept row above: skipped by their rule
    ])
    pub = evaluate(gt, pred, task="siso", as_published=True)
    np.testing.assert_allclose(pub["siso"].error_deg, [30], atol=1e-5)
    assert pub["siso"].pred_index.tolist() == [0]
    np.testing.assert_allclose(evaluate(gt, pred, task="siso", lenient=True)["siso"].error_deg, [30, 0], atol=1e-5)


def test_trace_formula_on_non_rotations_and_d_g_on_the_projection(tmp_path):
    R = random_rotations(2, seed=42)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 5, R[1])])
    M = 1.3 * R[0] @ rot("z", 20)  # not a rotation: tr(M R^T) = 1.3 (1 + 2 cos 20)
    pred = _csv(tmp_path / "pred.csv", [(1, 1, 5, M), (1, 2, 5, "1"), (1, 2, 5, "nan")])  # one number: the identity
    with pytest.raises(InputError, match=r"pred.csv:3: R has 1 numbers, expected 9.*--as-published"):
        evaluate(gt, pred, "tless")
    with pytest.raises(InputError, match=r"one.csv:2: R is not a rotation matrix.*--as-published"):
        evaluate(gt, _csv(tmp_path / "one.csv", [(1, 1, 5, M)]), "tless")
    res = evaluate(gt, pred, "tless", as_published=True)
    c = np.clip((1.3 * (1 + 2 * np.cos(np.radians(20))) - 1) / 2, -1, 1)
    e_identity = np.degrees(np.arccos(np.clip((np.trace(R[1].T) - 1) / 2, -1, 1)))
    np.testing.assert_allclose(res["vivo"].error_deg, [np.degrees(np.arccos(c)), e_identity], atol=1e-6)
    # obj 5 is tless:II (1,1,2): d_G of the projection (a 20 deg turn about z) is at most 20 deg.
    assert res["vivo"].visual_error_deg[0] <= 20.0 + 1e-6
    (note,) = [m for m in res.warnings if m.startswith("--as-published")]
    assert "1 predictions that are not rotation matrices scored as given" in note
    assert "1 one-number R read as the identity (line 3)" in note


def test_unused_fields_are_a_counted_warning_and_headerless_names_as_published(tmp_path):
    R = random_rotations(2, seed=43)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 5, R[1])])
    text = HEADER + f"1,1,5,high,{_r(R[0])},0 0,-1\n1,2,5,1,{_r(R[1])},0 0 500,soon\n"
    pred = tmp_path / "pred.csv"
    pred.write_text(text)
    res = evaluate(gt, pred)  # the default: t, score and time are not used by eval
    np.testing.assert_allclose(res["vivo"].error_deg, [0, 0], atol=1e-6)
    (w,) = [m for m in res.warnings if "pred.csv: read:" in m]
    for part in ("1 malformed t ignored (line 2)", "1 malformed score ignored (line 2)", "1 malformed time ignored (line 3)"):
        assert part in w, w
    headerless = tmp_path / "nohead.csv"
    headerless.write_text(text.split("\n", 1)[1])
    with pytest.raises(InputError, match=r"no header row\? --lenient reads it.*--as-published"):
        evaluate(gt, headerless)
    res = evaluate(gt, headerless, as_published=True)
    assert res["vivo"].ar_c == 100.0
    (note,) = [m for m in res.warnings if m.startswith("--as-published")]
    assert "no header row: read in BOP column order" in note


def test_lenient_refuses_a_file_mostly_of_non_rotations(tmp_path):
    R = random_rotations(3, seed=44)
    gt = _csv(tmp_path / "gt.csv", [(1, i + 1, 5, R[i]) for i in range(3)])
    pred = _csv(tmp_path / "pred.csv", [(1, 1, 5, R[0]), (1, 2, 5, 2 * R[1]), (1, 3, 5, 2 * R[2])])
    with pytest.raises(InputError, match=r"pred.csv: 2 of 3 predictions are not rotation matrices.*--as-published.*--project"):
        evaluate(gt, pred, lenient=True)
    res = evaluate(gt, pred, project=True)
    np.testing.assert_allclose(res["vivo"].error_deg, 0.0, atol=1e-6)
    with pytest.raises(InputError, match="contradict"):
        evaluate(gt, pred, as_published=True, project=True)


def test_ar_g_of_eval_matches_a_per_instance_loop(tmp_path):
    """A small ViVo file (two instances of one object in an image, one missing prediction): eval's AR_G
    is the AUC of the loop's distances of the pairs matched on e."""
    if not GP.is_file():
        pytest.skip(f"ES6D grouped primitives not at {GP}")
    prims = load_grouped_primitives(GP)
    raw = [[np.asarray(g, float) for g in entry["groups"]] for entry in json.loads(GP.read_text())]
    R = random_rotations(6, seed=45)
    gt_rows = [(1, 1, 5, R[0]), (1, 1, 5, R[1]), (1, 1, 27, R[2]), (1, 2, 1, R[3]), (1, 2, 18, R[4]), (1, 3, 5, R[5])]
    off = [rot("z", 3), rot("x", 8), rot("y", 25), rot("z", 90), rot("x", 2)]
    pred_rows = [(1, 1, 5, R[1] @ off[0]), (1, 1, 5, R[0] @ off[1]), (1, 1, 27, R[2] @ off[2]),
                 (1, 2, 1, R[3] @ off[3]), (1, 2, 18, R[4] @ off[4])]
    gt = _csv(tmp_path / "gt.csv", gt_rows)
    pred = _csv(tmp_path / "pred.csv", pred_rows)
    res = evaluate(gt, pred, "tless", task="vivo", grouped_primitives=prims)["vivo"]
    pairs = [(0, 1), (1, 0), (2, 2), (3, 3), (4, 4)]  # instance -> its prediction (the swap in image 1)
    # The per-instance loop (points one by one); entry k of the file is object k + 1.
    loop = [_loop_distance(pred_rows[p][3], gt_rows[g][3], raw[gt_rows[g][2] - 1]) for g, p in pairs]
    assert res.pred_index.tolist() == [1, 0, 2, 3, 4, -1]
    np.testing.assert_allclose(res.amgpd_m[:5], loop, rtol=1e-12)
    assert res.ar_g == pytest.approx(amgpd_auc(np.array(loop + [np.inf])))  # the missing one fails
    pub = evaluate(gt, pred, "tless", task="vivo", grouped_primitives=prims, as_published=True)
    assert pub["vivo"].ar_g == pytest.approx(amgpd_auc(np.array(loop)))  # ... or is left out, as published
    assert any("AR_G leaves out the 1 instances without a prediction" in w for w in pub.warnings)


def test_plot_recall_draws_the_amgpd_curve(tmp_path, capsys):
    if not GP.is_file():
        pytest.skip(f"ES6D grouped primitives not at {GP}")
    from sarr_viz.amgpd import amgpd_curve
    from sarr_viz.plot.recall import recall_curves

    R = random_rotations(4, seed=46)
    gt = _csv(tmp_path / "gt.csv", [(1, i + 1, 5, R[i]) for i in range(4)])
    pred = _csv(tmp_path / "pred.csv", [(1, i + 1, 5, R[i] @ rot("x", 4.0 * i)) for i in range(4)])
    curves = recall_curves(gt, [pred], score="g", grouped_primitives=GP)
    res = evaluate(gt, pred, grouped_primitives=GP)
    assert curves.ar["vivo"] == [pytest.approx(res["vivo"].ar_g)]
    acc = amgpd_curve(curves.errors["siso"][0], np.array([0.0, 1e-9, 0.1]))
    assert acc[0] == 0.25 and acc[-1] == 1.0  # the exact estimate is at 0; all four within 5 cm
    out = tmp_path / "g.png"
    argv = ["plot", "recall", "--gt", str(gt), "--pred", str(pred), "--score", "g", "--out", str(out)]
    assert main(argv) == 2 and "--grouped-primitives" in capsys.readouterr().err
    assert main(argv + ["--grouped-primitives", str(GP)]) == 0 and out.stat().st_size > 10_000


def test_ar_g_names_an_object_without_primitives_and_contradictions_are_refused(tmp_path):
    if not GP.is_file():
        pytest.skip(f"ES6D grouped primitives not at {GP}")
    R = random_rotations(2, seed=47)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 31, R[1])])
    with pytest.raises(InputError, match=r"ES6D_tless_gp.json: no grouped primitives for obj_id 31 \(ground truth .*gt.csv:3\)"):
        evaluate(gt, gt, grouped_primitives=GP)
    for kwargs in ({"siso": "most-visible"}, {"strict": True}, {"project": True}):
        with pytest.raises(InputError, match="contradict"):
            evaluate(gt, gt, as_published=True, **kwargs)


def test_a_ground_truth_error_does_not_send_the_user_to_as_published(tmp_path):
    """--as-published reads the predictions as the authors did, the ground truth as the default does:
    a headerless or one-number-R ground truth is refused naming --lenient, never --as-published
    (which would refuse it again)."""
    R = random_rotations(2, seed=48)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 5, R[1])])
    headerless = tmp_path / "gt_nohead.csv"
    headerless.write_text(gt.read_text().split("\n", 1)[1])
    one = _csv(tmp_path / "gt_one.csv", [(1, 1, 5, R[0]), (1, 2, 5, "1")])
    for bad in (headerless, one):
        for as_published in (False, True):
            with pytest.raises(InputError) as err:
                evaluate(bad, gt, as_published=as_published)
            assert bad.name in str(err.value) and "--as-published" not in str(err.value), str(err.value)
            assert bad is one or "--lenient reads it" in str(err.value)
    assert evaluate(headerless, gt, as_published=True, lenient=True)["vivo"].ar_c == 100.0  # what the error offers works


def test_plot_recall_reads_the_predictions_as_eval_does(tmp_path):
    """plot recall --as-published scores a headerless file (and the default one with a malformed,
    unused t) as eval does, with eval's warning, instead of refusing it."""
    from sarr_viz.plot.recall import recall_curves

    R = random_rotations(3, seed=49)
    gt = _csv(tmp_path / "gt.csv", [(1, i + 1, 5, R[i]) for i in range(3)])
    rows = [f"1,{i + 1},5,1,{_r(R[i] @ rot('x', 3.0 * i))},0 0 500,-1\n" for i in range(3)]
    headerless = tmp_path / "nohead.csv"
    headerless.write_text("".join(rows))
    bad_t = tmp_path / "bad_t.csv"
    bad_t.write_text(HEADER + rows[0].replace("0 0 500", "0 0") + "".join(rows[1:]))
    for pred, kwargs in ((headerless, {"as_published": True}), (bad_t, {})):
        curves = recall_curves(gt, [pred], **kwargs)
        res = evaluate(gt, pred, **kwargs)
        assert curves.ar["siso"] == [pytest.approx(res["siso"].ar_c)]
        np.testing.assert_allclose(curves.errors["vivo"][0], res["vivo"].error_deg)
        assert any(pred.name in w and ("no header row" in w or "malformed t ignored" in w) for w in curves.warnings)
    empty = tmp_path / "empty.csv"
    empty.write_text(HEADER)
    with pytest.raises(InputError, match=r"empty.csv: prediction file has no rows"):
        recall_curves(gt, [empty])


def test_eval_help_says_what_ar_g_counts_and_when_lenient_refuses(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "threshold is 1 cm" in text  # the '<2cm' column is not a 2 cm rate
    assert "an instance without a prediction fails" in text
    assert "more than half of the predictions are not rotations is refused" in text


def test_partly_non_finite_matrices_are_counted_as_missing_not_as_scored(tmp_path):
    """A matrix with some nan entries cannot be scored as given nor projected: the warnings of
    --as-published and --project count it apart from the non-rotations they scored."""
    R = random_rotations(2, seed=50)
    gt = _csv(tmp_path / "gt.csv", [(1, 1, 5, R[0]), (1, 2, 5, R[1])])
    partial = _r(R[0]).rsplit(" ", 1)[0] + " nan"
    pred = _csv(tmp_path / "pred.csv", [(1, 1, 5, partial), (1, 2, 5, 2 * R[1])])
    pub = evaluate(gt, pred, task="vivo", as_published=True)
    (note,) = [m for m in pub.warnings if m.startswith("--as-published")]
    assert "1 predictions that are not rotation matrices scored as given" in note, note
    assert "1 with some non-finite entries read as missing (no candidates)" in note, note
    assert pub["vivo"].pred_index.tolist() == [-1, 1]
    proj = evaluate(gt, pred, task="vivo", project=True)
    (w,) = [m for m in proj.warnings if "--project" in m]
    assert "1 scored their SVD projection (--project), 1 with some non-finite entries read as missing" in w, w
    np.testing.assert_allclose(proj["vivo"].error_deg, [180.0, 0.0], atol=1e-6)
