"""sarr-viz: symmetry-aware rotation representation (SARR) toolkit.

The public core::

    import sarr_viz, math
    S = sarr_viz.forward(R, (1, 1, math.inf))      # (..., 3, 3) -> (..., 2, 3)
    Rc = sarr_viz.canonicalize(R, "tless:II")       # canonic pose, looks the same as R
    R2 = sarr_viz.inverse(S, "tless:IV")            # (..., 2, 3) -> (..., 3, 3)
    G = sarr_viz.parse_group("O")                   # any rotation group: C<n>, D<n>, T, O, I, Cinf, Dinf, SO3
    d = sarr_viz.visual_distance(R, R2, G)          # d_G for any group, in radians

numpy arrays and torch tensors are both accepted and returned as given.  Heavy optional
dependencies (torch, pyrender, viser) are imported only by the modules that need them.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import InputError, SarrVizError, SymmetryError
from .grids import RotationGrid, make_grid, random_so3, so3_grid, tless_grid
from .groups import RotationGroup, identify_group, named_group
from .sarr import (
    COMPONENTS,
    canonicalize,
    canonicalize_euler,
    euler_to_matrix,
    forward,
    forward_from_euler,
    inverse,
    inverse_to_euler,
    matrix_to_canonical_euler,
    matrix_to_euler,
    project_to_so3,
)
from .symmetry import (
    ALL_CLASSES,
    ITODD_CLASSES,
    PRIMITIVE_CLASSES,
    TLESS_CLASSES,
    SymmetryClass,
    class_for_object,
    get_class,
    parse_group,
    parse_kappa,
    resolve,
    resolve_group,
    rotation_angle,
    symmetry_group,
    visual_distance,
)

__all__ = [
    "__version__",
    "InputError",
    "SarrVizError",
    "SymmetryError",
    "RotationGroup",
    "identify_group",
    "named_group",
    "parse_group",
    "resolve_group",
    "RotationGrid",
    "make_grid",
    "random_so3",
    "so3_grid",
    "tless_grid",
    "COMPONENTS",
    "canonicalize_euler",
    "matrix_to_canonical_euler",
    "canonicalize",
    "euler_to_matrix",
    "forward",
    "forward_from_euler",
    "inverse",
    "inverse_to_euler",
    "matrix_to_euler",
    "project_to_so3",
    "ALL_CLASSES",
    "ITODD_CLASSES",
    "PRIMITIVE_CLASSES",
    "TLESS_CLASSES",
    "SymmetryClass",
    "class_for_object",
    "get_class",
    "parse_kappa",
    "resolve",
    "rotation_angle",
    "symmetry_group",
    "visual_distance",
]
