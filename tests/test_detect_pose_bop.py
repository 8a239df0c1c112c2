"""Under BOP's rule (``max(15 mm, 0.1 x diameter)``, vertex-to-vertex) detection does not depend
on the pose either: two random rigid motions of every shipped asset and of the pose-test meshes
give the group the mesh gets as given.  At that tolerance turns about many axes near the true
ones pass (a near-perpendicular half-turn on a torus, a 4-fold about a cuboid's second axis), so
the search is seeded with the strict search's turns (``detect._search``).

``benchmarks/bench_detect.py --pose 20 --bop-rule`` runs 20 motions of each.
"""

from __future__ import annotations

import pytest

from sarr_viz import geometry
from sarr_viz.geometry.detect import detect_symmetry

from .test_detect_pose import BUILT, MANIFEST, _moved, _type_order


def _meshes() -> dict:
    return {**{k: (lambda k=k: geometry.load_asset(k)) for k in MANIFEST}, **{k: b for k, (b, _) in BUILT.items()}}


@pytest.mark.parametrize("name", list(MANIFEST) + list(BUILT))
def test_bop_rule_gives_one_group_in_any_pose(name):
    mesh = _meshes()[name]()
    expected = _type_order(detect_symmetry(mesh, rule="bop"))
    for seed in (5, 6):
        det = detect_symmetry(_moved(mesh, 100 * seed + len(name)), rule="bop")
        assert _type_order(det) == expected, (name, seed)


def test_bop_rule_keeps_the_strict_group():
    """The loose rule grows the mesh's exact group: every strict turn is still in it (the torus stays
    Dinf about its own axis, not D16 about a near-perpendicular one)."""
    mesh = _moved(geometry.load_asset("TORUS"), 7)
    strict, bop = detect_symmetry(mesh), detect_symmetry(mesh, rule="bop")
    assert _type_order(strict) == _type_order(bop) == ("Dinf", "inf")
    assert abs(float(strict.group.main_axis @ bop.group.main_axis)) > 0.999
