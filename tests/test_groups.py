"""Rotation groups: named groups against scipy, identification in random frames, specs, BOP, d_G."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sarr_viz import groups as G
from sarr_viz import symmetry as S
from sarr_viz.errors import InputError, SymmetryError

FINITE = [f"C{n}" for n in range(1, 13)] + [f"D{n}" for n in range(2, 13)] + ["T", "O", "I"]
ALL = FINITE + ["Cinf", "Dinf", "SO3"]
ORDERS = {"T": 12, "O": 24, "I": 60}


def _order(name: str) -> int:
    if name in ORDERS:
        return ORDERS[name]
    n = int(name[1:])
    return n if name[0] == "C" else 2 * n


def _random_frame(seed: int) -> np.ndarray:
    return Rotation.random(random_state=seed).as_matrix()


def _brute_distance(R1: np.ndarray, R2: np.ndarray, elements: np.ndarray) -> np.ndarray:
    """min over the explicit elements of the plain angle: the definition, no closed form."""
    M = np.einsum("...ji,...jk->...ik", R1, R2)
    prod = np.einsum("...ij,gjk->...gik", M, elements)
    return G.rotation_angle(prod).min(axis=-1)


def _set_equal(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    d = np.abs(a[:, None] - b[None]).reshape(len(a), len(b), 9).max(-1)
    return len(a) == len(b) and bool(np.all(d.min(1) < tol)) and bool(np.all(d.min(0) < tol))


@pytest.mark.parametrize("name", FINITE)
def test_named_groups_are_scipys_element_sets(name):
    g = G.named_group(name)
    ref = Rotation.create_group(name if name in ORDERS else name).as_matrix()
    assert g.order == _order(name) == len(ref)
    assert _set_equal(g.elements, ref)
    assert np.allclose(g.elements[0], np.eye(3))


@pytest.mark.parametrize("name", ["C5", "D4", "D7", "T", "O", "I"])
def test_group_closure_of_generators_is_scipys_group(name):
    ref = Rotation.create_group(name).as_matrix()
    # Two elements generate every one of these groups: a top-fold turn and a second axis.
    folds = G._axis_folds(ref)
    top = max(f for _, f in folds)
    a = next(u for u, f in folds if f == top)
    gens = [G.axis_angle_rotation(a, 2 * math.pi / top)]
    others = [u for u, f in folds if abs(abs(float(np.dot(u, a))) - 1) > 1e-6]
    if others:
        b, fb = next((u, f) for u, f in folds if abs(abs(float(np.dot(u, a))) - 1) > 1e-6)
        gens.append(G.axis_angle_rotation(b, 2 * math.pi / fb))
    closed = G.group_closure(gens)
    assert closed is not None and _set_equal(closed, ref, 1e-8)


@pytest.mark.parametrize("name", FINITE)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identify_finds_type_order_and_frame_in_random_frames(name, seed):
    F = _random_frame(seed)
    conj = np.einsum("ij,gjk,lk->gil", F, Rotation.create_group(name).as_matrix(), F)
    rng = np.random.default_rng(seed)
    found = G.identify_group(conj[rng.permutation(len(conj))])
    assert found.type_name == name and found.order == _order(name)
    assert np.allclose(found.elements[0], np.eye(3))
    rebuilt = G.named_group(found.type_name, frame=found.frame)
    assert _set_equal(rebuilt.elements, conj, 1e-8)
    # The axes are in the model frame: each listed axis carries exactly `fold` elements.
    for axis, fold in found.rotation_axes():
        assert found.fold_about(axis) == fold


def test_identify_prefers_the_identity_frame_for_aligned_groups():
    for name in FINITE:
        found = G.identify_group(Rotation.create_group(name).as_matrix())
        assert G.rotation_angle(found.frame) < 1e-9, name
        assert found.spec() == name


def test_identify_rejects_sets_that_are_not_groups():
    not_closed = np.stack([np.eye(3), G.axis_rotation(2, 0.3)])
    with pytest.raises(SymmetryError):
        G.identify_group(not_closed)
    with pytest.raises(SymmetryError, match="do not generate a finite group"):
        G.group_from_rotations([G.axis_rotation(2, 1.0)], cap=200)


@pytest.mark.parametrize(
    "kappa,kind,order",
    [((1, 1, 1), "C1", 1), ((1, 1, 2), "C2", 2), ((1, 1, 4), "C4", 4), ((1, 2, 1), "C2", 2), ((2, 2, 2), "D2", 4),
     ((2, 2, 6), "D6", 12), ((2, 1, 5), "D5", 10), ((4, 4, 4), "O", 24), ((2, 2, 4), "D4", 8),
     ((1, 1, math.inf), "Cinf", math.inf), ((2, 2, math.inf), "Dinf", math.inf), ((math.inf,) * 3, "SO3", math.inf)],
)
def test_kappa_groups_are_identified(kappa, kind, order):
    g = G.group_from_kappa(kappa)
    assert g.type_name == kind and g.order == order
    assert g.kappa == tuple(float(k) for k in kappa)
    assert g.exact_kappa() == tuple(float(k) for k in kappa)


def test_kappa_subgroup_says_what_a_tilted_tetrahedron_misses():
    # Put one 3-fold axis of T on z: the only kappa subgroup is 1,1,3, 3 of 12 turns.
    a = np.ones(3) / math.sqrt(3)
    F = G._rotation_between(a, np.array([0.0, 0.0, 1.0]))
    T = G.named_group("T").conjugate(F)
    assert T.kappa_subgroup() == (1.0, 1.0, 3.0)
    assert T.exact_kappa() is None
    with pytest.raises(SymmetryError, match="covers 3 of its 12 turns"):
        S.resolve(T)


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("seed", [0, 1])
def test_distance_is_zero_on_the_orbit_symmetric_and_left_invariant(name, seed):
    g = G.named_group(name, frame=_random_frame(10 + seed))
    R = Rotation.random(200, random_state=seed).as_matrix()
    R2 = Rotation.random(200, random_state=seed + 50).as_matrix()
    for h in g.sample(7)[:30]:
        assert np.degrees(G.group_distance(R, R @ h, g)).max() < 1e-6
    d = G.group_distance(R, R2, g)
    assert np.all((d >= 0) & (d <= math.pi + 1e-12))
    assert np.allclose(d, G.group_distance(R2, R, g), atol=1e-9)
    Q = Rotation.random(random_state=seed + 99).as_matrix()
    assert np.allclose(d, G.group_distance(Q @ R, Q @ R2, g), atol=1e-9)
    assert np.all(d <= G.rotation_angle(np.einsum("nji,njk->nik", R, R2)) + 1e-12)


@pytest.mark.parametrize("name", FINITE)
def test_finite_distance_is_the_minimum_over_elements(name):
    g = G.named_group(name, frame=_random_frame(3))
    R1 = Rotation.random(300, random_state=1).as_matrix()
    R2 = Rotation.random(300, random_state=2).as_matrix()
    assert np.allclose(G.group_distance(R1, R2, g), _brute_distance(R1, R2, g.elements), atol=1e-10)


@pytest.mark.parametrize("name", ["Cinf", "Dinf"])
def test_continuous_distance_matches_a_dense_sample_about_a_tilted_axis(name):
    g = G.named_group(name, frame=_random_frame(5))
    R1 = Rotation.random(300, random_state=3).as_matrix()
    R2 = Rotation.random(300, random_state=4).as_matrix()
    dense = _brute_distance(R1, R2, g.sample(7200))
    closed = G.group_distance(R1, R2, g)
    assert np.all(closed <= dense + 1e-9)
    assert np.allclose(closed, dense, atol=1e-3)


@pytest.mark.parametrize("kappa", ["1,1,2", "1,2,1", "2,2,2", "4,4,4", "1,1,inf", "2,2,inf", "2,4,2", "1,1,23"])
def test_kappa_distance_is_unchanged(kappa):
    """d_G of a kappa class equals the brute-force minimum over G(kappa) (as it did before groups)."""
    g = S.symmetry_group(kappa)
    R1 = Rotation.random(400, random_state=7).as_matrix()
    R2 = Rotation.random(400, random_state=8).as_matrix()
    els = g.elements if g.is_finite else g.sample(7200)
    ref = _brute_distance(R1, R2, els)
    atol = 1e-10 if g.is_finite else 1e-3
    assert np.allclose(S.visual_distance(R1, R2, kappa), ref, atol=atol)


@pytest.mark.parametrize("name", ["D6", "O", "I", "Cinf", "Dinf", "SO3"])
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_torch_distance_matches_numpy_with_finite_gradients(name, dtype):
    torch = pytest.importorskip("torch")
    g = G.named_group(name, frame=_random_frame(11))
    R1 = Rotation.random(64, random_state=5).as_matrix()
    R2 = Rotation.random(64, random_state=6).as_matrix()
    R2[:8] = R1[:8] @ g.sample(5)[:8] if len(g.sample(5)) >= 8 else R1[:8]  # d = 0 rows
    t1 = torch.tensor(R1, dtype=getattr(torch, dtype), requires_grad=True)
    t2 = torch.tensor(R2, dtype=getattr(torch, dtype))
    d = G.group_distance(t1, t2, g)
    assert isinstance(d, torch.Tensor) and d.dtype == t1.dtype
    tol = 1e-9 if dtype == "float64" else 2e-3
    assert np.allclose(d.detach().numpy(), G.group_distance(R1, R2, g), atol=tol)
    d.sum().backward()
    assert torch.isfinite(t1.grad).all()
    # visual_distance is the same function on tensors.
    assert torch.allclose(S.visual_distance(t1.detach(), t2, g), d.detach())


def test_torch_gradcheck_of_distance():
    torch = pytest.importorskip("torch")
    R1 = torch.tensor(Rotation.random(6, random_state=1).as_matrix(), requires_grad=True)
    R2 = torch.tensor(Rotation.random(6, random_state=2).as_matrix())
    for name in ("O", "Dinf"):
        g = G.named_group(name, frame=_random_frame(2))
        assert torch.autograd.gradcheck(lambda a, g=g: G.group_distance(a, R2, g), (R1,))


@pytest.mark.parametrize(
    "spec,type_name",
    [("O", "O"), ("D6", "D6"), ("C1", "C1"), ("T@0.1,0.2,0.3", "T"), ("C4@axis=1,0,0", "C4"), ("group:I", "I"),
     ("Dinf@axis=0,1,1", "Dinf"), ("cinf", "Cinf"), ("SO3", "SO3")],
)
def test_group_specs_parse_and_round_trip(spec, type_name):
    g = G.parse_group(spec)
    assert g.type_name == type_name
    again = G.parse_group(g.spec())
    assert G.same_group(g, again)


def test_frame_specs_mean_what_they_say():
    rv = np.array([0.1, 0.2, 0.3])
    g = G.parse_group("T@0.1,0.2,0.3")
    F = Rotation.from_rotvec(rv).as_matrix()
    assert _set_equal(g.elements, np.einsum("ij,gjk,lk->gil", F, Rotation.create_group("T").as_matrix(), F), 1e-12)
    c4x = G.parse_group("C4@axis=1,0,0")
    assert c4x.exact_kappa() == (4.0, 1.0, 1.0)
    assert np.allclose(c4x.main_axis, [1, 0, 0])


@pytest.mark.parametrize("bad", ["C0", "D1", "X5", "D400", "T@1,2", "O@a,b,c", "O@axis=0,0,0", "O@1,nan,0", "group:"])
def test_bad_group_specs_name_the_value(bad):
    with pytest.raises(SymmetryError) as exc:
        G.parse_group(bad)
    msg = str(exc.value)
    assert "\n" not in msg and (repr(bad) in msg or bad.split("@")[-1] in msg or "group" in msg)


def test_group_files(tmp_path):
    p = tmp_path / "g.json"
    p.write_text(json.dumps({"group": "D6@0,0,0.5"}))
    assert S.parse_group(f"group:{p}").type_name == "D6"
    p.write_text(json.dumps({"group": G.named_group("T", frame=[0.3, 0.1, 0.0]).to_json()}))
    assert G.same_group(S.parse_group(f"group:{p}"), G.named_group("T", frame=[0.3, 0.1, 0.0]))
    p.write_text(json.dumps({"elements": Rotation.create_group("O").as_matrix().reshape(-1, 9).tolist()}))
    assert S.parse_group(f"group:{p}").type_name == "O"
    p.write_text(json.dumps({"symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}))
    assert S.parse_group(f"group:{p}").type_name == "Cinf"
    p.write_text("[1, 2]")
    with pytest.raises(SymmetryError, match="g.json"):
        S.parse_group(f"group:{p}")
    with pytest.raises(InputError, match="no such file"):
        S.parse_group(f"group:{tmp_path / 'missing.json'}")
    p.write_text(json.dumps({"group": "O@1,nan,0"}))  # a bad spec inside the file names the file
    with pytest.raises(SymmetryError, match=r"g.json: 'group': invalid group"):
        S.parse_group(f"group:{p}")
    p.write_text(json.dumps({"group": f"group:{p}"}))  # a file naming a file (here itself) is refused, not followed
    with pytest.raises(SymmetryError, match="names a file"):
        S.parse_group(f"group:{p}")


def test_the_group_maths_reads_no_file_but_names_where_files_are_read(tmp_path):
    p = tmp_path / "g.json"
    p.write_text(json.dumps({"group": "D6"}))
    with pytest.raises(SymmetryError, match="sarr_viz.symmetry.parse_group"):
        G.parse_group(f"group:{p}")
    assert G.parse_group("group:I").order == 60  # a named group after group: is text, not a file
    assert S.resolve_group(f"group:{p}").type_name == "D6" and S.resolve(f"group:{p}").kappa == (2.0, 2.0, 6.0)
    import sarr_viz
    assert sarr_viz.parse_group is S.parse_group  # the public one reads files


@pytest.mark.parametrize("name", ["C3", "D2", "D5", "T", "O", "I", "Cinf", "Dinf"])
def test_bop_round_trip_with_offsets(name):
    g = G.named_group(name, frame=_random_frame(21))
    entry = g.to_bop(center=(3.0, -2.0, 10.0))
    assert "symmetries_discrete" in entry or "symmetries_continuous" in entry
    for m in entry.get("symmetries_discrete", []):
        T = np.array(m).reshape(4, 4)
        assert np.allclose(T[:3, :3] @ [3.0, -2.0, 10.0] + T[:3, 3], [3.0, -2.0, 10.0])  # the centre stays
        assert G.rotation_angle(T[:3, :3]) > 1e-6  # no identity listed
    back = G.group_from_bop(json.loads(json.dumps(entry)))
    assert G.same_group(back, g, tol=1e-6)


def test_bop_entries_with_few_decimals_and_bad_fields():
    T = Rotation.create_group("D3").as_matrix()[1:]
    rounded = [np.round(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]), 3).reshape(16).tolist() for R in T]
    assert G.group_from_bop({"symmetries_discrete": rounded}).type_name == "D3"
    assert G.group_from_bop({}).type_name == "C1"
    with pytest.raises(InputError, match=r"symmetries_continuous must be a list"):
        G.group_from_bop({"symmetries_continuous": {"axis": [0, 0, 1]}}, "m.json")
    with pytest.raises(InputError, match=r"not a finite non-zero vector"):
        G.group_from_bop({"symmetries_continuous": [{"axis": [0, float("nan"), 1]}]}, "m.json")
    with pytest.raises(InputError, match=r"symmetries_discrete\[0\] is not 16 numbers"):
        G.group_from_bop({"symmetries_discrete": [[1, 2, 3]]}, "m.json")


def test_resolve_accepts_groups_with_a_kappa_and_explains_the_others():
    assert S.resolve("D6").kappa == (2.0, 2.0, 6.0)
    assert S.resolve("O").kappa == (4.0, 4.0, 4.0)
    assert S.resolve("C4@axis=0,1,0").kappa == (1.0, 4.0, 1.0)
    assert S.resolve("I").name == "tless:I"  # a bare I in a class argument is T-LESS class I
    for spec in ("T", "group:I", "D6@0.1,0.2,0.3"):
        with pytest.raises(SymmetryError, match="no per-axis kappa"):
            S.resolve(spec)
    assert S.resolve_group("I").order == 1  # class I
    assert S.resolve_group("I", prefer="group").order == 60
    assert S.resolve_group("group:I").order == 60
    assert S.resolve_group("T@0.1,0.2,0.3").order == 12
    assert S.resolve_group("tless:II").order == 2
    with pytest.raises(SymmetryError, match="expected"):
        S.resolve_group("nonsense")


def test_visual_distance_takes_any_group_spec():
    R1 = Rotation.random(50, random_state=0).as_matrix()
    R2 = R1 @ G.axis_rotation(2, math.pi / 2)  # a quarter turn: in O, not in T
    assert S.visual_distance(R1, R2, "O").max() < 1e-9
    assert S.visual_distance(R1, R2, "CUBE").max() < 1e-9  # the same group as a kappa
    assert S.visual_distance(R1, R2, "T").max() > 0.1  # a turn T does not have


@pytest.mark.parametrize("spec", ["C1", "C4", "D6", "T", "O", "I", "Cinf", "Dinf", "SO3", "Cinf@0.3,0.2,0.1",
                                  "Dinf@axis=1,1,0", "D3@0.4,0.1,0.9", "O@1,2,3"])
def test_group_trace_matrix_is_d_g_of_every_pair(spec):
    """The all-pairs traces (ViVo's cost blocks, issue 24.7) give group_distance for every pair."""
    group = G.parse_group(spec)
    A = Rotation.random(40, random_state=3).as_matrix()
    B = np.concatenate([Rotation.random(30, random_state=4).as_matrix(), A[:5] @ group.sample(4)[-1]])  # coinciding poses too
    tr = G.group_trace_matrix(A, B, group)
    assert tr.shape == (40, 35)
    d = np.arccos(np.clip((tr - 1) / 2, -1, 1))
    ref = G.group_distance(A[:, None], B[None], group)
    assert np.abs(d - ref).max() < 2e-7  # arccos near 0 keeps half the digits


def test_group_trace_matrix_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(m, 3, 3\)"):
        G.group_trace_matrix(np.eye(3), np.eye(3)[None], G.named_group("C2"))


def test_group_from_bop_takes_arrays_as_read_models_info_returns_them():
    """``symmetries_discrete`` as an (N, 16) array gives the same group as the JSON list."""
    import numpy as np

    from sarr_viz.groups import group_from_bop, named_group

    turns = [np.eye(4) for _ in range(3)]
    for k, T in enumerate(turns, start=1):
        c, s = np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)
        T[:2, :2] = [[c, -s], [s, c]]
    rows = np.stack([T.reshape(16) for T in turns])
    from_list = group_from_bop({"symmetries_discrete": rows.tolist()})
    from_array = group_from_bop({"symmetries_discrete": rows})
    assert from_array.order == from_list.order == named_group("C4").order == 4
    assert group_from_bop({"symmetries_discrete": None}).order == 1


