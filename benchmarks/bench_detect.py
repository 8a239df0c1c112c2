"""Benchmark: full-group symmetry detection of ~100k-face meshes (issue 11 target: under 10 s).

Meshes (each with the strict rule and BOP's rule):

* a fine torus, 100k faces (``Dinf``; faceting that does not line up under the continuous
  test, so vertex-to-surface distances are computed);
* the class-II glyph subdivided to 98k faces (``C2``), and the same moved off-centre;
* an icosahedron subdivided to 82k faces, noisy (0.02 % of the diameter), in a random pose
  and off-centre (``I``: the whole search, hull candidates, closure, 60 elements checked);
* the 30-tooth two-sided gear subdivided to 92k faces in a random pose (``D30``).

Issue 25 adds (each also under 10 s):

* rotated cases at ~100k faces: the torus and a soccer ball with curved panels (46k faces)
  in random rigid motions;
* ``--pose N``: N random rigid motions (default 20) of every shipped asset and of the
  meshes of ``tests/test_detect_pose.py`` (soccer balls, a 16-tooth 11k-face gear, a noisy
  icosphere): one group type and order per mesh, the slowest time; ``--pose N --bop-rule``
  the same under BOP's rule, each mesh's expected group being its own unmoved one;
* ``--sweep``: ``detect --sweep`` (the group from 1e-5 to 1e-2 of the diameter) on a
  32-segment UV sphere subdivided to 123k faces (D32 below its faceting error, SO3 above).

``--old PATH`` also runs the same meshes through the ``detect_symmetry`` of another checkout
(e.g. ``/work/main``, the per-axis kappa detection before the full-group search) in a
subprocess, and prints both side by side::

    python benchmarks/bench_detect.py [--old /path/to/old/checkout]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

_OLD_SCRIPT = """
import json, sys, time
import trimesh
from sarr_viz.geometry.detect import detect_symmetry
out = {}
for path in sys.argv[1:]:
    mesh = trimesh.load(path, process=False)
    for rule in ("strict", "bop"):
        t0 = time.perf_counter()
        det = detect_symmetry(mesh, rule=rule)
        out[f"{path}|{rule}"] = [time.perf_counter() - t0, det.kappa_str]
