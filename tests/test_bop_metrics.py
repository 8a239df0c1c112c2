"""BOP's errors (sarr_viz.bop_metrics) and scores (sarr_viz.bop_eval) against the BOP toolkit.

The toolkit (``../shared/reference/bop_toolkit_lib``, MIT) is imported as the oracle; where it is
absent the conformance tests skip with the reason.  Objects: the shipped solids and glyphs
(cube O, cylinder Dinf, D6 prism, tetrahedron T, the class II glyph, an asymmetric C1 glyph),
also moved off the origin (symmetries with translation parts).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz.bop_eval import bop_match, evaluate_bop, load_bop
from sarr_viz.bop_metrics import VSD_TAUS, SymmetrySet, mspd, mssd, vsd
from sarr_viz.datasets import ObjectSpec, RenderConfig, group_glyph, render_dataset
from sarr_viz.errors import InputError
from sarr_viz.geometry import entry_for_mesh
from sarr_viz.groups import axis_angle_rotation
from sarr_viz.io.bop import PoseTable, write_results
from sarr_viz.io.bop_dataset import read_split
from sarr_viz.mapping import resolve_object_class
from sarr_viz.render import get_renderer

REF = Path(__file__).resolve().parents[2] / "shared" / "reference"
SPECS = ["group:O", "group:Dinf", "group:D6", "group:T", "II", "group:C1"]
K = np.array([[240.0, 0.0, 63.5], [0.0, 240.0, 63.5], [0.0, 0.0, 1.0]])


def _toolkit():
    if not (REF / "bop_toolkit_lib" / "pose_error.py").is_file():
        pytest.skip(f"the BOP toolkit is not at {REF}/bop_toolkit_lib (the conformance oracle)")
    if str(REF) not in sys.path:
        sys.path.insert(0, str(REF))
    from bop_toolkit_lib import misc, pose_error, pose_matching, score

    return misc, pose_error, pose_matching, score


def _object(spec: str, centre=(0.0, 0.0, 0.0)):
    """The mesh's vertices and models_info entry (symmetries about ``centre``, mesh moved there)."""
    mesh = group_glyph(spec).copy()
    mesh.apply_translation(centre)
    entry = entry_for_mesh(mesh, resolve_object_class(spec).group(), np.asarray(centre, float))
    return np.asarray(mesh.vertices, np.float64), json.loads(json.dumps(entry))


def _noisy_poses(n: int, seed: int, sigma_rad: float = 0.15):
    rng = np.random.default_rng(seed)
    Rg = Rotation.random(n, random_state=seed).as_matrix()
    tg = np.c_[rng.normal(0, 20, (n, 2)), rng.uniform(300, 500, n)]
    Re = Rotation.from_rotvec(rng.normal(0, sigma_rad, (n, 3))).as_matrix() @ Rg
    te = tg + rng.normal(0, 4, (n, 3))
    return Re, te, Rg, tg


def _reference_errors(pose_error, misc, entry, pts, poses):
    syms = misc.get_symmetry_transformations(entry, 0.01)
    Re, te, Rg, tg = poses
    a = [pose_error.mssd(Re[i], te[i][:, None], Rg[i], tg[i][:, None], pts, syms) for i in range(len(Re))]
    b = [pose_error.mspd(Re[i], te[i][:, None], Rg[i], tg[i][:, None], K, pts, syms) for i in range(len(Re))]
    return np.array(a), np.array(b)


def _dense_minimum(entry, pts, poses, n=1024):
    """MSSD and MSPD by brute force about the continuous axis: ``n`` angles, then ``n`` more
    within a step of the best (an oracle independent of both implementations; above the
    exact minimum by less than ``r (2 pi / n) / n``)."""
    (axis_entry,) = entry["symmetries_continuous"]
    u, o = np.asarray(axis_entry["axis"], float), np.asarray(axis_entry["offset"], float)
    turns = np.stack([np.eye(3)] + [np.asarray(m, float).reshape(4, 4)[:3, :3] for m in entry.get("symmetries_discrete", [])])
    Re, te, Rg, tg = poses

    def proj(P):
        q = P @ K.T
        return q[..., :2] / q[..., 2:3]

    def errors(i, phi):
        Rs = np.einsum("aij,bjk->abik", axis_angle_rotation(np.broadcast_to(u, (len(phi), 3)), phi), turns)
        est = pts @ Re[i].T + te[i]
        gt = np.einsum("ij,absjk,nk->absni", Rg[i], Rs[:, :, None], pts - o)[:, :, 0] + Rg[i] @ o + tg[i]
        d3 = np.linalg.norm(gt - est, axis=-1).max(axis=-1).min(axis=-1)  # (angles,)
        d2 = np.linalg.norm(proj(gt) - proj(est), axis=-1).max(axis=-1).min(axis=-1)
        return d3, d2

    h = 2 * np.pi / n
    out = []
    for i in range(len(Re)):
        coarse = errors(i, np.arange(n) * h)
        row = []
        for c in coarse:
            k = int(np.argmin(c))
            fine = errors(i, k * h + np.linspace(-h, h, n))
            row.append(min(c.min(), fine[len(row)].min()))
        out.append(row)
    return np.array(out).T


