"""``sarr-viz eval``: score rotation estimates against a (canonic) BOP ground truth.

:func:`evaluate` is the library call behind the CLI.  The semantics (they reproduce the
paper's published T-LESS figures, see ``docs/eval.md``):

* Ground-truth instances are the rows of the ground-truth table (after ``targets``: the
  first ``inst_count`` rows per target key in file order).  Predictions are matched to
  them per ``(scene_id, im_id, obj_id)``; a prediction whose key has no ground truth is
  skipped (a warning).
* **SiSo**: one instance per key -- the first ground-truth row in file order
  (``siso="first"``) or the most visible one (``siso="most-visible"``) -- scored against
  the first prediction row of that key in file order.
* **ViVo**: every instance; per key, predictions and instances are matched by minimum-cost
  assignment on the error being scored (``e`` for AR_C, ``d_G`` for AR_S).  Instances left
  without a prediction, missing predictions and ``nan`` rotations count 180 deg.
* AR_C is computed on the rotations as given; ``canonicalize_gt`` / ``canonicalize_pred``
  first map them to their canonic poses with the object's class.  AR_S uses ``d_G`` of the
  object's class and is computed whenever a class map is given.
* Any rotation group (SPEC §9): a class map may give an object a group no per-axis kappa
  expresses (``T``, ``group:I``, ``O@0.1,0.2,0.3``: a :class:`~sarr_viz.mapping.GroupClass`).
  Such objects have ``d_G`` -- AR_S, the median ``d_G`` and the accuracy at 5 and 15 deg --
  but no canonic pose, so their AR_C is ``nan`` (``null`` in JSON) and the overall AR_C is
  taken over the instances whose class has one (all of them for T-LESS or ITODD).  The same
  holds for a kappa whose fold is not valid on SO(3) (``mapping.has_valid_fold``: the cube's
  ``4,4,4``, CUB_XZ): its canonic pose need not look like the pose.
* AR_G (``grouped_primitives``): the A(M)GPD(-S) AUC of ES6D (:mod:`sarr_viz.amgpd`) of the
  pairs matched for AR_C; an instance without a prediction fails (``as_published``: is left
  out, as the authors' code does).
* ``as_published``: the authors' released semantics (``docs/eval.md``, "Reproducing the
  paper"): predicted matrices scored as given by the trace formula
  (:func:`~sarr_viz.metrics.trace_error_deg`; ``d_G`` on their SVD projection), ``nan``
  predictions are no candidates, SiSo keeps the first prediction of each run of rows with
  the same ``(im_id, obj_id)`` and then the best match of those, files are read leniently
  with a one-number ``R`` as the identity; one warning counts what it did.

The package's parts: :mod:`~sarr_viz.evaluate.inputs` (tables, class maps, targets,
visibility, the warning log), :mod:`~sarr_viz.evaluate.scoring` (matching SiSo and ViVo, the
published rules, AR_G's distances: :func:`evaluate`) and :mod:`~sarr_viz.evaluate.result`
(:class:`TaskResult` and :class:`EvalResult`: the summaries, the JSON and the table).
"""

from __future__ import annotations

from .inputs import TableLike, Targets, load_visibility
from .result import TASK_TITLES, TASKS, EvalResult, SisoChoice, Task, TaskChoice, TaskResult
from .scoring import evaluate

__all__ = ["TaskResult", "EvalResult", "evaluate", "load_visibility", "TASKS", "TASK_TITLES", "TableLike", "Targets",
           "Task", "TaskChoice", "SisoChoice"]