print(json.dumps(out))
"""


def _posed(mesh, seed: int, noise: float):
    import trimesh

    m = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces), process=False)
    rng = np.random.default_rng(seed)
    if noise:
        d = float(np.linalg.norm(m.bounds[1] - m.bounds[0]))
        m.vertices = m.vertices + rng.uniform(-1, 1, m.vertices.shape) * noise * d / np.sqrt(3)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-30, 30, 3)
    m.apply_transform(T)
    return m


def _subdivide_to(mesh, faces: int):
    """Midpoint subdivision (4x faces a step) to the step nearest ``faces``."""
    while abs(len(mesh.faces) * 4 - faces) < abs(len(mesh.faces) - faces):
        mesh = mesh.subdivide()
    return mesh


def meshes() -> list[tuple[str, object, str]]:
    """``(name, mesh, expected group)`` for the benchmark."""
    import trimesh

    from sarr_viz import geometry

    torus = trimesh.creation.torus(35.0, 12.0, major_sections=400, minor_sections=125)
    glyph = geometry.build_asset("tless_II")
    for _ in range(6):
        glyph = glyph.subdivide()
    off = glyph.copy()
    off.apply_translation([4.0, -2.0, 1.0])
    ico = _posed(_subdivide_to(geometry.platonic_solid("icosahedron", 45.0), 80000), 5, 0.0002)
    gear = _posed(_subdivide_to(geometry.toothed_rim(30, two_sided=True), 100000), 6, 0.0)
    ball = _posed(geometry.soccer_ball(subdivisions=4, inflate=0.5), 7, 0.0)
    return [
        ("torus 400x125", torus, "Dinf"),
        ("torus 400x125, posed", _posed(torus, 8, 0.0), "Dinf"),
        ("soccer ball, curved, posed", ball, "I"),
        ("tless_II subdivided", glyph, "C2"),
        ("tless_II subdivided, off-centre", off, "C2"),
        ("icosahedron, noisy, posed", ico, "I"),
        ("gear D30, posed", gear, "D30"),
    ]


def _old_times(old: str, cases: list[tuple[str, object, str]]) -> dict[str, list]:
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for i, (_, mesh, _) in enumerate(cases):
            p = Path(tmp) / f"m{i}.ply"
            mesh.export(p)  # type: ignore[attr-defined]
            paths.append(str(p))
        env = {**os.environ, "PYTHONPATH": old}
        proc = subprocess.run([sys.executable, "-c", _OLD_SCRIPT, *paths], capture_output=True, text=True, env=env, cwd=old)
        if proc.returncode:
            print(f"old path failed: {proc.stderr.strip().splitlines()[-1:]}")
            return {}
        raw = json.loads(proc.stdout)
        return {f"{i}|{rule}": raw[f"{paths[i]}|{rule}"] for i in range(len(cases)) for rule in ("strict", "bop")}


def pose_runs(n: int, rule: str = "strict") -> None:
    """``n`` random rigid motions of every shipped asset and the pose-test meshes: one group each?

    With ``rule="bop"`` (15 mm floor) no group is stated for a mesh: the expected one is what
    the mesh as given (unmoved) gets under that rule."""
    import json as _json

    from sarr_viz import geometry
    from sarr_viz.geometry.detect import detect_symmetry

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_detect_pose import BUILT, _moved  # the test's meshes and motions

    manifest = {a["name"]: a for a in _json.loads((geometry.ASSETS_DIR / "manifest.json").read_text())["assets"]}
    cases = [(k, geometry.load_asset(k), (a["group"]["type"], a["group"]["order"])) for k, a in manifest.items()]
    cases += [(k, build(), exp) for k, (build, exp) in BUILT.items()]
    for name, mesh, expected in cases:
        seen, slowest = set(), 0.0
        if rule == "bop":
            g = detect_symmetry(mesh, rule="bop").group.to_json()
            expected = (g["type"], g["order"])
        for seed in range(n):
            t0 = time.perf_counter()
            g = detect_symmetry(_moved(mesh, 5000 + seed), rule=rule).group.to_json()  # type: ignore[arg-type]
            slowest = max(slowest, time.perf_counter() - t0)
            seen.add((g["type"], g["order"]))
        ok = "one group" if seen == {expected} else f"MISSED: {sorted(map(str, seen))}"
        print(f"{name:<28} {len(mesh.faces):>6} faces  {n} motions, {rule}: {ok:<12} (expected {expected[0]})  "
              f"slowest {slowest:5.2f} s", flush=True)


def sweep_run() -> None:
    import trimesh

    from sarr_viz.geometry.detect import sweep_text, tolerance_sweep

    m = _subdivide_to(trimesh.creation.uv_sphere(radius=40.0, count=[32, 16]), 100000)
    t0 = time.perf_counter()
    steps = tolerance_sweep(m)
    dt = time.perf_counter() - t0
    print(sweep_text(steps))
    print(f"sweep, UV sphere 32 segments, {len(m.faces)} faces: {dt:.2f} s  target < 10 s: {'met' if dt < 10 else 'MISSED'}")


def main() -> None:
    from sarr_viz.geometry.detect import detect_symmetry

    ap = argparse.ArgumentParser()
    ap.add_argument("--old", metavar="PATH", help="another checkout whose detect_symmetry to time on the same meshes")
    ap.add_argument("--pose", type=int, metavar="N", help="only: N random rigid motions of every asset and pose-test mesh")
    ap.add_argument("--sweep", action="store_true", help="only: the tolerance sweep of a 123k-face UV sphere")
    ap.add_argument("--bop-rule", action="store_true",
                    help="with --pose: BOP's rule (15 mm floor); each mesh's expected group is its own unmoved one")
    args = ap.parse_args()
    if args.pose:
        pose_runs(args.pose, "bop" if args.bop_rule else "strict")
        return
    if args.sweep:
        sweep_run()
        return
    cases = meshes()
    old = _old_times(args.old, cases) if args.old else {}
    for i, (name, mesh, expected) in enumerate(cases):
        for rule in ("strict", "bop"):
            t0 = time.perf_counter()
            det = detect_symmetry(mesh, rule=rule)
            dt = time.perf_counter() - t0
            flag = " off-centre" if det.off_centre else ""
            if rule == "strict":
                right = "right" if det.group.type_name == expected else f"expected {expected}"
            else:  # 15 mm: looser than these shapes' details, so no "right" group to expect
                right = "15 mm"
            line = (f"{name:<32} {len(mesh.faces):>6} faces  {rule:<6} group {det.group.type_name:<5} ({right:<6}) "  # type: ignore[attr-defined]
                    f"kappa {det.kappa_str:<8}{flag:<11} {dt:5.2f} s  target < 10 s: {'met' if dt < 10 else 'MISSED'}")
            if f"{i}|{rule}" in old:
                t_old, k_old = old[f"{i}|{rule}"]
                line += f"  | old (per-axis kappa): {t_old:5.2f} s, kappa {k_old}"
            print(line, flush=True)


if __name__ == "__main__":
    main()