@pytest.mark.may_skip
@pytest.mark.parametrize("spec", SPECS)
@pytest.mark.parametrize("centre", [(0.0, 0.0, 0.0), (7.0, -3.0, 11.0)])
def test_mssd_mspd_match_the_toolkit(spec, centre):
    """Discrete groups: equal to the toolkit within 1e-6 relative.  A continuous axis: never
    above the toolkit's discretised value (which is up to ~2 % above the exact minimum for
    these objects and poses), and within 1e-3 relative of a 20000-angle brute force."""
    misc, pose_error, _, _ = _toolkit()
    pts, entry = _object(spec, centre)
    sym = SymmetrySet.from_bop(entry)
    poses = _noisy_poses(16, seed=len(spec))
    ours = mssd(*poses, pts, sym), mspd(*poses[:4], K, pts, sym)
    ref = _reference_errors(pose_error, misc, entry, pts, poses)
    dense = _dense_minimum(entry, pts, poses) if sym.axis is not None else ref
    for got, want, fine in zip(ours, ref, dense):
        assert np.all(want > 0)
        if sym.axis is None:
            assert np.abs((got - want) / want).max() < 1e-6, spec
        else:
            assert np.all(got <= want * (1 + 1e-9)), spec
            rel = (got - fine) / fine
            assert rel.max() < 1e-9 and rel.min() > -1e-3, (spec, rel.min(), rel.max())


@pytest.mark.may_skip
def test_cylinder_turned_about_its_axis_has_mssd_zero():
    """Any turn about the continuous axis: MSSD 0 (the toolkit's 315 steps leave up to half a step)."""
    misc, pose_error, _, _ = _toolkit()
    pts, entry = _object("group:Dinf")
    sym = SymmetrySet.from_bop(entry)
    assert sym.axis is not None
    n = 64
    rng = np.random.default_rng(3)
    theta = np.r_[rng.uniform(-np.pi, np.pi, n - 1), np.pi / 315]  # the last one: half the toolkit's step
    Rg = Rotation.random(n, random_state=4).as_matrix()
    tg = np.tile([5.0, -8.0, 400.0], (n, 1))
    Re = Rg @ axis_angle_rotation(np.broadcast_to(sym.axis, (n, 3)), theta)
    got = mssd(Re, tg, Rg, tg, pts, sym)
    diameter = float(entry["diameter"])
    assert got.max() < 1e-6 * diameter
    assert mspd(Re, tg, Rg, tg, K, pts, sym).max() < 1e-6
    ref = pose_error.mssd(Re[-1], tg[-1][:, None], Rg[-1], tg[-1][:, None], pts, misc.get_symmetry_transformations(entry, 0.01))
    assert ref > 1e-3 * diameter  # the discretised minimum is not 0 there


def test_so3_mssd_is_the_distance_of_the_centres():
    """A sphere (SO3 about c): MSSD = |R_e c + t_e - R_g c - t_g| for any rotations."""
    from sarr_viz.groups import named_group

    c = np.array([3.0, 1.0, -2.0])
    rng = np.random.default_rng(5)
    pts = c + rng.normal(size=(200, 3)) * 30.0
    sym = SymmetrySet.from_group(named_group("SO3"), c)
    Re, te, Rg, tg = _noisy_poses(20, seed=6, sigma_rad=2.0)
    want = np.linalg.norm(Re @ c + te - Rg @ c - tg, axis=1)
    np.testing.assert_allclose(mssd(Re, te, Rg, tg, pts, sym), want, rtol=1e-12)


def test_bad_shapes_and_missing_poses():
    pts, entry = _object("group:C1")
    sym = SymmetrySet.from_bop(entry)
    with pytest.raises(ValueError, match="shape"):
        mssd(np.eye(3), np.zeros(3), np.eye(3), np.zeros(2), pts, sym)
    Re, te, Rg, tg = _noisy_poses(3, seed=1)
    Re[1] = np.nan
    e = mssd(Re, te, Rg, tg, pts, sym)
    assert np.isnan(e[1]) and np.isfinite(e[[0, 2]]).all()


def test_greedy_matching_differs_from_the_assignment():
    """BOP: the higher-scored estimate takes its best instance even where a minimum-cost
    assignment would give both instances a match; over the threshold nothing is matched."""
    # Estimate 0 (rank 0): errors 0.1 to gt 0, 0.2 to gt 1; estimate 1 (rank 1): 0.15 to gt 0, 0.9 to gt 1.
    pair_gt = np.array([0, 1, 0, 1])
    pair_pred = np.array([0, 0, 1, 1])
    rank = np.array([0, 0, 1, 1])
    err = np.array([[0.1], [0.2], [0.15], [0.9]])
    m = bop_match(pair_gt, pair_pred, rank, np.repeat(err, 2, axis=1), np.array([0.5, 1.0]), 2)
    assert m[:, 0].tolist() == [True, False]  # estimate 1 is 0.9 from gt 1: over 0.5
    assert m[:, 1].tolist() == [True, True]


