"""The explorer's wording: Markdown for the panel and one-line notes for the canvas.

Plain functions of values (no viser, no session), so the panel and tests share them.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..symmetry import SymmetryClass, format_kappa, known_failure

__all__ = [
    "kappa_note",
    "typed_kappa_note",
    "check_summary",
    "check_canvas_note",
    "budget_note",
    "upload_markdown",
    "escape",
    "wrap_error",
]


def escape(text: str) -> str:
    """Text safe inside the panel's Markdown/HTML (no tags)."""
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def wrap_error(message: str) -> str:
    """An error for the panel: red, and long paths break anywhere instead of running out
    of the panel."""
    return (
        "<div style='color:#c0002a;overflow-wrap:anywhere;word-break:break-all;white-space:normal'>"
        f"<b>Error:</b> {escape(message)}</div>"
    )


def kappa_note(sym: SymmetryClass) -> str:
    """One line about a class for the panel: kappa, description, known SO(3) failures."""
    why = known_failure(sym.kappa)
    base = f"κ = ({sym.kappa_str})" + (f" — {sym.description}" if sym.description else "")
    if sym.object_ids:
        base += f"; objects {', '.join(str(i) for i in sym.object_ids)}"
    if why:
        base += f"\n\n⚠ SARR is known not to hold on SO(3) here: {why}"
    return base


def typed_kappa_note(kappa: Sequence[float], classes: Sequence[str]) -> str:
    """What a typed kappa turned into: the shipped class with that kappa, or a custom one."""
    k = format_kappa(tuple(float(x) for x in kappa))
    if not classes:
        return f"typed κ = ({k}): a custom class"
    others = f" (also {', '.join(classes[1:])})" if len(classes) > 1 else ""
    return f"typed κ = ({k}) is the shipped class **{classes[0]}**{others}"


def check_summary(counts: Mapping[str, int], running: str | None = None) -> str:
    """The check folder's note: counts of P2/P4 violations, or that the check runs."""
    if running:
        return f"running the P1–P4 check on {running}… (the other controls keep working)"
    if not counts:
        return "Off. Turn on to mark the poses where P2 or P4 fails."
    c = counts
    legend = "large diamonds: P2 fails · squares: P4 fails · colours stay the SARR component, the rest fades"
    return (
        f"P2 (uniqueness) violated at **{c['p2']:,}** of {c['n']:,} poses; "
        f"P4 (continuity) at **{c['p4']:,}**; {c['gimbal']:,} poses at gimbal lock (left out of P4).\n\n{legend}"
    )


def check_canvas_note(counts: Mapping[str, int], grid_name: str) -> str | None:
    """The line drawn on the canvas when the check finds nothing (None otherwise)."""
    if not counts or counts["p2"] or counts["p4"]:
        return None
    return f"✓ check: P2 and P4 hold on all {counts['n']:,} poses of {grid_name} (no violations to mark)"


def budget_note(n_total: int, n_drawn: int, budget: int) -> str | None:
    """The canvas line when the browser gets only part of the grid (None when it gets all)."""
    if n_drawn >= n_total:
        return None
    return (
        f"drawing {n_drawn:,} of {n_total:,} poses (the faces of the box; budget {budget:,} points); "
        "colours, check and inspect use all"
    )


def upload_markdown(name: str, faces: int, offset_mm: np.ndarray, detection: Any, error: str | None) -> str:
    """The object folder's note after an upload: faces, recentring, detected kappa."""
    lines = [f"uploaded `{escape(name)}` — {faces:,} faces"]
    off = np.asarray(offset_mm, dtype=np.float64)
    if float(np.linalg.norm(off)) > 1e-3:
        v = ", ".join(f"{x:.2f}" for x in off)
        lines.append(f"recentred: its surface centroid was at ({v}) mm, moved by {float(np.linalg.norm(off)):.2f} mm to the origin")
    else:
        lines.append("already centred (surface centroid at the origin)")
    if error:
        lines.append(f"symmetry detection failed: {escape(error)}")
    elif detection is not None:
        cls = f" = {', '.join(detection.classes)}" if detection.classes else " (no shipped class)"
        lines.append(f"detected κ = ({detection.kappa_str}){cls} — press **Use detected κ** to explore it")
        if detection.problem:
            lines.append(f"⚠ {escape(detection.problem)}")
    return "\n\n".join(lines)
