"""``sarr-viz map``: the CLI, its errors, and conformance with the authors' canonic T-LESS file."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from sarr_viz import sarr
from sarr_viz import symmetry as S
from sarr_viz.cli import main
from sarr_viz.io.bop import PoseTable, read_results, write_results

from .conftest import random_rotations


def _table(tmp_path, R, obj_ids, name="in.csv"):
    n = len(R)
    tab = PoseTable(scene_id=np.ones(n, int), im_id=np.arange(n), obj_id=obj_ids, R=R,
                    score=np.ones(n), t=np.tile([1.0, 2.0, 700.0], (n, 1)), time=-np.ones(n))
    p = tmp_path / name
    write_results(p, tab)
    return p


def test_map_canonicalizes_each_row_with_its_class(tmp_path):
    R = random_rotations(300, 3)
    ids = np.tile([1, 5, 27, 19, 21], 60)
    src = _table(tmp_path, R, ids)
    out = tmp_path / "out.csv"
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out), "--sarr"]) == 0
    back = read_results(out)
    assert back.columns[:7] == ["scene_id", "im_id", "obj_id", "score", "R", "t", "time"]
    assert "s_gamma" in back.columns and "sym_kappa" in back.columns
    for oid in np.unique(ids):
        rows = ids == oid
        cls = S.class_for_object(int(oid), "tless")
        assert np.allclose(back.R[rows], sarr.canonicalize(R[rows], cls), atol=1e-12)
        assert np.degrees(S.visual_distance(back.R[rows], R[rows], cls)).max() < 1e-4
    assert np.allclose(back.t, 0 * back.t + [1, 2, 700])


def test_map_with_kappa_and_class_file(tmp_path):
    R = random_rotations(40, 4)
    src = _table(tmp_path, R, np.full(40, 7))
    out = tmp_path / "o.csv"
    assert main(["map", str(src), "--kappa", "1,1,6", "--out", str(out)]) == 0
    assert np.allclose(read_results(out).R, sarr.canonicalize(R, (1, 1, 6)), atol=1e-12)
    cf = tmp_path / "classes.json"
    cf.write_text(json.dumps({"7": [1, 1, "inf"]}))
    assert main(["map", str(src), "--classes", str(cf), "--out", str(out)]) == 0
    assert np.allclose(read_results(out).R, sarr.canonicalize(R, "1,1,inf"), atol=1e-12)


def test_nan_rows_pass_through_and_are_counted(tmp_path, capsys):
    R = random_rotations(5, 5)
    R[2] = np.nan
    src = _table(tmp_path, R, np.full(5, 5))
    out = tmp_path / "o.csv"
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out)]) == 0
    assert np.isnan(read_results(out).R[2]).all()
    assert "1 rows have nan rotations" in capsys.readouterr().err


def test_near_rotations_are_repaired_silently_far_ones_fail_unless_repair(tmp_path, capsys):
    R = random_rotations(6, 6)
    R[1] = R[1] + 3e-4  # within 1e-3 of SO(3)
    src = _table(tmp_path, R, np.full(6, 5))
    out = tmp_path / "o.csv"
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out)]) == 0
    Rc = read_results(out).R
    assert np.allclose(np.einsum("nji,njk->nik", Rc, Rc), np.eye(3), atol=1e-12)
    R[4] = R[4] * 1.1
    bad = _table(tmp_path, R, np.full(6, 5), "bad.csv")
    out2 = tmp_path / "o2.csv"
    assert main(["map", str(bad), "--dataset", "tless", "--out", str(out2)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.csv:6" in err[0] and "--repair" in err[0]
    assert not out2.exists()
    assert main(["map", str(bad), "--dataset", "tless", "--out", str(out2), "--repair"]) == 0
    refl = random_rotations(3, 7)
    refl[0] = refl[0] @ np.diag([1, 1, -1.0])
    assert main(["map", str(_table(tmp_path, refl, np.full(3, 5), "refl.csv")), "--dataset", "tless", "--out", str(out2)]) == 2
    assert "det" in capsys.readouterr().err


def test_errors_are_one_line_exit_2_and_never_clobber_output(tmp_path, capsys):
    src = _table(tmp_path, random_rotations(3, 8), np.array([5, 99, 5]))
    out = tmp_path / "o.csv"
    out.write_text("precious")
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "unknown obj_id 99" in err and "known ids" in err and err.count("\n") == 1
    assert out.read_text() == "precious"
    for kappa in ("0,1,1", "1,1", "1.5,1,1", "XII"):
        assert main(["map", str(src), "--kappa", kappa, "--out", str(out)]) == 2
        msg = capsys.readouterr().err
        assert kappa in msg and msg.count("\n") == 1
    assert main(["map", str(tmp_path / "none.csv"), "--kappa", "II", "--out", str(out)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert out.read_text() == "precious"


def test_console_script_runs(tmp_path):
    src = _table(tmp_path, random_rotations(3, 9), np.full(3, 5))
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "map", str(src), "--kappa", "1,1,inf", "--out", str(tmp_path / "x.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "map", str(src), "--kappa", "0,1,1", "--out", str(tmp_path / "y.csv")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_conformance_with_authors_canonic_tless_ground_truth(reference_dir, tmp_path):
    """Every one of the 6423 BOP-19 target rows within 0.01 deg of the authors' canonic file."""
    out = tmp_path / "canonic.csv"
    rc = main(["map", str(reference_dir / "gt_tless-test.csv"), "--dataset", "tless",
               "--targets", str(reference_dir / "test_targets_bop19.json"), "--out", str(out)])
    assert rc == 0
    mine = read_results(out)
    ref = read_results(reference_dir / "tless_gt_bop19_canonic-test_v2.csv")
    assert len(mine) == len(ref) == 6423
    assert np.array_equal(mine.keys(), ref.keys())
    err = np.degrees(S.rotation_angle(np.einsum("nji,njk->nik", mine.R, ref.R)))
    assert err.max() < 0.01, f"worst row {ref.where(int(err.argmax()))}: {err.max():.4f} deg"