# --------------------------------------------------------------------------------------
# A rendered dataset: VSD and whole-file scores


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    out = tmp_path_factory.mktemp("bopds") / "solids"
    cfg = RenderConfig(objects=[ObjectSpec(s) for s in SPECS], space="random", n=6, size=96, occluders=2, seed=1)
    render_dataset(out, cfg, progress=False, workers=1)
    split = read_split(out, "train")
    rng = np.random.default_rng(7)
    n = len(split)
    # Two estimates per instance: a noisy one and a worse one with a lower score.
    R = np.concatenate([Rotation.from_rotvec(rng.normal(0, s, (n, 3))).as_matrix() @ split.R for s in (0.08, 0.5)])
    t = np.concatenate([split.t + rng.normal(0, s, (n, 3)) for s in (2.0, 10.0)])
    score = np.r_[rng.uniform(0.5, 1.0, n), rng.uniform(0.0, 0.5, n)]
    pred = PoseTable(scene_id=np.tile(split.scene_id, 2), im_id=np.tile(split.im_id, 2), obj_id=np.tile(split.obj_id, 2),
                     R=R, score=score, t=t)
    path = out.parent / "pred.csv"
    write_results(path, pred)
    return out, path


class _Adapter:
    """The toolkit's renderer interface over ours (``render_object``)."""

    def __init__(self, data, width, height):
        self.data, self.ren = data, get_renderer(width, height)

    def render_object(self, obj_id, R, t, fx, fy, cx, cy):
        Kx = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
        return {"depth": self.ren.render_depth(self.data.mesh(int(obj_id)), R, np.asarray(t).reshape(3), Kx)}


@pytest.mark.may_skip
def test_vsd_equals_the_toolkit_with_the_same_renderer(rendered):
    misc, pose_error, _, _ = _toolkit()
    from sarr_viz.io.bop_dataset import image_path, read_depth

    root, pred_path = rendered
    data = load_bop(root, "train")
    s = data.split
    from sarr_viz.io.bop import read_results

    pred = read_results(pred_path)
    adapter = _Adapter(data, 96, 96)
    rows = np.arange(len(s))
    Ks = s.K[rows]
    assert np.allclose(Ks, Ks[0])
    cam = Ks[0][[0, 1, 0, 1], [0, 1, 2, 2]]  # fx, fy, cx, cy
    depth = np.stack([read_depth(image_path(s.scene_dir(i), "depth", int(s.im_id[i])), float(s.depth_scale[i])) for i in rows])
    d_est = np.stack([adapter.render_object(s.obj_id[i], pred.R[i], pred.t[i], *cam)["depth"] for i in rows])
    d_gt = np.stack([adapter.render_object(s.obj_id[i], s.R[i], s.t[i], *cam)["depth"] for i in rows])
    diam = np.array([float(data.models_info[int(o)]["diameter"]) for o in s.obj_id])
    ours = vsd(depth, d_est, d_gt, Ks[0], 15.0, diam)
    for i in rows:
        want = pose_error.vsd(pred.R[i], pred.t[i][:, None], s.R[i], s.t[i][:, None], depth[i], Ks[0], 15.0, list(VSD_TAUS),
                              True, diam[i], adapter, int(s.obj_id[i]), "step")
        np.testing.assert_allclose(ours[i], want, rtol=0, atol=1e-12)
    assert 0.0 < ours.mean() < 1.0


def _toolkit_ar(tk, data, pred, settings, n_top=-1):
    """AR by the toolkit's matching and scoring (pose_matching.match_poses_scene,
    score.calc_localization_scores) over ``settings``: ``(errors_of(q, g), threshold)`` pairs;
    ``n_top`` -1 (ViVo) or 1 (SiSo), as eval_calc_errors / eval_calc_scores take it."""
    _, _, pose_matching, score = tk
    s = data.split
    recalls = []
    for errors_of, th in settings:
        matches = []
        for sid in np.unique(s.scene_id).tolist():
            scene_gt, scene_info, valid, errs = {}, {}, {}, []
            in_scene = np.flatnonzero(s.scene_id == sid)
            for i in in_scene:
                im = int(s.im_id[i])
                scene_gt.setdefault(im, []).append({"obj_id": int(s.obj_id[i])})
                scene_info.setdefault(im, []).append({"visib_fract": 1.0})
                valid.setdefault(im, []).append(True)
            for q in np.flatnonzero(pred.scene_id == sid):
                im, oid = int(pred.im_id[q]), int(pred.obj_id[q])
                gts = [g for g in in_scene if s.im_id[g] == im and s.obj_id[g] == oid]
                # eval_calc_errors with n_top = -1: only the inst_count best-scored estimates of a key.
                same = [r for r in np.flatnonzero((pred.scene_id == sid) & (pred.im_id == im) & (pred.obj_id == oid))]
                if q not in sorted(same, key=lambda r: -pred.score[r])[: len(gts) if n_top == -1 else n_top]:
                    continue
                local = {j: [errors_of(q, g)] for j, g in enumerate(np.flatnonzero((s.scene_id == sid) & (s.im_id == im))) if g in gts}
                errs.append({"im_id": im, "obj_id": oid, "est_id": int(q), "score": float(pred.score[q]), "errors": local,
                             "gt_visib_fracts": {j: 1.0 for j in local}})
            matches += pose_matching.match_poses_scene(sid, scene_gt, scene_info, valid, errs, [th], n_top)
        sc = score.calc_localization_scores(np.unique(s.scene_id).tolist(), np.unique(s.obj_id).tolist(), matches, n_top,
                                            do_print=False)
        recalls.append([sc["recall"], *sc["obj_recalls"].values()])
    r = 100.0 * np.mean(recalls, axis=0)
    return float(r[0]), dict(zip(sorted(np.unique(s.obj_id).tolist()), r[1:].tolist()))


