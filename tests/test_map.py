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
