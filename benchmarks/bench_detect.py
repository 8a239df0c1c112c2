"""Benchmark: full-group symmetry detection of ~100k-face meshes (issue 11 target: under 10 s).

Meshes (each with the strict rule and BOP's rule):

* a fine torus, 100k faces (``Dinf``; faceting that does not line up under the continuous
  test, so vertex-to-surface distances are computed);
* the class-II glyph subdivided to 98k faces (``C2``), and the same moved off-centre;
* an icosahedron subdivided to 82k faces, noisy (0.02 % of the diameter), in a random pose
  and off-centre (``I``: the whole search, hull candidates, closure, 60 elements checked);
* the 30-tooth two-sided gear subdivided to 92k faces in a random pose (``D30``).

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
    return [
        ("torus 400x125", torus, "Dinf"),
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


def main() -> None:
    from sarr_viz.geometry.detect import detect_symmetry

    ap = argparse.ArgumentParser()
    ap.add_argument("--old", metavar="PATH", help="another checkout whose detect_symmetry to time on the same meshes")
    args = ap.parse_args()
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