@pytest.fixture(scope="module")
def twins(rendered, tmp_path_factory):
    """The rendered dataset with a second instance of the object in every image (40 mm aside),
    and three estimates per key: crowded keys for the greedy matching."""
    import shutil

    from sarr_viz.io.bop_dataset import read_scene_gt, read_scene_gt_info, scene_dirs, write_scene_gt, write_scene_gt_info

    root, _ = rendered
    out = tmp_path_factory.mktemp("twins") / "solids"
    shutil.copytree(root, out)
    for scene in scene_dirs(out / "train"):
        gt, info = read_scene_gt(scene / "scene_gt.json"), read_scene_gt_info(scene / "scene_gt_info.json")
        write_scene_gt(scene / "scene_gt.json", {im: g + [{**g[0], "t": np.asarray(g[0]["t"]) + [40.0, 0, 0]}] for im, g in gt.items()})
        write_scene_gt_info(scene / "scene_gt_info.json", {im: v + v for im, v in info.items()})
    split = read_split(out, "train")
    rng = np.random.default_rng(8)
    rows = np.r_[np.arange(len(split)), rng.integers(0, len(split), len(split) // 2)]
    R = Rotation.from_rotvec(rng.normal(0, 0.2, (len(rows), 3))).as_matrix() @ split.R[rows]
    t = split.t[rows] + rng.normal(0, 6.0, (len(rows), 3))
    pred = PoseTable(scene_id=split.scene_id[rows], im_id=split.im_id[rows], obj_id=split.obj_id[rows], R=R,
                     score=rng.uniform(0, 1, len(rows)), t=t)
    path = out.parent / "pred.csv"
    write_results(path, pred)
    return out, path


@pytest.mark.may_skip
@pytest.mark.parametrize("which", ["rendered", "twins"])
def test_whole_file_scores_match_the_toolkits_scoring(which, request):
    """AR_VSD, AR_MSSD and AR_MSPD of a file within 0.1 of the toolkit's errors matched and
    scored by its own functions (one instance and two estimates per key; two instances and
    one to three estimates per key); AR_BOP is the mean of the three."""
    tk = _toolkit()
    misc, pose_error, _, _ = tk
    root, pred_path = request.getfixturevalue(which)
    res = evaluate_bop(root, pred_path, split="train", task="vivo")
    data = load_bop(root, "train")
    from sarr_viz.io.bop import read_results
    from sarr_viz.io.bop_dataset import image_path, read_depth

    pred = read_results(pred_path)
    s = data.split
    syms = {o: misc.get_symmetry_transformations(e, 0.01) for o, e in ((o, _listed(data.models_info[o])) for o in data.models_info)}
    pts = {o: np.asarray(data.mesh(o).vertices) for o in data.models_info}

    def err(metric):
        def f(q, g):
            o = int(s.obj_id[g])
            if metric == "mssd":
                e = pose_error.mssd(pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None], pts[o], syms[o])
                return e / float(data.models_info[o]["diameter"])
            e = pose_error.mspd(pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None], s.K[g], pts[o], syms[o])
            return e * 640.0 / 96.0
        return f

    adapter = _Adapter(data, 96, 96)
    vsd_cache: dict = {}

    def vsd_of(tau_index):
        def f(q, g):
            if (q, g) not in vsd_cache:
                depth = read_depth(image_path(s.scene_dir(g), "depth", int(s.im_id[g])), float(s.depth_scale[g]))
                o = int(s.obj_id[g])
                vsd_cache[q, g] = pose_error.vsd(pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None], depth, s.K[g], 15.0,
                                                 list(VSD_TAUS), True, float(data.models_info[o]["diameter"]), adapter, o, "step")
            return vsd_cache[q, g][tau_index]
        return f

    sc = res.bop["vivo"]
    want = {
        "mssd": _toolkit_ar(tk, data, pred, [(err("mssd"), th) for th in np.arange(0.05, 0.51, 0.05)]),
        "mspd": _toolkit_ar(tk, data, pred, [(err("mspd"), th) for th in np.arange(5, 51, 5)]),
        "vsd": _toolkit_ar(tk, data, pred, [(vsd_of(k), th) for k in range(len(VSD_TAUS)) for th in np.arange(0.05, 0.51, 0.05)]),
    }
    continuous = {o for o in data.models_info if SymmetrySet.from_bop(data.models_info[o]).axis is not None}
    for m, (w, per_obj) in want.items():
        # Objects without a continuous axis: the same figures.  The cylinder: ours may only be
        # higher (its exact MSSD/MSPD are below the toolkit's discretised ones).
        for o, w_o in per_obj.items():
            got = sc.ar(m, sc.obj_id == o)
            if o in continuous and m != "vsd":
                assert w_o - 1e-9 <= got <= w_o + 2.0, (m, o, got, w_o)
            else:  # VSD: our atlas renders may flip an edge pixel against single renders
                assert got == pytest.approx(w_o, abs=0.1 if m == "vsd" else 1e-9), (m, o, got, w_o)
        assert abs(sc.ar(m) - w) <= (0.1 if which == "rendered" else 0.3), (m, sc.ar(m), w)
    assert sc.ar("bop") == pytest.approx(np.mean([sc.ar(m) for m in ("vsd", "mssd", "mspd")]))
    assert 0 < sc.ar("vsd") < 100 and 0 < sc.ar("mssd") < 100


