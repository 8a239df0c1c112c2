from __future__ import annotations

import os
import stat
import subprocess
import sys
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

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


# ---------------------------------------------------------------- the column-wise reader


def _format_file(rows, style):
    """A BOP CSV text for ``rows`` (dicts of values) in one of several real-world styles."""
    nl = "\r\n" if style["crlf"] else "\n"
    sep = style["sep"]
    head = "scene_id,im_id,obj_id,score,R,t,time,note"
    out = [head]
    for r in rows:
        R = sep.join(repr(v) for v in r["R"]) if r["R"] is not None else ""
        t = sep.join(repr(v) for v in r["t"]) if r["t"] is not None else ""
        score = "" if r["score"] is None else repr(r["score"])
        time = repr(r["time"])
        note = r["note"]
        if style["quote"]:
            time = f'"{time}{nl}"'  # the authors' files: a quoted line break in the time field
            note = f'"{note}"'
        out.append(",".join([str(r["scene_id"]), str(r["im_id"]), str(r["obj_id"]), score, R, t, time, note]))
        if style["blank"]:
            out.append("")
    return nl.join(out) + nl


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def bop_rows(draw):
    n = draw(st.integers(0, 6))
    rows = []
    for _ in range(n):
        rows.append(dict(
            scene_id=draw(st.integers(-(2**63), 2**63 - 1)), im_id=draw(st.integers(0, 10**6)), obj_id=draw(st.integers(1, 30)),
            R=draw(st.one_of(st.none(), st.lists(finite, min_size=9, max_size=9))),
            t=draw(st.one_of(st.none(), st.lists(finite, min_size=3, max_size=3))),
            score=draw(st.one_of(st.none(), finite)), time=draw(finite),
            note=draw(st.sampled_from(["a", "b c", "x;y", ""])),
        ))
    style = dict(crlf=draw(st.booleans()), sep=draw(st.sampled_from([" ", "  ", "\t", " \t "])),
                 quote=draw(st.booleans()), blank=draw(st.booleans()))
    return rows, style


@settings(max_examples=150, deadline=None)
@given(bop_rows())
def test_reader_gives_the_written_values_for_every_style(tmp_path_factory, case):
    """Fast path (plain, single spaces) and fallbacks (tabs, quotes, blank lines) agree with the data."""
    rows, style = case
    p = tmp_path_factory.mktemp("styles") / "s.csv"
    p.write_bytes(_format_file(rows, style).encode())
    tab = read_results(p)
    assert len(tab) == len(rows)
    for i, r in enumerate(rows):
        assert (tab.scene_id[i], tab.im_id[i], tab.obj_id[i]) == (r["scene_id"], r["im_id"], r["obj_id"])
        R = np.full(9, np.nan) if r["R"] is None else np.array(r["R"])
        np.testing.assert_array_equal(tab.R[i].ravel(), R)
        np.testing.assert_array_equal(tab.t[i], np.full(3, np.nan) if r["t"] is None else np.array(r["t"]))
        assert (np.isnan(tab.score[i]) if r["score"] is None else tab.score[i] == r["score"])
        assert tab.time[i] == r["time"]
        assert tab.extra["note"][i] == r["note"]
    # Each row starts on its own line: header 1, then rows (a quoted line break or a blank line adds one).
    step = 1 + int(style["quote"]) + int(style["blank"])
    assert tab.lines.tolist() == [2 + step * i for i in range(len(rows))]


def test_ids_keep_full_64_bit_precision_and_integral_floats_are_ids(tmp_path):
    big = 2**53 + 1  # not representable as a float: the old float parse lost it
    tab = read_results(_write(tmp_path, f"scene_id,im_id,obj_id,R\n{big},1.0,2e1,{R1}\n"))
    assert tab.scene_id.tolist() == [big] and tab.im_id.tolist() == [1] and tab.obj_id.tolist() == [20]


