"""Bad input to render-dataset, train, predict and compare, as a user types it: every case ends
in exactly one stderr line naming the value, exit code 2, no traceback, nothing left behind.

Each case runs ``sarr_viz.cli.main`` in-process in a fresh folder (the first case of each
subcommand also as ``python -m sarr_viz ...``, what a user sees, interpreter tracebacks
included); a small BOP dataset and a trained checkpoint are shared.  "Nothing left behind":
the files under the case's folder and the shared ones are the same before and after.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from .conftest import assert_one_line_error, first_per_command, run_cli, run_cli_process

pytest.importorskip("torch")

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def world(tmp_path_factory) -> dict[str, Path]:
    from tests.test_train_data import train_flat, write_flat

    root = tmp_path_factory.mktemp("world")
    ds = write_flat(root / "ds")
    ckpt = train_flat(ds, root / "run")
    (root / "groups.json").write_text('{"1": "tless:II", "2": "group:T"}')  # object 2 a tetrahedron: no kappa
    return {"DS": ds, "CKPT": ckpt, "WORLD": root}


R = ["render-dataset", "--classes", "II", "--n", "2", "--size", "16", "--no-progress", "--out", "{OUT}/ds"]
T = ["train", "--dataset", "{DS}", "--epochs", "1", "--no-progress", "--out", "{OUT}/run"]
P = ["predict", "-c", "{CKPT}", "--dataset", "{DS}", "--split", "train", "--no-progress", "--out", "{OUT}/pred.csv"]
C = ["compare", "--no-progress", "--out", "{OUT}/cmp"]

CASES = [
    # render-dataset: every setting is checked before a file is written
    ("render-fov-0", R + ["--fov", "0"], "--fov 0.0: must lie in (0, 180) degrees"),
    ("render-fov-180", R + ["--fov", "180"], "--fov 180.0"),
    ("render-depth-scale-0", R + ["--depth-scale", "0"], "--depth-scale 0.0: must be a positive number"),
    ("render-depth-scale-nan", R + ["--depth-scale", "nan"], "--depth-scale nan"),
    ("render-depth-scale-too-fine", R + ["--depth-scale", "0.0001"], "--depth-scale 0.0001: depths up to"),
    ("render-depth-scale-too-coarse", R + ["--depth-scale", "50"], "--depth-scale 50: steps of 50 mm are too coarse"),
    ("render-val-n", R + ["--val-n", "-1"], "--val-n must be >= 0 images per object, got -1"),
    ("render-val-n-bad-n", R + ["--val-n", "2", "--n", "0"], "--n must lie in [1, 1000000]"),
    ("render-space", R + ["--space", "bogus"], "unknown rotation space 'bogus'"),
    ("render-workers", R + ["--workers", "-1"], "--workers must be >= 0"),
    ("render-fill", R + ["--fill", "inf"], "--fill inf"),
    ("render-class", ["render-dataset", "--classes", "XII", "--out", "{OUT}/ds"], "XII"),
    ("render-group", ["render-dataset", "--groups", "T,Q7", "--out", "{OUT}/ds"], "Q7"),
    ("render-group-without-solid", ["render-dataset", "--groups", "D5", "--out", "{OUT}/ds"], "no shipped solid has the group D5"),
    ("render-nothing", ["render-dataset", "--out", "{OUT}/ds"], "no objects to render: give --classes, --groups or --mesh"),
    # issue 24.5, 24.6, 24.8: blank images, tracebacks, messages
    ("render-distance-inside", R + ["--distance", "1"], "--distance 1: the camera is inside or touching object 1"),
    ("render-seed", R + ["--seed", "-1"], "--seed must lie in [0, 4294966], got -1"),
    ("render-frame", ["render-dataset", "--groups", "T@1e300,0,0", "--out", "{OUT}/ds"], "is longer than 1e+06 rad"),
    ("render-empty-frame", ["render-dataset", "--groups", "O@", "--out", "{OUT}/ds"], "nothing after '@'"),
    ("render-mesh-folder", R + ["--mesh", "{WORLD}"], "{WORLD}: is a folder, not a mesh file"),
    ("render-n-type", R + ["--n", "many"], "argument --n: invalid int value: 'many' (see sarr-viz render-dataset --help)"),
    # train
    ("train-batch-size", T + ["--batch-size", "0"], "batch_size = 0: must be >= 1"),
    ("train-lr", T + ["--lr", "nan"], "lr = nan: must be a positive number"),
    ("train-threads", T + ["--threads", "-1"], "threads = -1: must be >= 0"),
    ("train-workers", T + ["--workers", "-2"], "workers = -2: must be >= 0 (or -1: auto)"),
    ("train-stages", T + ["--stages", "20"], "training needs about"),  # issue 24.6: ran out of memory
    ("train-width", T + ["--width", "100000"], "at most width = "),
    ("train-input-size", T + ["--input-size", "1000000"], "at most input_size = "),
    ("train-abbreviation", T + ["--represent", "sarr"], "unrecognized arguments: --represent"),  # issue 24.8
    ("train-dataset", ["train", "--dataset", "{OUT}/nowhere", "--out", "{OUT}/run"], "nowhere: no such dataset folder"),
    ("train-sarr-on-a-group", T + ["--class-map", "{WORLD}/groups.json", "--val-split", "", "--min-visib", "0"],
     "representation SARR needs a per-axis kappa, but group:T (T) (obj_id 2) has none"),
    # predict: arguments and outputs are checked before anything runs
    ("predict-batch-size", P + ["--batch-size", "0"], "--batch-size must be at least 1, got 0"),
    ("predict-workers", P + ["--workers", "-1"], "--workers must be >= 0, got -1"),
    ("predict-gt-out", P + ["--gt-out", "{OUT}/nodir/g.csv"], "folder {OUT}/nodir does not exist"),
    ("predict-out-folder", ["predict", "-c", "{CKPT}", "--split", "train", "--out", "{OUT}"], "{OUT}: it is a folder"),
    ("predict-checkpoint", ["predict", "-c", "{OUT}/none.pt", "--out", "{OUT}/p.csv"], "none.pt: no such checkpoint"),
    ("predict-split", P[:6] + ["nosuch", "--out", "{OUT}/p.csv"], "nosuch: not a BOP dataset split"),
    # compare: the shared settings are checked before rendering
    ("compare-seeds", C + ["--seeds", "0"], "seeds must be >= 1, got 0"),
    ("compare-train-key", C + ["--train", "epochz=3"], "unknown config key 'epochz'"),
    ("compare-train-value", C + ["--train", "batch_size=0"], "batch_size = 0: must be >= 1"),
    ("compare-representation", C + ["--representations", "spinor"], "unknown representation 'spinor'"),
]


def _files(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_size for p in root.rglob("*")} if root.exists() else {}


def _args(argv: list[str], world: dict[str, Path], case: Path) -> tuple[list[str], dict[str, str]]:
    subs = {**{k: str(v) for k, v in world.items()}, "OUT": str(case)}
    return [a.format(**subs) for a in argv], subs


@pytest.mark.slow
@pytest.mark.parametrize("argv, message", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_leaves_nothing(tmp_path, world, argv, message, capsys, monkeypatch):
    case = tmp_path / "case"
    case.mkdir()
    monkeypatch.chdir(tmp_path)
    args, subs = _args(argv, world, case)
    before, shared = _files(case), _files(world["WORLD"])
    code, _, err = run_cli(args, capsys)
    assert_one_line_error(code, err, args[0], message.format(**subs))
    assert _files(case) == before, "left files behind"
    assert _files(world["WORLD"]) == shared, "changed the shared dataset or checkpoint"


@pytest.mark.slow
@pytest.mark.parametrize("case_id", first_per_command([(c[0], c[1]) for c in CASES]))
def test_bad_input_as_a_process(tmp_path, world, case_id):
    _, argv, message = next(c for c in CASES if c[0] == case_id)
    case = tmp_path / "case"
    case.mkdir()
    args, subs = _args(argv, world, case)
    code, _, err = run_cli_process(args, tmp_path)
    assert_one_line_error(code, err, args[0], message.format(**subs))
    assert _files(case) == {}


@pytest.mark.slow
def test_a_run_whose_steps_are_mostly_non_finite_stops_with_one_line(tmp_path, world, capsys, monkeypatch):
    """Issue 24.5: ``--lr 1e30`` made 9 of 10 steps non-finite, then said "done" with exit 0."""
    monkeypatch.chdir(tmp_path)
    args, _ = _args(T + ["--lr", "1e30", "--batch-size", "1", "--val-split", ""], world, tmp_path)
    code, out, err = run_cli(args, capsys)
    assert code == 2, err
    assert "done" not in out
    last = err.strip().splitlines()[-1]
    assert last.startswith("sarr-viz train: error: ") and "had a non-finite loss or gradient" in last, last
    assert "Lower lr (now 1e+30)" in last


def _without(monkeypatch: pytest.MonkeyPatch, module: str) -> None:
    """Make ``import MODULE`` fail as where it is not installed (a finder that refuses it, the
    loaded copy hidden), and forget the project's modules that hold it."""
    import sys

    class Refuse:
        @staticmethod
        def find_spec(name, path=None, target=None):
            if name == module or name.startswith(module + "."):
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    monkeypatch.setattr(sys, "meta_path", [Refuse(), *sys.meta_path])
    for name in [m for m in sys.modules if m == module or m.startswith((module + ".", "sarr_viz.train"))
                 or m in ("sarr_viz.cli.compare", "sarr_viz.cli.train", "sarr_viz.cli.predict")]:
        monkeypatch.delitem(sys.modules, name)


@pytest.mark.parametrize("argv", [["train", "--dataset", "ds"], ["predict", "-c", "x.pt", "--out", "p.csv"], ["compare", "--out", "c"]],
                         ids=["train", "predict", "compare"])
def test_without_torch_the_commands_say_how_to_get_it(argv, tmp_path, capsys, monkeypatch):
    """Issue 24.1: plain `setup.sh` used to install no torch, and these ended in ModuleNotFoundError."""
    monkeypatch.chdir(tmp_path)
    _without(monkeypatch, "torch")
    code, _, err = run_cli(argv, capsys)
    assert_one_line_error(code, err, argv[0], "needs PyTorch, which is not installed: run `bash scripts/setup.sh`")


def test_train_help_needs_no_torch(capsys, monkeypatch):
    _without(monkeypatch, "torch")
    code, out, _ = run_cli(["train", "--help"], capsys)
    assert code == 0 and "--representation" in out