def _listed(entry):
    """A read_models_info entry back in the JSON form the toolkit reads."""
    out = dict(entry)
    if "symmetries_discrete" in out:
        out["symmetries_discrete"] = [np.asarray(m).reshape(16).tolist() for m in out["symmetries_discrete"]]
    return out


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "sarr_viz", "eval", *map(str, args)], capture_output=True, text=True, timeout=600)


def test_eval_bop_cli_reports_and_writes_json(rendered, tmp_path):
    root, pred_path = rendered
    out = tmp_path / "o.json"
    r = _cli("--bop", root, "--split", "train", "--pred", pred_path, "--json", out, "--no-progress")
    assert r.returncode == 0, r.stderr
    assert "AR_BOP" in r.stdout and "AR_MSSD" in r.stdout
    d = json.loads(out.read_text())
    for task in ("siso", "vivo"):
        assert {"ar_bop", "ar_vsd", "ar_mssd", "ar_mspd", "ar_c", "ar_s"} <= set(d[task])
        assert {"ar_bop", "ar_c"} <= set(d[task]["per_object"]["2"])
        assert 0 < d[task]["ar_bop"] < 100


def test_eval_bop_names_missing_files(rendered, tmp_path):
    import shutil

    root, pred_path = rendered
    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    (broken / "models" / "obj_000003.ply").unlink()
    r = _cli("--bop", broken, "--split", "train", "--pred", pred_path)
    assert r.returncode == 2 and "obj_000003.ply" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    with pytest.raises(InputError, match="nope.json"):
        load_bop(broken, "train", models_info=tmp_path / "nope.json")
    (broken / "train" / "000002" / "scene_camera.json").unlink()
    r = _cli("--bop", broken, "--split", "train", "--pred", pred_path)
    assert r.returncode == 2 and "000002/scene_camera.json" in r.stderr
    r = _cli("--pred", pred_path)
    assert r.returncode == 2 and "--bop" in r.stderr


def test_render_dataset_then_eval_bop_scores_the_ground_truth_100(tmp_path):
    """The README's two commands on a fresh folder: the ground truth as predictions scores 100."""
    root = tmp_path / "d"
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "render-dataset", "--groups", "O,Dinf", "--classes", "II", "--n", "3",
                        "--out", str(root), "--no-progress", "--workers", "1"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = read_split(root, "train")
    pred = tmp_path / "p.csv"
    write_results(pred, PoseTable(scene_id=s.scene_id, im_id=s.im_id, obj_id=s.obj_id, R=s.R, score=np.ones(len(s)), t=s.t))
    out = tmp_path / "o.json"
    r = _cli("--bop", root, "--split", "train", "--pred", pred, "--json", out)
    assert r.returncode == 0, r.stderr
    d = json.loads(out.read_text())
    for task in ("siso", "vivo"):
        assert [d[task][k] for k in ("ar_bop", "ar_vsd", "ar_mssd", "ar_mspd")] == pytest.approx([100.0] * 4)