@pytest.mark.parametrize(
    "row, match",
    [
        (f"1,1,2,inf,{R1},1 2 3,-1", r"in.csv:2: score 'inf' is not finite"),
        (f"1,1,2,0.5,{R1},1 2 -inf,-1", r"in.csv:2: t is not finite: '1 2 -inf'"),
        (f"1,1,2,0.5,{R1},1 2 3,inf", r"in.csv:2: time 'inf' is not finite"),
        (f"1,99999999999999999999,2,0.5,{R1},1 2 3,-1", r"in.csv:2: im_id '99999999999999999999' is out of range"),
        (f"-9223372036854775809,1,2,0.5,{R1},1 2 3,-1", r"in.csv:2: scene_id '-9223372036854775809' is out of range"),
        (f"1,1,1e30,0.5,{R1},1 2 3,-1", r"in.csv:2: obj_id '1e30' is out of range"),
        (f"1,1,2.5,0.5,{R1},1 2 3,-1", r"in.csv:2: obj_id '2.5' is not an integer"),
    ],
)
def test_non_finite_values_and_huge_ids_are_one_line_errors(tmp_path, row, match):
    with pytest.raises(InputError, match=match) as exc:
        read_results(_write(tmp_path, "scene_id,im_id,obj_id,score,R,t,time\n" + row + "\n"))
    assert "\n" not in str(exc.value)


def test_strict_reports_the_first_bad_value_in_file_order(tmp_path):
    # Line 3 has a bad t, line 4 a bad id, line 5 the wrong number of fields: line 3 is named,
    # whichever column the reader converts first.
    text = (
        "scene_id,im_id,obj_id,score,R,t,time\n"
        f"1,1,2,0.5,{R1},1 2 3,-1\n1,1,2,0.5,{R1},1 x 3,-1\n1,y,2,0.5,{R1},1 2 3,-1\n1,1,2\n"
    )
    with pytest.raises(InputError, match=r"in.csv:3: t is not numeric"):
        read_results(_write(tmp_path, text))
    with pytest.raises(InputError, match=r"in.csv:4: im_id 'y'"):
        read_results(_write(tmp_path, text.replace("1 x 3", "1 2 3")))
    with pytest.raises(InputError, match=r"in.csv:5: row has 3 fields"):
        read_results(_write(tmp_path, text.replace("1 x 3", "1 2 3").replace("1,y,2", "1,1,2")))


def test_lenient_reads_what_it_can_and_counts_the_rest(tmp_path):
    text = (
        "scene_id,im_id,obj_id,score,R,t,time\n"
        f"1,1,2,0.5,{R1},1 2 3,-1\n"      # 2: clean
        f"1,2,2,0.5,0.5,1 2 3,-1\n"       # 3: R has one number -> missing (180 deg)
        f"1,3,2,0.5,{R1},7,-1\n"          # 4: t has one number -> ignored
        f"1,4,2,high,{R1},1 2 3,soon\n"   # 5: score and time -> ignored
        f"1,x,2,0.5,{R1},1 2 3,-1\n"      # 6: bad id -> dropped
        f"1,6,2,0.5,{R1}\n"               # 7: too few fields -> dropped
        f"1,7,2,0.5,{R1},1 2 inf,-1\n"    # 8: inf t -> ignored
    )
    p = _write(tmp_path, text)
    with pytest.raises(InputError, match="in.csv:3: R has 1 numbers"):
        read_results(p)
    with pytest.warns(UserWarning) as rec:
        tab = read_results(p, lenient=True)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "\n" not in msg and "in.csv" in msg
    assert tab.im_id.tolist() == [1, 2, 3, 4, 7] and tab.lines.tolist() == [2, 3, 4, 5, 8]
    assert np.isnan(tab.R[1]).all() and np.isfinite(tab.R[[0, 2, 3, 4]]).all()
    assert np.isnan(tab.t[2]).all() and np.isnan(tab.t[4]).all() and tab.t[0].tolist() == [1, 2, 3]
    assert np.isnan(tab.score[3]) and tab.time[3] == -1
    rep = tab.read_report
    assert rep.counts == {"R": 1, "t": 2, "score": 1, "time": 1, "id": 1, "fields": 1}
    assert rep.lines["t"] == [4, 8] and rep.lines["fields"] == [7] and rep.dropped == 2
    for part in ("1 malformed R read as missing (scored 180 deg) (line 3)", "2 malformed t ignored (lines 4, 8)",
                 "(line 7)", "(line 6)"):
        assert part in msg, msg