@pytest.mark.parametrize("spec", ["Cinf", "Dinf@0.3,0.2,0.1", "Cinf@axis=1,2,3"])
def test_the_continuous_axis_closed_form_is_the_best_turn(spec):
    """The one closed form (``axis_trace_terms`` / ``axis_best_trace``) that d_G, the trace matrix
    and the min-over-symmetries loss share: the largest trace over a fine scan of turns, reached
    by the turn d_G picks; ``[u]x v = u x v``."""
    from sarr_viz import representations as rep

    g = S.resolve_group(spec, prefer="group")
    u = g.axis
    M = np.random.default_rng(8).normal(size=(50, 3, 3))
    along, a, b = G.axis_trace_terms(M, u)
    best = G.axis_best_trace(along, a, b)
    phi = np.linspace(-np.pi, np.pi, 7201)
    scanned = np.einsum("nij,pji->np", M, G.axis_angle_rotation(np.broadcast_to(u, (len(phi), 3)), phi)).max(axis=1)
    assert np.all(best >= scanned - 1e-12) and np.abs(best - scanned).max() < 1e-5
    np.testing.assert_allclose(np.trace(M @ G._turns_about(u, np.arctan2(b, a)), axis1=1, axis2=2), best, atol=1e-12)
    v = np.random.default_rng(9).normal(size=3)
    np.testing.assert_allclose(G.skew(u) @ v, np.cross(u, v), atol=1e-15)
    # the loss's best trace is the trace of d_G's chosen member, numpy and torch alike
    chosen = np.trace(G.nearest_to_identity(M, g), axis1=-2, axis2=-1)
    np.testing.assert_allclose(rep._best_trace(M, g), chosen, atol=1e-12)
    torch = pytest.importorskip("torch")
    np.testing.assert_allclose(rep._best_trace(torch.tensor(M), g).numpy(), chosen, atol=1e-12)