def test_depth_crops_in_one_pass_equal_single_renders():
    """render_depth_crops (one atlas pass, objects also partly outside their image) gives each
    mesh's depth inside its box as render_depth does: the same silhouette up to a few edge
    pixels, depth within 0.05 mm (the near and far planes span all meshes of the pass)."""
    from sarr_viz.render import projected_boxes, render_depth_crops

    mesh = group_glyph("group:Dinf")
    ren = get_renderer(96, 80)
    Kc = np.array([[200.0, 0.0, 47.5], [0.0, 210.0, 39.5], [0.0, 0.0, 1.0]])
    n = 24
    rng = np.random.default_rng(2)
    R = Rotation.random(n, random_state=2).as_matrix()
    t = np.c_[rng.normal(0, 35, (n, 2)), rng.uniform(250, 400, n)]
    boxes = projected_boxes(mesh.vertices, R, t, Kc, 96, 80, clip=False)
    crops = render_depth_crops([(mesh, R[i], t[i], Kc, boxes[i]) for i in range(n)])
    clipped = projected_boxes(mesh.vertices, R, t, Kc, 96, 80)
    assert (clipped != boxes).any()  # some leave the image
    flips = 0
    for i in range(n):
        full = ren.render_depth(mesh, R[i], t[i], Kc)
        x0, y0, x1, y1 = clipped[i]
        outside = full.copy()
        outside[y0:y1, x0:x1] = 0
        assert not outside.any()  # the box holds the whole render
        mine = crops[i][y0 - boxes[i, 1]:y1 - boxes[i, 1], x0 - boxes[i, 0]:x1 - boxes[i, 0]]
        ref = full[y0:y1, x0:x1]
        flips += int(((mine > 0) != (ref > 0)).sum())
        both = (mine > 0) & (ref > 0)
        assert np.abs(mine[both] - ref[both]).max() < 5e-2
    assert flips <= 3 * n


