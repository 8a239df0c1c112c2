"""sarr-viz check: P1-P4 measured on grids, where SARR holds and where it does not."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz import analysis, harmonic, sarr
from sarr_viz.analysis import check, check_all
from sarr_viz.cli import main
from sarr_viz.groups import parse_group
from sarr_viz.symmetry import TLESS_CLASSES, visual_distance


@pytest.mark.parametrize("name", list(TLESS_CLASSES))
def test_tless_classes_hold_on_their_space_with_lipschitz_about_largest_kappa(name):
    cls = TLESS_CLASSES[name]
    r = check(cls, cls.space)  # T, and T1 for class V (SPEC §2)
    assert r.all_hold and r.ok, r.to_dict()
    kmax = max([int(k) for k in cls.kappa if not math.isinf(k)])
    # SPEC §4: in T the P4 constant is about the largest finite kappa
    assert kmax * 0.95 <= r.p4.lipschitz_max <= kmax * 1.05
    N = len(r.grid)
    for arr in (r.p1.deg, r.p2.bad, r.p3.deg, r.p4.lipschitz, r.gimbal, r.p4.jump):
        assert arr.shape == (N,)  # aligned with grid.euler for the plots and the app
    assert not r.gimbal.any()  # T has beta = 0


@pytest.mark.parametrize("name", ["V", "itodd:V"])
def test_class_V_jumps_at_the_T1_T2_seam(name):
    """Issue 13.1: T's neighbours straddle the T1/T2 seam (alpha 355 -> 5 deg), where class V's
    fold flips c_alpha and c_gamma: L about 15 there, against a bound of 3."""
    r = check(name, "T")
    assert not r.holds["P4"] and r.holds["P1"] and r.holds["P2"] and r.holds["P3"]
    assert "T1/T2 seam" in r.expected["P4"] and r.ok  # the paper takes T = T1 for class V
    assert 14.0 <= r.p4.lipschitz_max <= 17.0
    E = r.grid.euler_deg
    worst = r.p4.worst[0]
    assert {round(worst["euler_deg"][0]), round(worst["partner_euler_deg"][0])} == {5, 355}
    # The pair the issue names: Euler (5, 0, 30) and (355, 0, 30) deg.
    i = int(np.flatnonzero(np.all(np.isclose(E, [5, 0, 30]), axis=1))[0])
    j = int(np.flatnonzero(np.all(np.isclose(E, [355, 0, 30]), axis=1))[0])
    R = r.grid.matrices
    S = sarr.forward(R[[i, j]], name).reshape(2, 6)
    L = np.linalg.norm(S[0] - S[1]) / float(visual_distance(R[i], R[j], name))
    assert L == pytest.approx(15.1, abs=0.1) and r.p4.lipschitz[i] >= L - 1e-9 and r.p4.lipschitz[j] >= L - 1e-9
    bad = r.p4.lipschitz > r.p4.lipschitz_limit
    assert set(np.round(E[bad, 0]).astype(int)) == {5, 355}  # the seam and nothing else
    assert check(name, "T1").holds["P4"]


def test_neighbours_cross_every_seam_of_the_so3_grid():
    """P4 compares rotations that are close, wherever they sit in Euler coordinates."""
    r = check("II", "so3", step=30)
    E = r.grid.euler_deg
    nb = r.grid.neighbours()
    d = np.degrees(visual_distance(r.grid.matrices[nb[:, 0]], r.grid.matrices[nb[:, 1]], (1, 1, 1)))
    assert d.max() <= 30 + 1e-6 and d.min() > 1e-6
    linked = {tuple(p) for p in nb.tolist()}
    rep = r.grid.distinct

    def pose(a, b, g):
        return int(np.flatnonzero(np.all(np.isclose(E, [a, b, g]), axis=1))[0])

    # Across alpha 330 -> 0, gamma 330 -> 0, beta 60 -> 90 -> 120 and beta 150 -> -180 (wrap).
    for p, q in [((330, 30, 60), (0, 30, 60)), ((30, 30, 330), (30, 30, 0)), ((30, 60, 60), (30, 90, 60)),
                 ((30, 90, 60), (30, 120, 60)), ((30, -180, 60), (30, 150, 60))]:
        i, j = sorted((int(rep[pose(*p)]), int(rep[pose(*q)])))
        assert i == j or (i, j) in linked, (p, q)
    assert r.p4.pairs == len(nb) and r.to_dict()["P4"]["neighbour_pairs"] == len(nb)


def test_visually_identical_grid_poses_are_paired():
    # T: (a, 0, g) and (a, 0, g + 180) look identical for class II (1296 / 2 twins); for IV
    # all 72 gammas of one alpha do (each paired with the first: 18 x 71 pairs).
    assert check("II", "T").p2.grid_pairs == 648
    assert check("III", "T").p2.grid_pairs == 324 * 3
    assert check("IV", "T").p2.grid_pairs == 18 * 71
    assert check("I", "T").p2.grid_pairs == 0
    # The SO(3) Euler grid covers SO(3) twice: even class I has identical grid poses there,
    # exactly the grid's duplicated rotations.
    r = check("I", "so3", step=30)
    assert r.p2.grid_pairs == len(r.grid) - len(np.unique(r.grid.distinct)) > 0


def test_known_failure_cube_is_found_between_visually_identical_poses():
    r = check("CUBE", "so3", step=30)
    assert r.p2.violations > 0 and r.p2.bad.any()
    assert not r.holds["P1"] and not r.holds["P2"]
    assert r.expected["P1"] and r.expected["P2"]  # SPEC §3 says so: expected
    assert r.ok and not r.all_hold
    R = r.grid.matrices
    S = sarr.forward(R, "CUBE")
    kinds = {w["partner"] for w in r.p2.worst}
    assert kinds == {"R @ g", "grid pose"}
    for w in r.p2.worst:
        if w["partner"] == "grid pose":
            i, j = w["pose"], w["partner_pose"]
            assert float(visual_distance(R[i], R[j], "CUBE")) < 1e-6  # really identical
            assert np.abs(S[i] - S[j]).max() == pytest.approx(w["diff"], abs=1e-6)
            assert r.p2.bad[i] and r.p2.bad[j]


def test_a_representation_that_ignores_the_symmetry_fails_P2(monkeypatch):
    real = sarr.forward
    monkeypatch.setattr(sarr, "forward", lambda R, sym: real(R, (1, 1, 1)))
    r = check("II", "T")
    assert not r.holds["P2"] and r.expected["P2"] is None and not r.ok
    assert r.p2.bad.all()  # every pose has a twin R @ Rz(pi) with another value
    assert r.p2.violations >= 1296 + 648


def test_a_discontinuous_representation_fails_P4(monkeypatch):
    # The canonic gamma angle itself is unique but jumps at the boundary (gamma 180 -> 0).
    real = sarr.forward

    def with_raw_gamma(R, sym):
        S = real(R, sym).copy()
        S[..., 0, 2] = sarr.canonicalize_euler(sarr.matrix_to_euler(R), sym)[..., 2] / np.pi
        S[..., 1, 2] = 0.0
        return S

    monkeypatch.setattr(sarr, "forward", with_raw_gamma)
    r = check("II", "T")
    assert r.holds["P1"] and r.holds["P2"]
    assert not r.holds["P4"] and r.expected["P4"] is None and not r.ok
    bad = r.grid.euler_deg[r.p4.jump]
    assert np.all(np.isclose(bad[:, 2] % 180, 0))  # exactly the poses on the boundary


def test_so3_gimbal_lock_reported_separately():
    r = check("I", "so3", step=30)
    beta = r.grid.euler_deg[:, 1]
    assert r.gimbal[np.isclose(np.abs(beta), 90)].all()
    assert r.holds["P1"] and r.holds["P2"] and r.holds["P3"]
    assert not r.holds["P4"] and r.holds_outside_gimbal["P4"]
    assert "gimbal" in r.expected["P4"]
    assert (r.p4.jump & ~r.gimbal).sum() == 0 and r.p4.jump.any()
    assert r.p4.lipschitz_gimbal_max > r.p4.lipschitz_max


def test_class_V_fold_is_discontinuous_on_so3_as_the_paper_warns():
    r = check("V", "so3", step=30)
    assert r.holds["P1"] and r.holds["P2"]
    assert not r.holds_outside_gimbal["P4"]
    assert "fold" in r.expected["P4"]
    jumps = r.grid.euler_deg[r.p4.jump & ~r.gimbal]
    assert len(jumps) and np.all(np.isclose(jumps[:, 0] % 180, 0))  # alpha = 0 / 180


def test_custom_kappa_failure_is_unexpected():
    r = check("1,3,1", "T")
    assert not r.holds["P2"] and r.expected["P2"] is None and not r.ok


def test_random_space_and_to_dict_json():
    r = check("II", "random", n=1500, seed=3)
    assert len(r.grid) == 1500 and r.p2.grid_pairs == 0
    d = r.to_dict(per_pose=True)
    text = json.dumps(d)  # strictly JSON (no NaN)
    assert "NaN" not in text
    assert d["class"] == "tless:II" and d["kappa"] == [1, 1, 2] and d["space"] == "random"
    assert len(d["per_pose"]["lipschitz"]) == 1500


def test_check_all_covers_classes_and_spaces():
    rs = check_all(classes=["II", "CUBE"], spaces=("T", "so3"), step=30, representations=("sarr",))
    assert [(r.label, r.space) for r in rs] == [("tless:II", "T"), ("tless:II", "so3"), ("CUBE", "T"), ("CUBE", "so3")]
    table = analysis.format_table(rs)
    assert "tless:II" in table and "no*" in table


def test_check_cli_exit_codes_and_json(tmp_path, capsys):
    assert main(["check", "--class", "II", "--space", "T"]) == 0
    assert "tless:II" in capsys.readouterr().out
    assert main(["check", "--class", "1,3,1", "--space", "T"]) == 1  # fails: exit 1
    assert "NO!" in capsys.readouterr().out
    assert main(["check", "--class", "CUBE", "--space", "so3", "--step", "30"]) == 0  # expected failures only
    assert main(["check", "--class", "CUBE", "--space", "so3", "--step", "30", "--strict"]) == 1
    capsys.readouterr()
    out = tmp_path / "holds.json"
    assert main(["check", "--all", "--repr", "sarr", "--space", "T", "--json", "--out", str(out)]) == 0
    recs = json.loads(capsys.readouterr().out)
    assert recs == json.loads(out.read_text())
    assert {r["space"] for r in recs} == {"T"} and len(recs) == 22 and {r["repr"] for r in recs} == {"sarr"}
    assert all({"class", "kappa", "group", "space", "P1", "P2", "P3", "P4", "P6"} <= set(r) for r in recs)


def test_check_cli_mesh_mode(capsys):
    from sarr_viz.geometry import ASSETS_DIR

    mesh = str(ASSETS_DIR / "tless_II.ply")
    assert main(["check", "--class", "II", "--mesh", mesh]) == 0
    assert main(["check", "--class", "III", "--mesh", mesh]) == 1
    assert "claims turns the mesh does not have" in capsys.readouterr().out
    assert main(["check", "--mesh", mesh]) == 0  # kappa detected from the mesh


def test_frame_change_fixes_P1_P2_for_cub_xz_and_moves_gimbal_lock():
    plain = check("CUB_XZ", "so3", step=30)
    fixed = check("CUB_XZ", "so3", step=30, frame_change=True)
    assert not plain.holds["P2"] and fixed.holds["P1"] and fixed.holds["P2"] and fixed.holds["P3"]
    # the changed frame's gimbal lock is where the 4-fold axis is at beta' = +-90 deg
    assert fixed.holds_outside_gimbal["P4"] and not np.array_equal(fixed.gimbal, plain.gimbal)
    assert fixed.ok and fixed.to_dict()["frame_change"] is True


# --------------------------------------------------------------------------------------
# P6 and the harmonic embedding (issue 11 item 4)


def test_sarr_is_injective_on_T_and_loses_it_only_where_nu_vanishes_on_so3():
    """P6 for SARR: positive on T; on SO(3), kappa_x = 2 has nu_x = cos(alpha) = 0 at alpha = 90 deg, where
    (90, b, g) and (90, -b, -g) share one SARR vector although they look different (SPEC §4 P5)."""
    for name in TLESS_CLASSES:
        r = check(name, "T")
        assert r.holds["P6"] and r.p6.margin > 0.1, (name, r.p6.by_source)
    r = check("itodd:II", "so3", step=30)
    assert not r.holds["P6"] and r.expected["P6"] and "nu = 0" in r.expected["P6"] and r.ok
    R = r.grid.matrices
    zero = [w for w in r.p6.worst if w["ratio"] <= analysis.P6_TOL and "pose" in w]
    assert zero
    for w in zero:
        i, j = w["pose"], w["partner_pose"]
        assert 90.0 in (abs(w["euler_deg"][0]), abs(w["partner_euler_deg"][0]))
        S = sarr.forward(R[[i, j]], "itodd:II").reshape(2, 6)
        assert np.abs(S[0] - S[1]).max() < 1e-9 and float(visual_distance(R[i], R[j], "itodd:II")) > 0.1
        assert r.p6.bad[i] and r.p6.bad[j]
    assert check("itodd:I", "so3", step=30).holds["P6"]  # kappa_x = 1: no nu, injective


@pytest.mark.parametrize("spec", ["O", "D6@0.1,0.2,0.3", "C5", "Cinf@0.3,0.2,0.1", "Dinf", "group:I", "T"])
def test_harmonic_rows_hold_for_any_group(spec):
    r = check(spec, "random", n=1500, representation="harmonic")
    assert r.all_hold and r.ok, r.to_dict()
    assert r.representation == "harmonic" and not r.gimbal.any()
    bands = harmonic.embedding_info(spec if spec != "group:I" else "I").bands
    assert 0 < r.p4.lipschitz_max <= max(bands) * (1 + 1e-6) == pytest.approx(r.p4.lipschitz_limit)
    # The margin is the minimum of |h(R1) - h(R2)| / d_G, computed here independently.
    G = r.group
    Q = Rotation.random(400, random_state=5).as_matrix()
    ratios = harmonic.distance_ratios(Q[:200], Q[200:], G)
    assert 0.1 < r.p6.margin <= np.nanmin(ratios) + 1e-9
    assert r.p6.margin == pytest.approx(min(r.p6.by_source.values()))
    d = r.to_dict()
    assert d["repr"] == "harmonic" and d["group"]["type"] == G.type_name and d["P6"]["holds"]


def test_harmonic_rows_on_the_so3_grid_and_the_shipped_class_rows():
    r = check("D4@0.9,2.92,-0.65", "so3", step=30, representation="harmonic")
    assert r.all_hold, r.to_dict()
    assert r.to_dict()["kappa"] is None and r.label == "D4@0.9,2.92,-0.65"
    # A kappa class: the same embedding as its group (tless:II is C2 about z).
    c = check("II", "T", representation="harmonic")
    assert c.all_hold and c.label == "tless:II" and c.group.type_name == "C2"
    assert c.p6.margin == pytest.approx(0.446, abs=0.01)  # 2 * 0.7 / pi: the flip pair (docs/harmonic.md)


def test_harmonic_canonic_pose_is_idempotent_at_half_turns():
    """At a half-turn, R @ g and R @ g^-1 are equally near the identity: the representative's
    tie-break (groups.nearest_to_identity) must pick one member for the whole class."""
    r = check("group:I", "so3", step=30, representation="harmonic")
    assert r.holds["P3"], r.p3.max_deg
    assert r.p3.same_class == 0
    assert r.holds["P1"] and r.holds["P2"] and r.holds["P4"] and r.holds["P6"]


def test_harmonic_not_invariant_under_the_flips_fails_P2(monkeypatch):
    real = harmonic.encode

    def broken(R, group):
        h = np.array(real(R, group), dtype=np.float64)
        h[..., 0] += 0.05 * np.asarray(R)[..., 2, 2]  # R e_z . e_z: kept by turns about z, reversed by the flips
        return h

    monkeypatch.setattr(harmonic, "encode", broken)
    r = check("D6", "so3", step=30, representation="harmonic")
    assert not r.holds["P2"] and r.expected["P2"] is None and not r.ok
    flips = {round(w["g_angle_deg"]) for w in r.p2.worst if w["partner"] == "R @ g"}
    assert flips == {180}


def test_harmonic_discontinuous_encode_fails_P4(monkeypatch):
    real = harmonic.encode
    monkeypatch.setattr(harmonic, "encode", lambda R, group: real(R, group) * np.where(np.asarray(R)[..., 2, 2] < 0, -1.0, 1.0)[..., None])
    r = check("C4", "so3", step=30, representation="harmonic")
    assert r.holds["P2"]  # turns about z keep R[2, 2]: still unique
    assert not r.holds["P4"] and r.expected["P4"] is None and not r.ok
    R = r.grid.matrices
    assert r.p4.jump.any() or (r.p4.lipschitz > r.p4.lipschitz_limit).any()
    near = np.abs(R[:, 2, 2]) <= np.sin(np.radians(30.0)) + 1e-9  # the jump is where R[2, 2] changes sign
    assert near[r.p4.jump | (r.p4.lipschitz > r.p4.lipschitz_limit)].all()


def test_harmonic_non_injective_encode_fails_P6(monkeypatch):
    real = harmonic.encode
    # |R a|: unique and continuous (L <= 1), but a pose and its flip of the axis share one value.
    monkeypatch.setattr(harmonic, "encode", lambda R, group: np.abs(real(R, group)))
    r = check("Cinf", "so3", step=30, representation="harmonic")
    assert r.holds["P2"] and r.holds["P4"]
    assert not r.holds["P6"] and r.expected["P6"] is None and r.p6.margin <= analysis.P6_TOL and not r.ok
    assert r.p6.bad.any() and r.p6.by_source["collisions"] <= analysis.P6_TOL


def test_harmonic_decoder_returning_another_class_member_fails_P3_only(monkeypatch):
    G = parse_group("O")
    real = harmonic.decode
    rng = np.random.default_rng(0)
    monkeypatch.setattr(harmonic, "decode", lambda y, group: real(y, group) @ G.elements[rng.integers(0, 24, len(y))])
    r = check("O", "random", n=800, representation="harmonic")
    assert r.holds["P1"] and not r.holds["P3"] and r.expected["P3"] is None and not r.ok
    assert r.p3.same_class == int((r.p3.deg > analysis.P3_TOL_DEG).sum()) > 0  # another member of the same class


def test_check_all_with_groups_shares_measurements_and_names_frames():
    rs = check_all(classes=["II"], spaces=("so3",), step=30, groups=["C2", "T@0.31,-1.2,0.5"])
    assert [(r.representation, r.label) for r in rs] == [
        ("sarr", "tless:II"), ("harmonic", "tless:II"), ("harmonic", "C2"), ("harmonic", "T@0.31,-1.2,0.5")
    ]
    c2, ii = rs[2], rs[1]
    assert c2.shared_with == "tless:II" and c2.p6.margin == ii.p6.margin and c2.to_dict()["kappa"] == [1, 1, 2]
    assert rs[3].to_dict()["kappa"] is None and rs[3].group.type_name == "T"
    gs = analysis.named_groups()
    assert len(gs) == len(analysis.NAMED_GROUPS) * 4
    assert [g.spec() for g in gs[:4]][0] == "C2" and all("@" in g.spec() for g in gs[1:4])
    assert analysis.random_frames() == analysis.random_frames()  # fixed frames


def test_check_cli_group_and_repr(tmp_path, capsys):
    assert main(["check", "--group", "I", "--repr", "sarr"]) == 2
    err = capsys.readouterr().err
    assert "--repr harmonic" in err and len(err.strip().splitlines()) == 1
    assert main(["check", "--group", "I", "--repr", "harmonic", "--space", "random", "-n", "600", "--json"]) == 0
    (rec,) = json.loads(capsys.readouterr().out)
    assert rec["repr"] == "harmonic" and rec["group"]["type"] == "I" and rec["group"]["order"] == 60 and rec["kappa"] is None
    assert main(["check", "--group", "D2", "--space", "T"]) == 0  # a group with a kappa: SARR by default
    assert "sarr" in capsys.readouterr().out
    assert main(["check", "--class", "II", "--repr", "harmonic", "--frame-change"]) == 2
    assert main(["check", "--class", "II", "--repr", "harmonic", "--mesh", "x.ply"]) == 2
    assert main(["check", "--group", "Q5"]) == 2
    capsys.readouterr()
    rc = main(["check", "--all", "--space", "T", "--json"])  # both representations; no SO(3): no named groups
    recs = json.loads(capsys.readouterr().out)
    assert len(recs) == 44 and [r["repr"] for r in recs].count("harmonic") == 22
    assert rc == (0 if all(r["ok"] for r in recs) else 1)  # exit 1 only on an unexpected failure
    assert all(r["ok"] for r in recs if r["repr"] == "harmonic")  # the embedding holds everywhere