def test_lenient_reads_a_headerless_file_in_bop_column_order(tmp_path):
    text = f"1,1,2,0.5,{R1},1 2 3,-1\n1,2,5,0.7,{R1},4 5 6,2.5\n"
    p = _write(tmp_path, text)
    with pytest.raises(InputError, match=r"in.csv:1: not a BOP results CSV.*--lenient reads it in BOP column order"):
        read_results(p)
    with pytest.warns(UserWarning, match="no header row: read in BOP column order"):
        tab = read_results(p, lenient=True)
    assert tab.read_report.headerless and tab.lines.tolist() == [1, 2]
    assert tab.obj_id.tolist() == [2, 5] and tab.score.tolist() == [0.5, 0.7] and tab.time.tolist() == [-1, 2.5]
    assert np.allclose(tab.R[0].ravel(), [float(x) for x in R1.split()]) and tab.t[1].tolist() == [4, 5, 6]


def test_strict_and_clean_lenient_reads_do_not_warn(tmp_path, recwarn):
    p = _write(tmp_path, f"scene_id,im_id,obj_id,R\n1,1,2,{R1}\n")
    assert read_results(p).read_report.clean
    assert read_results(p, lenient=True).read_report.clean
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]


def test_inputs_that_are_folders_fifos_or_unreadable(tmp_path):
    with pytest.raises(InputError, match="is a folder, not a file"):
        read_results(tmp_path)
    with pytest.raises(InputError, match=r"/proc/self/mem: cannot read \("):
        read_results("/proc/self/mem")
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    writer = threading.Thread(target=lambda: fifo.write_text(f"scene_id,im_id,obj_id,R\n1,1,2,{R1}\n"), daemon=True)
    writer.start()
    try:
        assert read_results(fifo).obj_id.tolist() == [2]  # process substitution works: <(zcat x.csv.gz)
    finally:
        if writer.is_alive():  # the read failed: let the writer's open() return
            os.close(os.open(fifo, os.O_RDONLY | os.O_NONBLOCK))
        writer.join(timeout=10)


def test_writer_keeps_infinite_values_readable_as_text(tmp_path):
    tab = PoseTable(scene_id=[1], im_id=[1], obj_id=[1], R=np.eye(3)[None], score=[np.inf], t=[[1, 2, np.inf]])
    out = tmp_path / "o.csv"
    write_results(out, tab)  # no OverflowError
    assert "inf" in out.read_text()
    with pytest.raises(InputError, match=r"o.csv:2: t is not finite: '1 2 inf'"):
        read_results(out)  # strict reading names the first non-finite value


# ---------------------------------------------------------------- the atomic writer and special files


def _tab():
    return PoseTable(scene_id=[1], im_id=[1], obj_id=[2], R=np.eye(3)[None])


