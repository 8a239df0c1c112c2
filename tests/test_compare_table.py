"""scripts/compare_table.py: the README / docs tables regenerated from compare.json files."""

from __future__ import annotations

import importlib.util
import json
import re

import numpy as np
import pytest

from .conftest import REPO

CLASSES = ["I", "II", "III", "IV", "V"]


def _script():
    spec = importlib.util.spec_from_file_location("compare_table", REPO / "scripts" / "compare_table.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _row(label: str, rep: str, rng: np.random.Generator) -> dict:
    v = {k: float(rng.uniform(5, 95)) for k in ("ar_c", "ar_s", "ar_c_symmetric", "median_dg", "acc5", "acc15", "ar_s_symmetric")}
    row = {"representation": rep, "form": "canonic", "label": label, "group": "tless", **v,
           **{f"{k}_std": 0.0 for k in v}, "seeds": [{"seed": 0, "ar_c": v["ar_c"], "ar_s": v["ar_s"]}]}
    row["per_class"] = {c: {"ar_c": float(rng.uniform(0, 100)), "ar_c_std": 0.0} for c in CLASSES}
    return row


def _doc(path, labels, class_heads: bool, seed: int, epochs: int = 16):
    rng = np.random.default_rng(seed)
    reps = {"SARR": "sarr", "harmonic": "harmonic", "matrix|min": "matrix", "trig|C": "trig"}
    doc = {"rows": [_row(lab, reps[lab], rng) for lab in labels],
           "config": {"preset": "cpu", "classes": CLASSES, "groups": [], "n_train": 800, "n_test": 200, "n_test_instances": 1000,
                      "train": {"epochs": epochs, "input_size": 64, "class_heads": class_heads, "best_metric": "ar_c"}}}
    path.write_text(json.dumps(doc))
    return doc


def _cells(md: str, label: str) -> list[str]:
    line = next(line for line in md.splitlines() if line.startswith(f"| {label} |"))
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]


def test_table_merges_the_shared_output_run_and_keeps_the_figures(tmp_path):
    ct = _script()
    heads = _doc(tmp_path / "a.json", ["trig|C", "SARR", "matrix|min", "harmonic"], True, 0)
    shared = _doc(tmp_path / "b.json", ["SARR"], False, 1)
    md = ct.table([tmp_path / "a.json", tmp_path / "b.json"], sort="ar_c")
    labels = [re.split(r"(?<!\\)\|", line.strip()[1:-1])[0].strip() for line in md.splitlines()[2:7]]
    assert "**SARR (one shared output)**" in labels and "**SARR**" in labels
    # Sorted by AR_C, highest first; every figure is the JSON's, to one decimal.
    every = heads["rows"] + [{**shared["rows"][0], "label": "SARR (one shared output)"}]
    order = sorted(every, key=lambda r: -r["ar_c"])
    assert [lab.strip("*").replace("\\|", "|") for lab in labels] == [r["label"] for r in order]
    for r in every:
        label = r["label"].replace("|", "\\|")
        cells = _cells(md, f"**{label}**" if r["representation"] in ("sarr", "harmonic") else label)
        assert cells[1:4] == [f"{r[k]:.1f}" for k in ("ar_c", "ar_s", "ar_c_symmetric")]
        assert cells[4:] == [f"{r['per_class'][c]['ar_c']:.1f}" for c in CLASSES]
    assert "one rotation output block per class" in md


def test_bold_marks_the_best_of_each_column(tmp_path):
    ct = _script()
    doc = _doc(tmp_path / "a.json", ["trig|C", "SARR", "matrix|min", "harmonic"], True, 2)
    md = ct.table([tmp_path / "a.json"], bold=True)
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == 4
    for col, key in ((1, "ar_c"), (2, "ar_s")):
        best = max(doc["rows"], key=lambda r: r[key])
        bold = [re.split(r"(?<!\\)\|", line.strip()[1:-1])[col].strip() for line in rows]
        assert [c for c in bold if c.startswith("**")] == [f"**{best[key]:.1f}**"]


def test_other_protocols_and_clashing_labels_are_refused(tmp_path, capsys):
    ct = _script()
    _doc(tmp_path / "a.json", ["SARR", "harmonic"], True, 0)
    _doc(tmp_path / "b.json", ["SARR"], False, 1, epochs=8)
    assert ct.main([str(tmp_path / "a.json"), str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "b.json: made with other settings" in err[0] and "train" in err[0]
    _doc(tmp_path / "c.json", ["SARR"], True, 1)  # same output structure: the label would clash
    assert ct.main([str(tmp_path / "a.json"), str(tmp_path / "c.json")]) == 2
    assert "already in the table; give --label" in capsys.readouterr().err
    assert ct.main([str(tmp_path / "a.json"), str(tmp_path / "c.json"), "--label", "seed 1", "--out", str(tmp_path / "t.md")]) == 0
    assert "SARR (seed 1)" in (tmp_path / "t.md").read_text()
    assert ct.main([str(tmp_path / "missing.json")]) == 2
    assert "missing.json" in capsys.readouterr().err


@pytest.mark.parametrize("text", ['[1, 2]', '{"rows": 3}'])
def test_a_file_that_is_not_a_compare_json_is_one_line(tmp_path, capsys, text):
    ct = _script()
    (tmp_path / "x.json").write_text(text)
    assert ct.main([str(tmp_path / "x.json")]) == 2
    assert "x.json: not a compare.json" in capsys.readouterr().err
