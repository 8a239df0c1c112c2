"""Every numbered example in ``apps/`` runs (``--smoke``: the app's own steps, no browser).

Each app is imported from its file and its ``main`` called in-process (the start-up of a
fresh interpreter per app would dominate); one is also run as ``python apps/NN_x.py``.
"""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
APPS = sorted((ROOT / "apps").glob("[0-9][0-9]_*.py"))
REF = ROOT.parent / "shared" / "data" / "reference" / "tless"


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(f"sarr_app_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_apps_are_numbered_and_documented():
    assert len(APPS) >= 4
    numbers = [int(p.name[:2]) for p in APPS]
    assert numbers == list(range(1, len(APPS) + 1))
    for p in APPS:
        mod = _load(p)
        assert mod.__doc__ and re.match(r"\d\d — ", mod.__doc__), p.name
        assert "python apps/" in mod.__doc__, f"{p.name}: the docstring should say how to run it"
        assert callable(mod.main)


def test_01_explore_class(capsys):
    assert _load(ROOT / "apps" / "01_explore_class.py").main(["--smoke", "--class", "tless:III"]) == 0
    out = capsys.readouterr().out
    assert "tless:III (kappa 1,1,4) on T: 1296 poses" in out
    assert "s_gamma:" in out and "inspect pose #" in out


def test_02_custom_kappa_finds_the_cube_failure(capsys):
    assert _load(ROOT / "apps" / "02_custom_kappa.py").main(["--smoke", "--kappa", "4,4,4", "--step", "30"]) == 0
    lines = capsys.readouterr().out.splitlines()
    cube = next(line for line in lines if line.startswith("kappa 4,4,4"))
    ok = next(line for line in lines if line.startswith("kappa 2,2,4"))
    assert int(re.search(r"P2 fails at (\d+)", cube).group(1)) > 0
    assert re.search(r"P2 fails at 0 of", ok)


def test_03_cad_mesh_detects_kappa(capsys):
    assert _load(ROOT / "apps" / "03_cad_mesh_symmetry.py").main(["--smoke"]) == 0
    out = capsys.readouterr().out
    assert "kappa: 1,1,5" in out and "itodd:IV (kappa 1,1,5)" in out and "5 symmetry boundary planes" in out


@pytest.mark.skipif(not REF.is_dir(), reason="reference data ../shared/data not present")
def test_04_overlay_predictions(capsys):
    assert _load(ROOT / "apps" / "04_overlay_predictions.py").main(["--smoke"]) == 0
    out = capsys.readouterr().out
    assert "6,423 instances" in out and "AR_C 19.5" in out
    assert "#1: " in out and "#6423: " in out


def test_04_missing_file_is_an_error(tmp_path, capsys):
    mod = _load(ROOT / "apps" / "04_overlay_predictions.py")
    assert mod.main(["--smoke", "--gt", str(tmp_path / "nope.csv")]) == 2
    assert "nope.csv: no such file" in capsys.readouterr().err


def test_an_app_runs_as_a_script():
    r = subprocess.run([sys.executable, str(ROOT / "apps" / "01_explore_class.py"), "--smoke"], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert "tless:II (kappa 1,1,2) on T" in r.stdout


def test_05_group_orbits_on_the_sphere(capsys):
    mod = _load(ROOT / "apps" / "05_group_orbits.py")
    assert mod.main(["--smoke"]) == 0
    out = capsys.readouterr().out
    assert "T (order 12)" in out and "no kappa" in out and "7 harmonic components" in out
    assert "orbit of 12 poses (|G| = 12)" in out and "psi 120 deg" in out
    assert mod.main(["--smoke", "--group", "I"]) == 0 and "orbit of 60 poses" in capsys.readouterr().out
    assert mod.main(["--smoke", "--group", "Q7"]) == 2 and "Q7" in capsys.readouterr().err