def test_writer_writes_into_a_character_device_in_place(tmp_path):
    null = tmp_path / "null"
    os.mknod(null, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # a /dev/null twin
    write_results(null, _tab())
    assert stat.S_ISCHR(os.stat(null).st_mode)  # still the device, not a regular file
    assert sorted(p.name for p in tmp_path.iterdir()) == ["null"]


def test_writer_writes_into_a_fifo_in_place(tmp_path):
    fifo = tmp_path / "out.fifo"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    write_results(fifo, _tab())
    reader.join(timeout=10)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert got and got[0].decode().startswith("scene_id,im_id,obj_id,score,R,t,time\n1,1,2,")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.fifo"]


def test_writer_follows_a_symlink_and_keeps_it(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    write_results(link, _tab())
    assert link.is_symlink() and read_results(real).obj_id.tolist() == [2]


@pytest.mark.parametrize(
    "target, match",
    [("folder", "it is a folder"), ("/proc/sarr_viz_test.csv", "/proc does not accept new files"), ("nodir/x.csv", "does not exist")],
)
def test_writer_refuses_folders_and_places_that_take_no_files(tmp_path, target, match):
    (tmp_path / "folder").mkdir()
    path = target if target.startswith("/") else tmp_path / target
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(InputError, match=match):
        write_results(path, _tab())
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_writer_writes_dev_stdout_through_the_open_stream(tmp_path):
    # stdout redirected to a file: the JSON is appended to what was printed, the file is not replaced.
    out = tmp_path / "stdout.txt"
    code = "import sys; print('before', flush=True); from sarr_viz.io.jsonfile import write_json; write_json('/dev/stdout', {'a': 1})"
    with open(out, "wb") as fh:
        subprocess.run([sys.executable, "-c", code], stdout=fh, check=True)
    assert out.read_text() == 'before\n{\n  "a": 1\n}\n'


TOKENS = ["1.", ".5", "+.5", "-0", "1e-400", "4.9e-324", "1.7976931348623159e308", "Infinity", "nAn", "-iNfInItY",
          "0001", "1_000", "9007199254740993", "0.1000000000000000055511151231257827", "1e5", "-2.5E-3"]
REFUSED = ["0x1p3", "0X10", "nan(1)", "1e", "e5", "-", ".", "1d5", "infin", "1;5"]


@pytest.mark.parametrize("tok", TOKENS)
def test_fast_number_parsing_agrees_with_float(tok):
    from sarr_viz.io.bop import _floats

    got = _floats(f"{tok} 7 {tok}", 3)
    want = np.array([float(tok), 7.0, float(tok)])
    assert np.array_equal(got, want, equal_nan=True)


@pytest.mark.parametrize("tok", REFUSED)
def test_fast_number_parsing_refuses_what_float_refuses(tmp_path, tok):
    R = " ".join(["1", "0", "0", "0", "1", "0", "0", "0", tok])
    with pytest.raises(InputError, match=r"in.csv:2: R (is not numeric|has \d+ numbers)"):
        read_results(_write(tmp_path, f"scene_id,im_id,obj_id,R\n1,1,2,{R}\n"))


def test_strict_read_counts_unused_columns_and_reads_a_one_number_r_as_identity(tmp_path):
    """``unused``: a malformed t/score/time is counted, not refused; ``scalar_r="identity"``: the
    authors' reading of a one-number R (a lone nan stays missing)."""
    I9 = "1 0 0 0 1 0 0 0 1"
    p = tmp_path / "p.csv"
    p.write_text("scene_id,im_id,obj_id,score,R,t,time\n"
                 f"1,1,5,x,{I9},0 0,-1\n1,2,5,1,0.5,0 0 500,later\n1,3,5,1,nan,0 0 500,-1\n")
    with pytest.raises(InputError, match=r"p.csv:2: t has 2 numbers, expected 3"):
        read_results(p)
    with pytest.raises(InputError, match=r"p.csv:3: R has 1 numbers, expected 9: '0.5'; try this"):
        read_results(p, unused=("t", "score", "time"), hint="; try this")
    with pytest.warns(UserWarning, match=r"p.csv: read: 1 malformed t ignored \(line 2\); .*; 1 one-number R read as the identity \(line 3\)"):
        table = read_results(p, unused=("t", "score", "time"), scalar_r="identity")
    rep = table.read_report
    assert rep is not None and rep.counts == {"score": 1, "t": 1, "time": 1, "R1": 1} and not rep.lenient
    np.testing.assert_array_equal(table.R[1], np.eye(3))
    assert np.isnan(table.R[2]).all() and np.isnan(table.score[0]) and np.isnan(table.t[0]).all() and table.time[1] == -1
