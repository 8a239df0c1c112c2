from __future__ import annotations

import numpy as np
import pytest

from sarr_viz.errors import InputError
from sarr_viz.io.bop import PoseTable, filter_targets, read_results, read_targets, write_results

from .conftest import random_rotations

R1 = "0.91721348 0.39839448 0.00094431 0.38220217 -0.87926045 -0.284292 -0.11243008 0.26111738 -0.958737"


def _write(tmp_path, text, name="in.csv"):
    p = tmp_path / name
    p.write_bytes(text.encode())
    return p


def test_reads_crlf_quoted_newlines_extra_columns_nan_and_empty_t(tmp_path):
    text = (
        "scene_id,im_id,obj_id,score,R,t,time,pred_sym_cls,gt_sym_cls\r\n"
        f'1,1,2,0.96,{R1},-49.7 86.3 737.7,"-1\r\n",II,IV\r\n'
        "1,2,5,0.5,nan nan nan nan nan nan nan nan nan,,1.5,I,I\r\n"
        "\r\n"
        f'2,7,9,,{R1},1 2 3,,V,V\r\n'
    )
    tab = read_results(_write(tmp_path, text))
    assert len(tab) == 3
    assert tab.columns[-2:] == ["pred_sym_cls", "gt_sym_cls"]
    assert tab.extra["gt_sym_cls"] == ["IV", "I", "V"]
    assert np.allclose(tab.R[0].ravel(), [float(x) for x in R1.split()])
    assert np.isnan(tab.R[1]).all() and np.isnan(tab.t[1]).all()
    assert np.isnan(tab.score[2]) and tab.time[0] == -1 and tab.time[1] == 1.5 and tab.time[2] == -1
    # The quoted line break makes row 1 span lines 2-3; row 3 starts on line 6.
    assert tab.lines.tolist() == [2, 4, 6]
    assert tab.keys().tolist() == [[1, 1, 2], [1, 2, 5], [2, 7, 9]]


def test_columns_are_read_by_name_in_any_order(tmp_path):
    text = f"obj_id,R,scene_id,im_id,time,t,score\n7,{R1},3,4,-1,1 2 3,0.9\n"
    tab = read_results(_write(tmp_path, text))
    assert (tab.scene_id[0], tab.im_id[0], tab.obj_id[0]) == (3, 4, 7)


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty file"),
        ("a,b,c\n1,2,3\n", "missing column"),
        (f"scene_id,im_id,obj_id,score,R,t,time\n1,1,2,0.9,{R1},1 2 3\n", r"in.csv:2: row has 6 fields"),
        ("scene_id,im_id,obj_id,score,R,t,time\n1,1,2,0.9,1 2 3 4 5 6 7 8,1 2 3,-1\n", r"in.csv:2: R has 8 numbers"),
        (f"scene_id,im_id,obj_id,score,R,t,time\n1,1,2,0.9,{R1},1 2 3,-1\n1,x,2,0.9,{R1},1 2 3,-1\n", r"in.csv:3: im_id 'x'"),
        (f"scene_id,im_id,obj_id,score,R,t,time\n1,1,2,0.9,{R1},1 2 oops,-1\n", r"in.csv:2: t is not numeric"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path, text, match):
    with pytest.raises(InputError, match=match) as exc:
        read_results(_write(tmp_path, text))
    assert "\n" not in str(exc.value)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_results(tmp_path / "nope.csv")


def test_write_read_round_trip_is_lossless_and_atomic(tmp_path):
    n = 50
    R = random_rotations(n, 1)
    R[3] = np.nan
    tab = PoseTable(
        scene_id=np.arange(n), im_id=np.arange(n) * 2, obj_id=np.full(n, 5), R=R,
        score=np.linspace(0, 1, n), t=np.random.default_rng(0).normal(size=(n, 3)) * 100, time=np.full(n, -1.0),
        extra={"note": [f"x{i}" for i in range(n)]}, columns=["scene_id", "im_id", "obj_id", "score", "R", "t", "time", "note"],
    )
    out = tmp_path / "out.csv"
    write_results(out, tab, extra_columns={"flag": ["a,b"] * n})
    back = read_results(out)
    assert np.array_equal(back.R[~np.isnan(R)], R[~np.isnan(R)]) and np.isnan(back.R[3]).all()
    assert np.array_equal(back.t, tab.t) and np.array_equal(back.score, tab.score)
    assert back.extra["note"] == tab.extra["note"] and back.extra["flag"] == ["a,b"] * n
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_failed_write_leaves_no_partial_file(tmp_path):
    tab = PoseTable(scene_id=[1], im_id=[1], obj_id=[1], R=np.eye(3)[None])
    with pytest.raises(ValueError):
        write_results(tmp_path / "o.csv", tab, extra_columns={"bad": [1, 2]})
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match="does not exist"):
        write_results(tmp_path / "missing" / "o.csv", tab)


def test_targets_filter_first_in_file_order_or_by_score(tmp_path):
    p = tmp_path / "t.json"
    p.write_text('[{"scene_id": 1, "im_id": 1, "obj_id": 2, "inst_count": 1}, {"scene_id": 1, "im_id": 2, "obj_id": 2, "inst_count": 2}]')
    targets = read_targets(p)
    tab = PoseTable(scene_id=[1, 1, 1, 1, 1, 1], im_id=[1, 1, 2, 2, 2, 3], obj_id=[2] * 6,
                    R=np.tile(np.eye(3), (6, 1, 1)), score=[0.1, 0.9, 0.2, 0.8, 0.5, 1.0])
    assert filter_targets(tab, targets).score.tolist() == [0.1, 0.2, 0.8]
    assert filter_targets(tab, targets, order="score").score.tolist() == [0.9, 0.8, 0.5]
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="bad.json"):
        read_targets(bad)
