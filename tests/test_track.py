"""``sarr-viz track``: the same symmetric copy over a sequence (issue 21.1)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz.analysis import NAMED_GROUPS
from sarr_viz.cli import main
from sarr_viz.evaluate import evaluate
from sarr_viz.groups import group_distance, nearest_member
from sarr_viz.io.bop import PoseTable, read_results, write_results
from sarr_viz.mapping import ClassMap, resolve_object_class
from sarr_viz.metrics import average_recall, rotation_error_deg
from sarr_viz.symmetry import ALL_CLASSES
from sarr_viz.track import FLIP_DG_DEG, count_flips, link_tracks, track_table

from .conftest import REFERENCE

VIDAL = REFERENCE / "predictions" / "vidal-sensors18_tless-test.csv"
SHIPPED = [f"group:{g}" for g in NAMED_GROUPS] + list(ALL_CLASSES)


def _random_members(cls, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` random elements of the class's group (continuous axes: random turns)."""
    els = cls.group().sample(n_continuous=360)
    return els[rng.integers(0, len(els), n)]


def _crossing(n_frames: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two instances of one object crossing (x from -150 to 150 and back, 30 mm apart in y):
    ``(im_id, instance, t)`` rows, two per frame, the instances' file order swapped on odd frames."""
    x = np.linspace(-150.0, 150.0, n_frames)
    im, inst, t = [], [], []
    for k in range(n_frames):
        rows = [(0, [x[k], 0.0, 700.0]), (1, [-x[k], 30.0, 700.0])]
        for i, tt in rows[:: (-1 if k % 2 else 1)]:
            im.append(k)
            inst.append(i)
            t.append(tt)
    return np.array(im), np.array(inst), np.array(t)


def _sequence(spec: str, seed: int = 0):
    """Truth (smooth, 3 deg per frame) and predictions (truth @ random member @ 1 deg noise) of
    two crossing instances of obj 1, with the class map."""
    rng = np.random.default_rng(seed)
    cls = resolve_object_class(spec, prefer="group")
    im, inst, t = _crossing()
    start = Rotation.random(2, random_state=seed).as_matrix()
    w = Rotation.random(2, random_state=seed + 1).as_rotvec()
    w *= np.radians(3.0) / np.linalg.norm(w, axis=1, keepdims=True)
    truth = start[inst] @ Rotation.from_rotvec(w[inst] * im[:, None]).as_matrix()
    noise = Rotation.from_rotvec(rng.normal(scale=np.radians(1.0) / np.sqrt(3), size=(len(im), 3))).as_matrix()
    pred = truth @ _random_members(cls, len(im), rng) @ noise
    n = len(im)
    table = PoseTable(scene_id=np.ones(n, int), im_id=im, obj_id=np.ones(n, int), R=pred, score=np.ones(n), t=t)
    return table, truth, inst, ClassMap({1: cls}, None, spec)


@pytest.mark.parametrize("spec", SHIPPED)
def test_tracked_copies_look_the_same_never_flip_and_score_the_same(spec):
    table, truth, inst, cmap = _sequence(spec)
    out, links, report = track_table(table, cmap, motion="none")
    cls = cmap(1)
    group = cls.group()
    # Nothing changes visually: d_G 0 to the input on every row.
    assert np.degrees(group_distance(out.R, table.R, group)).max() < 1e-6
    # The two crossing instances keep their own tracks.
    assert links.n_tracks == 2
    linked = links.prev >= 0
    assert (inst[linked] == inst[links.prev[linked]]).all()
    # The raw change between consecutive outputs is their d_G: no flips are left.
    raw = rotation_error_deg(out.R[linked], out.R[links.prev[linked]])
    dg = np.degrees(group_distance(table.R[linked], table.R[links.prev[linked]], group))
    np.testing.assert_allclose(raw, dg, atol=1e-6)
    assert raw.max() < FLIP_DG_DEG
    assert report.flips_after == 0 and not count_flips(out.R, links, [cls] * len(out)).any()
    if group.order > 1:  # random members: the input flips
        assert report.flips_before > 0
    # The same AR_S against the truth.
    for R in (table.R, out.R):
        np.testing.assert_allclose(
            average_recall(np.degrees(group_distance(R, truth, group))),
            average_recall(np.degrees(group_distance(table.R, truth, group))),
        )


def test_first_pose_of_a_track_is_canonic_or_nearest_identity():
    from sarr_viz.mapping import has_valid_fold
    from sarr_viz.sarr import canonicalize

    for spec in ("tless:II", "tless:IV", "group:T", "CUBE"):
        table, _, _, cmap = _sequence(spec, seed=3)
        out, links, _ = track_table(table, cmap, motion="none")
        first = np.flatnonzero(links.depth == 0)
        cls = cmap(1)
        if has_valid_fold(cls):
            np.testing.assert_allclose(out.R[first], canonicalize(table.R[first], cls), atol=1e-9)
        else:  # the member nearest the identity, by brute force over the (finite) group
            members = table.R[first][:, None] @ cls.group().elements[None]
            np.testing.assert_allclose(rotation_error_deg(out.R[first], np.eye(3)), rotation_error_deg(members, np.eye(3)).min(1), atol=1e-6)
            assert np.degrees(group_distance(out.R[first], table.R[first], cls.group())).max() < 1e-6


def _static_scene(n_frames: int = 12, seed: int = 5):
    """A static scene of 5 objects (two instances of obj 1, 80 mm apart) seen by a camera that
    turns 40 deg per frame about the scene centre: translations in the camera frame."""
    rng = np.random.default_rng(seed)
    world = np.array([[150, 0, 0], [150, 80, 0], [-90, 60, 10], [40, -100, 0], [-30, -60, 40]], dtype=float)
    obj = np.array([1, 1, 2, 3, 4])
    rows = []
    for k in range(n_frames):
        cam = Rotation.from_rotvec([0.2, 0.3, np.radians(40.0) * k]).as_matrix()
        t = world @ cam.T + [0.0, 0.0, 700.0]
        for i in rng.permutation(len(obj)):
            rows.append((k, obj[i], i, t[i]))
    im, o, inst, t = (np.array(v) for v in zip(*rows))
    n = len(im)
    R = Rotation.random(n, random_state=seed).as_matrix()
    return PoseTable(scene_id=np.ones(n, int), im_id=im, obj_id=o, R=R, t=np.stack(t)), inst


def test_camera_motion_keeps_instances_apart_where_nearest_translation_swaps_them():
    table, inst = _static_scene()
    good = link_tracks(table, 150.0, motion="camera")
    linked = good.prev >= 0
    assert good.n_tracks == 5 and (inst[linked] == inst[good.prev[linked]]).all()
    naive = link_tracks(table, 150.0, motion="none")
    ok = naive.prev >= 0
    assert not (inst[ok] == inst[naive.prev[ok]]).all()  # the camera moves more than the instances' gap


def _write(tmp_path, table, name="pred.csv"):
    p = tmp_path / name
    write_results(p, table)
    return p


def test_cli_writes_tracked_csv_and_prints_flips_per_object(tmp_path, capsys):
    table, _, _, _ = _sequence("tless:II", seed=1)
    src = _write(tmp_path, table)
    out = tmp_path / "out.csv"
    assert main(["track", str(src), "--kappa", "tless:II", "--out", str(out), "--motion", "none", "--track-ids"]) == 0
    text = capsys.readouterr().out
    assert "obj 1 (tless:II): 60 rows, 2 tracks, 58 links;" in text and "flips removed" in text
    got = read_results(out)
    assert got.columns[-1] == "track" and sorted(set(got.extra["track"])) == ["0", "1"]
    np.testing.assert_array_equal(got.t, table.t)
    assert np.degrees(group_distance(got.R, table.R, ALL_CLASSES["tless:II"].group())).max() < 1e-6
    assert main(["track", str(src), "--group", "D2", "--out", str(out), "--motion", "none"]) == 0
    assert "obj 1 (group:D2)" in capsys.readouterr().out


def test_cli_bad_input_one_line_exit_2_never_clobbers(tmp_path, capsys):
    table, _, _, _ = _sequence("tless:II")
    R = table.R.copy()
    R[4] = -R[4]  # det -1, line 6
    src = _write(tmp_path, table.replace(R=R))
    out = tmp_path / "out.csv"
    out.write_text("precious")
    assert main(["track", str(src), "--kappa", "II", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{src}:6: R is not a rotation matrix" in err and "--lenient" in err and err.count("\n") == 1
    assert out.read_text() == "precious"
    bad = _write(tmp_path, table.replace(obj_id=np.full(len(table), 99)), "bad.csv")
    assert main(["track", str(bad), "--dataset", "tless", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2: unknown obj_id 99" in err and err.count("\n") == 1
    assert main(["track", str(src), "--kappa", "II", "--out", str(out), "--max-distance", "0"]) == 2
    assert "--max-distance must be positive" in capsys.readouterr().err
    assert out.read_text() == "precious"
    assert main(["track", str(src), "--kappa", "II", "--out", str(out), "--lenient"]) == 0
    captured = capsys.readouterr()
    assert "1 rows are not rotations" in captured.err
    assert np.isnan(read_results(out).R[4]).all()


def test_vidal_tless_flips_removed_and_ar_s_unchanged(reference_dir, tmp_path, capsys):
    """The counts reported in docs/eval.md ("Flips between symmetric copies")."""
    out = tmp_path / "tracked.csv"
    assert main(["track", str(VIDAL), "--dataset", "tless", "--out", str(out)]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert summary.endswith("6423 rows in 388 tracks (linked within 150 mm); 542 flips removed (542 before, 0 after)")
    raw, tracked = read_results(VIDAL), read_results(out)
    cmap = ClassMap.from_args(dataset="tless")
    for oid in np.unique(raw.obj_id).tolist():
        sel = raw.obj_id == oid
        # The file's R has 6 digits (off SO(3) by ~1e-6, re-orthonormalised as map does).
        assert np.degrees(group_distance(tracked.R[sel], raw.R[sel], cmap(oid).group())).max() < 1e-3
    gt = reference_dir / "gt_tless-test.csv"
    targets = reference_dir / "test_targets_bop19.json"
    for task in ("siso", "vivo"):
        a = evaluate(gt, raw, "tless", task=task, targets=targets).tasks[task]
        b = evaluate(gt, tracked, "tless", task=task, targets=targets).tasks[task]
        assert a.ar_s == pytest.approx(b.ar_s, abs=1e-9) and a.ar_s > 0


@pytest.mark.parametrize("spec", ["group:C5", "group:D3", "group:T", "group:O", "group:I", "group:Cinf", "group:Dinf", "group:SO3", "1,2,1"])
def test_nearest_member_is_in_the_class_and_as_near_as_d_g_says(spec):
    group = resolve_object_class(spec, prefer="group").group()
    R = Rotation.random(500, random_state=1).as_matrix()
    ref = Rotation.random(500, random_state=2).as_matrix()
    out = nearest_member(R, ref, group)
    assert np.degrees(group_distance(out, R, group)).max() < 1e-6
    np.testing.assert_allclose(rotation_error_deg(out, ref), np.degrees(group_distance(ref, R, group)), atol=1e-6)
    # Independently of d_G: no member of the class (all of a finite group, 1,800 turns of an
    # axis) is nearer ref, also where ref is half a member's turn from R (ties).
    members = group.sample(n_continuous=1800)
    g = members[np.random.default_rng(3).integers(0, len(members), 50)]
    for r in (ref[:50], R[:50] @ Rotation.from_rotvec(Rotation.from_matrix(g).as_rotvec() / 2).as_matrix()):
        best = rotation_error_deg(r[:, None], R[:50, None] @ members[None]).min(1)
        assert (rotation_error_deg(nearest_member(R[:50], r, group), r) <= best + 1e-6).all()
    R[3] = np.nan
    assert np.isnan(nearest_member(R, ref, group)[3]).all() and np.isfinite(nearest_member(R, ref, group)[4]).all()


def _gids(fig) -> dict[str, object]:
    return {a.get_gid(): a for ax in fig.axes for a in [*ax.collections, *ax.lines] if a.get_gid()}


def test_plot_so3_track_draws_raw_and_tracked_paths_headless(tmp_path, capsys):
    from sarr_viz.plot.so3 import track_figure
    from sarr_viz.track import track_path

    table, _, _, _ = _sequence("tless:II", seed=2)
    src = _write(tmp_path, table)
    cmap = ClassMap.from_args(kappa="tless:II")
    path = track_path(read_results(src), cmap, 1, 1, motion="camera")
    assert path.n_tracks == 2 and path.flips.sum() > 0 and not path.tracked_flips.any()
    fig = track_figure(src, cmap, 1, 1, axis="x", size="10x6", dpi=40)
    g = _gids(fig)
    assert {"track-raw-path", "track-tracked-path", "track-raw-points", "track-tracked-points", "track-flips", "change-raw-0", "change-tracked-1"} <= set(g)
    assert len(g["track-flips"].get_offsets()) == path.flips.sum()  # one red ring per raw flip
    # Paths are drawn along the shortest way: no segment jumps across the map (the seam is broken).
    for which in ("raw", "tracked"):
        segs = g[f"track-{which}-path"].get_segments()
        assert len(segs) > 0 and max(abs(s[1, 0] - s[0, 0]) for s in segs) < np.pi
    np.testing.assert_allclose(g["change-tracked-0"].get_ydata().max(), np.nanmax(path.tracked_change_deg[path.track == 0]))
    out = tmp_path / "t.png"
    argv = ["plot", "so3", "--track", str(src), "--kappa", "tless:II", "--scene", "1", "--obj", "1", "--axis", "x", "--size", "8x5", "--dpi", "40", "--out", str(out)]
    assert main(argv) == 0
    first = out.read_bytes()
    assert main(argv) == 0 and out.read_bytes() == first  # deterministic
    capsys.readouterr()
    for bad, text in ((["--scene", "7"], "no scene 7; scenes: 1"), (["--obj", "3"], "no obj_id 3 in scene 1; objects there: 1")):
        args = [a for a in argv]
        i = args.index(bad[0])
        args[i + 1] = bad[1]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert text in err and err.count("\n") == 1
    assert main(["plot", "so3", "--track", str(src), "--kappa", "II", "--obj", "1", "--out", str(out)]) == 2
    assert "--track needs --scene N and one --obj K" in capsys.readouterr().err


def test_a_missing_translation_does_not_spoil_the_others_links():
    """A row without a translation (an empty ``t``) is left out of the assignment, and the
    others are paired as they would be without it (minimum total distance)."""
    from scipy.optimize import linear_sum_assignment

    from sarr_viz.track import _link_frame

    rng = np.random.default_rng(0)
    for _ in range(300):
        k, m = rng.integers(2, 6, size=2)
        t_now, t_last = rng.uniform(0.0, 300.0, (k, 3)), rng.uniform(0.0, 300.0, (m, 3))
        missing = rng.integers(k)
        t_now[missing] = np.nan
        got = _link_frame(t_now, t_last, 1e9)
        assert got[missing] == -1
        keep = np.delete(np.arange(k), missing)
        d = np.linalg.norm(t_now[keep, None] - t_last[None], axis=-1)
        r, c = linear_sum_assignment(d)
        cost = sum(np.linalg.norm(t_now[i] - t_last[j]) for i, j in enumerate(got) if j >= 0)
        assert cost == pytest.approx(d[r, c].sum(), abs=1e-6)
        # --max-distance inf links every instance, the one without a translation included.
        assert (_link_frame(t_now, t_last, np.inf) >= 0).sum() == min(k, m)


def test_a_file_without_translations_says_why_nothing_links(tmp_path, capsys):
    table, _, _, _ = _sequence("tless:II")
    src = _write(tmp_path, table.replace(t=np.full((len(table), 3), np.nan)))
    out = tmp_path / "out.csv"
    assert main(["track", str(src), "--kappa", "II", "--out", str(out)]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert "60 rows in 60 tracks" in summary and "60 rows without a translation start their own tracks (--max-distance inf" in summary
    assert main(["track", str(src), "--kappa", "II", "--out", str(out), "--max-distance", "inf"]) == 0
    summary = capsys.readouterr().out.strip().splitlines()[-1]
    assert "in 2 tracks" in summary and "without a translation" not in summary


def test_a_jump_starts_a_new_track_and_a_missed_frame_does_not():
    """obj 1 moves 10 mm per frame, then jumps 1 m (a new track, canonic again); obj 2 is not
    seen in frames 3-5 and comes back near where it was (the same track)."""
    im = np.r_[np.arange(10), 0, 1, 2, 6, 7]
    obj = np.r_[np.ones(10, int), np.full(5, 2)]
    x = np.r_[10.0 * np.arange(7), 1000.0 + 10.0 * np.arange(3), 0.0, 5.0, 10.0, 15.0, 20.0]
    t = np.stack([x, np.where(obj == 2, 300.0, 0.0), np.full(len(x), 700.0)], axis=1)
    n = len(im)
    cls = resolve_object_class("tless:II")
    R = Rotation.random(n, random_state=4).as_matrix()
    table = PoseTable(scene_id=np.ones(n, int), im_id=im, obj_id=obj, R=R, t=t)
    out, links, _ = track_table(table, ClassMap({1: cls, 2: cls}, None, "II"), motion="none")
    assert links.n_tracks == 3
    np.testing.assert_array_equal(links.depth, [0, 1, 2, 3, 4, 5, 6, 0, 1, 2, 0, 1, 2, 3, 4])
    np.testing.assert_array_equal(links.prev[10:], [-1, 10, 11, 12, 13])
    from sarr_viz.sarr import canonicalize

    np.testing.assert_allclose(out.R[[0, 7, 10]], canonicalize(R[[0, 7, 10]], cls), atol=1e-9)


def test_instances_of_different_objects_never_link_even_at_max_distance_inf():
    n = 6
    t = np.tile([0.0, 0.0, 700.0], (n, 1))
    obj = np.array([1, 2, 1, 2, 2, 2])  # frame 2 has obj 2 twice: one continues, one starts
    table = PoseTable(scene_id=np.ones(n, int), im_id=np.array([0, 1, 2, 2, 2, 3]), obj_id=obj, R=np.tile(np.eye(3), (n, 1, 1)), t=t)
    for motion in ("none", "camera"):
        links = link_tracks(table, np.inf, motion=motion)
        linked = links.prev >= 0
        assert (obj[linked] == obj[links.prev[linked]]).all()
        np.testing.assert_array_equal(links.prev, [-1, -1, 0, 1, -1, 3])