def test_plot_recall_bop_curve_passes_through_the_ar_points(rendered, tmp_path):
    """plot recall --bop: the curve at BOP's thresholds gives the recalls whose mean is AR_MSSD."""
    from sarr_viz.bop_metrics import MSSD_THRESHOLDS
    from sarr_viz.plot.recall import bop_recall_curves

    root, pred_path = rendered
    curves = bop_recall_curves(root, [pred_path], score="mssd", split="train", task="vivo")
    at = curves.recall("vivo", 0, np.asarray(MSSD_THRESHOLDS))
    assert 100.0 * at.mean() == pytest.approx(curves.ar["vivo"][0], abs=1e-9)
    assert np.all(np.diff(curves.recall("vivo", 0, np.linspace(0, 0.6, 61))) >= 0)
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "plot", "recall", "--bop", str(root), "--split", "train", "--pred", str(pred_path),
                        "--score", "vsd", "--out", str(tmp_path / "r.png")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "r.png").stat().st_size > 10_000
    r = subprocess.run([sys.executable, "-m", "sarr_viz", "plot", "recall", "--pred", str(pred_path), "--score", "mssd",
                        "--gt", str(pred_path), "--out", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "--bop" in r.stderr


@pytest.mark.parametrize("diameter", [0, -5.0, "nan", "inf"])
def test_a_diameter_that_is_not_positive_is_refused(rendered, tmp_path, diameter):
    """MSSD and VSD divide by the diameter: 0, negative or nan must not score (silently 0 %)."""
    import shutil

    root, pred_path = rendered
    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    info_path = broken / "models" / "models_info.json"
    info = json.loads(info_path.read_text())
    info["2"]["diameter"] = float(diameter) if isinstance(diameter, str) else diameter
    info_path.write_text(json.dumps(info))
    r = _cli("--bop", broken, "--split", "train", "--pred", pred_path, "--no-progress")
    assert r.returncode == 2, r.stdout + r.stderr
    assert "models_info.json: object 2" in r.stderr and "diameter" in r.stderr and len(r.stderr.strip().splitlines()) == 1



def test_vsd_of_a_split_with_two_image_sizes_equals_each_size_alone(tmp_path):
    """Scenes of different image sizes in one split: each instance's VSD as in its own dataset."""
    import shutil

    from sarr_viz.bop_eval import bop_scores

    roots = []
    for size, seed in ((64, 1), (96, 2)):
        root = tmp_path / f"s{size}"
        render_dataset(root, RenderConfig(objects=[ObjectSpec("group:O")], space="random", n=4, size=size, seed=seed),
                       progress=False, workers=1)
        roots.append(root)
    both = tmp_path / "both"
    shutil.copytree(roots[0], both)
    shutil.copytree(roots[1] / "train" / "000001", both / "train" / "000002")

    def by_gt(data, pred):
        _, (pairs, errs) = bop_scores(data, pred)
        return pairs.gt, errs["vsd"]

    preds, alone = [], []
    for k, root in enumerate(roots):
        data = load_bop(root, "train")
        d = data.split
        R = Rotation.from_rotvec(np.random.default_rng(k).normal(0, 0.1, (len(d), 3))).as_matrix() @ d.R
        preds.append(PoseTable(scene_id=d.scene_id + k, im_id=d.im_id, obj_id=d.obj_id, R=R, score=np.ones(len(d)), t=d.t + 2.0))
        gt, e = by_gt(data, PoseTable(scene_id=d.scene_id, im_id=d.im_id, obj_id=d.obj_id, R=R, score=np.ones(len(d)), t=d.t + 2.0))
        alone.append(e[np.argsort(gt)])
    joint = PoseTable(**{f: np.concatenate([getattr(p, f) for p in preds]) for f in ("scene_id", "im_id", "obj_id", "R", "score", "t")})
    data = load_bop(both, "train")
    gt, e = by_gt(data, joint)
    for k in (0, 1):
        mine = np.flatnonzero(data.split.scene_id[gt] == k + 1)
        got = e[mine][np.argsort(gt[mine])]
        np.testing.assert_allclose(got, alone[k], atol=1e-12)
        assert (got < 1).any()


def test_symmetries_without_a_common_fixed_point_are_refused(rendered, tmp_path):
    """One listed [R|t] moved 20 mm: not a point group; BOP would score that transform as
    listed, a least-squares centre would silently score another one: refused, as models-info does."""
    import shutil

    root, pred_path = rendered
    broken = tmp_path / "broken"
    shutil.copytree(root, broken)
    info_path = broken / "models" / "models_info.json"
    info = json.loads(info_path.read_text())
    oid = next(k for k, v in info.items() if v.get("symmetries_discrete"))
    info[oid]["symmetries_discrete"][0][3] += 20.0
    info_path.write_text(json.dumps(info))
    r = _cli("--bop", broken, "--split", "train", "--pred", pred_path, "--no-progress")
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"models_info.json: object {oid}" in r.stderr and "fixed point" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.may_skip
def test_siso_scores_match_the_toolkits_scoring_on_crowded_keys(twins):
    """SiSo (n_top = 1) on two instances per key: AR_MSSD and AR_MSPD of the objects without a
    continuous axis equal the toolkit's matching and scoring of its own errors."""
    tk = _toolkit()
    misc, pose_error, _, _ = tk
    root, pred_path = twins
    from sarr_viz.io.bop import read_results

    res = evaluate_bop(root, pred_path, split="train", task="siso")
    data = load_bop(root, "train")
    pred = read_results(pred_path)
    s = data.split
    discrete = [o for o in data.models_info if data.symmetry(o).axis is None and not data.symmetry(o).so3]
    syms = {o: misc.get_symmetry_transformations(_listed(data.models_info[o]), 0.01) for o in discrete}
    pts = {o: np.asarray(data.mesh(o).vertices) for o in discrete}

    def err(metric):
        def f(q, g):
            o = int(s.obj_id[g])
            if o not in syms:
                return np.inf
            args = (pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None])
            if metric == "mssd":
                return pose_error.mssd(*args, pts[o], syms[o]) / float(data.models_info[o]["diameter"])
            return pose_error.mspd(*args, s.K[g], pts[o], syms[o]) * 640.0 / 96.0
        return f

    sc = res.bop["siso"]
    for m, ths in (("mssd", np.arange(0.05, 0.51, 0.05)), ("mspd", np.arange(5, 51, 5))):
        _, per_obj = _toolkit_ar(tk, data, pred, [(err(m), th) for th in ths], n_top=1)
        for o in discrete:
            assert sc.ar(m, sc.obj_id == o) == pytest.approx(per_obj[o], abs=1e-9), (m, o)
        assert 0 < np.mean([per_obj[o] for o in discrete]) < 100


# --------------------------------------------------------------------------------------
# The explorer's predictions panel with BOP's errors (serve --pred P.csv --bop DIR)


@pytest.mark.may_skip
def test_predictions_panel_shows_bop_errors_of_each_match(rendered):
    """``--bop DIR``: the split is the ground truth; each instance's MSSD / MSPD is the
    toolkit's of that (instance, matched estimate) pair (discrete groups equal, the cylinder
    not above it), so is its VSD (same renderer), and the panel says them."""
    pytest.importorskip("viser")
    misc, pose_error, _, _ = _toolkit()
    from sarr_viz.app.predictions import load_prediction_set
    from sarr_viz.app.server import ExplorerServer
    from sarr_viz.io.bop import read_results

    root, pred_path = rendered
    ps = load_prediction_set(None, pred_path, bop=root, split="train", vsd=True)
    data = load_bop(root, "train")
    s, pred = data.split, read_results(pred_path)
    t = ps.task
    assert len(t) == len(s) and ps.bop is not None and ps.models == data.models_dir
    np.testing.assert_array_equal(t.gt_index, np.arange(len(s)))  # the split's rows, in order
    assert (t.pred_index >= 0).all()
    # The toolkit's errors of each match.
    for k in range(len(t)):
        g, q = int(t.gt_index[k]), int(t.pred_index[k])
        o = int(s.obj_id[g])
        entry = _listed(data.models_info[o])
        syms = misc.get_symmetry_transformations(entry, 0.01)
        pts = np.asarray(data.mesh(o).vertices)
        args = (pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None])
        want = (pose_error.mssd(*args, pts, syms), pose_error.mspd(*args, s.K[g], pts, syms))
        got = (ps.bop.mssd_mm[k], ps.bop.mspd_px[k])
        if entry.get("symmetries_continuous"):
            assert all(gv <= wv * (1 + 1e-9) + 1e-9 for gv, wv in zip(got, want)), (o, got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-6)
    # VSD at tau 0.2: the toolkit's vsd of the pair with our renderer (single renders; ours
    # come from one atlas pass, which may move an edge pixel).
    from sarr_viz.io.bop_dataset import image_path, read_depth

    adapter = _Adapter(data, 96, 96)
    for k in range(len(t)):
        g, q = int(t.gt_index[k]), int(t.pred_index[k])
        depth = read_depth(image_path(s.scene_dir(g), "depth", int(s.im_id[g])), float(s.depth_scale[g]))
        o = int(s.obj_id[g])
        want = pose_error.vsd(pred.R[q], pred.t[q][:, None], s.R[g], s.t[g][:, None], depth, s.K[g], 15.0, [0.2], True,
                              float(data.models_info[o]["diameter"]), adapter, o, "step")[0]
        assert ps.bop.vsd[k] == pytest.approx(want, abs=2e-3), (k, ps.bop.vsd[k], want)
    # The panel: the selected instance's e, d_G and BOP errors; the summary names the source.
    srv = ExplorerServer(port=0, environment_map=False, data_root=root.parent)
    try:
        sess = srv.headless_session()
        panel = srv.panel(sess)
        sess.show_prediction_set(ps)
        inst = sess.select_instance(3)
        k = int(ps.filtered("all")[3])
        text = panel.pred_note.content
        assert f"MSSD = **{ps.bop.mssd_mm[k]:.2f} mm**" in text and f"MSPD = **{ps.bop.mspd_px[k]:.2f} px**" in text
        assert f"VSD (τ 0.2) = **{ps.bop.vsd[k]:.3f}**" in text and f"{inst.error_deg:.2f}°" in text
        assert "BOP errors of each match (MSSD, MSPD, VSD)" in text and "split train" in text
    finally:
        srv.stop()