# ---------------------------------------------------------------- folds that are not valid, lenient input


@pytest.mark.parametrize("dataset", ["tless", "itodd"])
def test_every_shipped_class_has_a_valid_fold(dataset):
    from sarr_viz.mapping import check_fold

    for cls in set(S.DATASET_OBJECTS[dataset].values()):
        fold = check_fold(cls)
        assert fold.ok, (cls.name, fold)


def test_fold_check_is_measured_and_matches_check_on_so3():
    from sarr_viz.analysis import check
    from sarr_viz.mapping import check_fold

    # Kappas the tests and docs map with pass; 1,3,1 and the cube fail by tens of degrees.
    for k in ("1,1,6", "1,1,inf", "2,2,2", "2,2,inf", "1,2,1", "2,2,4", "inf,inf,inf"):
        assert check_fold(k).ok, k
    for k in ("1,3,1", "4,4,4", "2,4,2", "4,2,2"):
        fold = check_fold(k)
        assert not fold.ok and fold.max_error_deg > 45 and fold.fraction > 0.3, (k, fold)
    assert check_fold("2,4,2", frame_change=True).ok and check_fold("4,2,2", frame_change=True).ok
    # The independent measurement (sarr-viz check's P1 on an SO(3) grid) agrees for 1,3,1.
    assert check("1,3,1", "so3", step=30).to_dict()["P1"]["max_deg"] > 45


def test_map_refuses_a_kappa_whose_fold_is_not_valid_unless_forced(tmp_path, capsys):
    R = random_rotations(50, 21)
    src = _table(tmp_path, R, np.full(50, 7))
    out = tmp_path / "o.csv"
    assert main(["map", str(src), "--kappa", "1,3,1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "kappa 1,3,1" in err[0] and "not valid" in err[0] and "--force" in err[0]
    assert not out.exists()
    assert main(["map", str(src), "--kappa", "2,4,2", "--out", str(out)]) == 2
    assert "--frame-change" in capsys.readouterr().err
    assert main(["map", str(src), "--kappa", "2,4,2", "--frame-change", "--out", str(out)]) == 0
    assert np.degrees(S.visual_distance(read_results(out).R, R, "2,4,2")).max() < 1e-4
    capsys.readouterr()
    assert main(["map", str(src), "--kappa", "1,3,1", "--force", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "mapped anyway (--force)" in cap.err and out.exists()


def test_unknown_obj_id_names_file_and_line(tmp_path, capsys):
    src = _table(tmp_path, random_rotations(3, 22), np.array([5, 5, 99]))
    assert main(["map", str(src), "--dataset", "tless", "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert f"{src}:4: unknown obj_id 99" in err and err.count("\n") == 1


def test_lenient_map_writes_non_rotations_and_malformed_r_as_nan(tmp_path, capsys):
    R = random_rotations(4, 23)
    R[1] = R[1] @ np.diag([1, 1, -1.0])  # det < 0
    src = _table(tmp_path, R, np.full(4, 5))
    text = src.read_text().splitlines()
    text[3] = text[3].replace(text[3].split(",")[4], "0.5")  # line 4: R with one number
    src.write_text("\n".join(text) + "\n")
    out = tmp_path / "o.csv"
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out)]) == 2
    assert "in.csv:4: R has 1 numbers" in capsys.readouterr().err
    assert main(["map", str(src), "--dataset", "tless", "--out", str(out), "--lenient"]) == 0
    cap = capsys.readouterr()
    back = read_results(out)
    assert np.isnan(back.R[[1, 2]]).all() and np.isfinite(back.R[[0, 3]]).all()
    assert "1 malformed R read as missing (scored 180 deg) (line 4)" in cap.err
    assert "1 rows are not rotation matrices (first" in cap.err and "in.csv:3: det -1 < 0" in cap.err
    assert "1 not rotations, written as nan (--lenient)" in cap.out
