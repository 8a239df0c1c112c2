"""Benchmark: symmetry detection of a 100k-face mesh (issue 3 target: under 10 s).

Two 100k-face meshes: a fine torus (continuous about z, faceting that does not line up
under the continuous test, so vertex-to-surface distances are computed) and the class-II
glyph subdivided (discrete, vertices line up).  Each with the strict rule and BOP's rule.

    python benchmarks/bench_detect.py
"""

from __future__ import annotations

import time


def main() -> None:
    import trimesh

    from sarr_viz import geometry
    from sarr_viz.geometry.detect import detect_symmetry
    from sarr_viz.geometry.mesh import mesh_diameter

    torus = trimesh.creation.torus(35.0, 12.0, major_sections=400, minor_sections=125)
    glyph = geometry.build_asset("tless_II")
    for _ in range(6):
        glyph = glyph.subdivide()
    off = glyph.copy()
    off.apply_translation([4.0, -2.0, 1.0])
    cases = [("torus 400x125", torus), ("tless_II subdivided", glyph), ("tless_II subdivided, off-centre", off)]
    for name, mesh in cases:
        t0 = time.perf_counter()
        mesh_diameter(mesh.vertices)
        t_diam = time.perf_counter() - t0
        for rule in ("strict", "bop"):
            t0 = time.perf_counter()
            det = detect_symmetry(mesh, rule=rule)
            dt = time.perf_counter() - t0
            flag = " off-centre" if det.off_centre else ""
            print(
                f"{name:<32} {len(mesh.faces):>6} faces  {rule:<6} kappa {det.kappa_str:<10}{flag:<11} "
                f"{dt:5.2f} s (diameter {t_diam:.2f} s)  target < 10 s: {'met' if dt < 10 else 'MISSED'}"
            )


if __name__ == "__main__":
    main()