def test_predictions_panel_bop_options_are_checked(rendered, tmp_path):
    from sarr_viz.app.predictions import load_prediction_set
    from sarr_viz.app.server import serve_from_options

    root, pred_path = rendered
    ps = load_prediction_set(None, pred_path, bop=root, split="train")
    assert ps.bop is not None and ps.bop.vsd is None  # VSD only when asked
    assert "VSD" not in ps.instance(0).markdown() and "MSSD = " in ps.instance(0).markdown()
    for kwargs, msg in [
        (dict(gt=str(pred_path), pred=str(pred_path), bop=str(root)), "--gt and --bop exclude each other"),
        (dict(bop=str(root)), "--bop needs --pred"),
        (dict(gt=str(pred_path), pred=str(pred_path), dataset="tless", vsd=True), "--vsd needs --bop"),
    ]:
        with pytest.raises(InputError, match=msg):
            serve_from_options(port=0, block=False, **kwargs)
    with pytest.raises(InputError, match="split 'nope'|nope"):
        load_prediction_set(None, pred_path, bop=root, split="nope")
    pytest.importorskip("viser")
    srv = serve_from_options(port=0, block=False, pred=str(pred_path), bop=str(root), split="train")  # what serve --bop runs
    try:
        assert srv.preloaded.bop is not None and len(srv.preloaded) == len(ps) and srv.preloaded.models is not None
    finally:
        srv.stop()


def test_vsd_delta_overrides_the_datasets_and_is_checked(rendered, tmp_path, capsys):
    """``--vsd-delta MM``: VSD with that tolerance (a smaller delta hides more of the model
    behind the occluders, so AR_VSD changes; MSSD/MSPD do not); bad values are one line, exit 2."""
    from .conftest import run_cli

    root, pred_path = rendered
    out = tmp_path / "d.json"
    code, _, err = run_cli(["eval", "--bop", str(root), "--split", "train", "--pred", str(pred_path), "--task", "vivo",
                            "--vsd-delta", "0.01", "--json", str(out), "--no-progress"], capsys)
    assert code == 0, err
    got = json.loads(out.read_text())["vivo"]
    default = evaluate_bop(root, pred_path, split="train", task="vivo").bop["vivo"]
    assert load_bop(root, "train").vsd_delta == 15.0 and load_bop(root, "train", vsd_delta="0.01").vsd_delta == 0.01
    assert got["ar_vsd"] != pytest.approx(default.ar("vsd"), abs=1e-6)
    assert got["ar_mssd"] == pytest.approx(default.ar("mssd")) and got["ar_mspd"] == pytest.approx(default.ar("mspd"))
    for bad in ("0", "-5", "nan", "inf", "abc"):
        code, _, err = run_cli(["eval", "--bop", str(root), "--split", "train", "--pred", str(pred_path), "--vsd-delta", bad], capsys)
        assert code == 2 and f"--vsd-delta {bad}" in err and len(err.strip().splitlines()) == 1, (bad, err)
    code, _, err = run_cli(["eval", "--gt", str(pred_path), "--pred", str(pred_path), "--vsd-delta", "5"], capsys)
    assert code == 2 and "--vsd-delta needs --bop" in err
