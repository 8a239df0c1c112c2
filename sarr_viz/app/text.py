"""The explorer's wording: Markdown for the panel and one-line notes for the canvas.

Plain functions of values (no viser, no session), so the panel and tests share them.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from ..symmetry import SymmetryClass, format_kappa, known_failure
from .choice import SymChoice

__all__ = [
    "kappa_note",
    "typed_kappa_note",
    "check_summary",
    "check_canvas_note",
    "budget_note",
    "upload_markdown",
    "choice_note",
    "no_kappa_note",
    "sphere_note",
    "orbit_note",
    "read_report_markdown",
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


def typed_kappa_note(kappa: Sequence[float], classes: Sequence[str], source: str = "typed", fold: str | None = None) -> str:
    """What a typed (or ``source="detected"``) kappa turned into: the shipped class with that
    kappa, or a custom one; ``fold``: why its fold is not valid on SO(3), if it is not."""
    k = format_kappa(tuple(float(x) for x in kappa))
    warn = f"\n\n⚠ {fold}" if fold else ""
    if not classes:
        return f"{source} κ = ({k}): a custom class{warn}"
    others = f" (also {', '.join(classes[1:])})" if len(classes) > 1 else ""
    return f"{source} κ = ({k}) is the shipped class **{classes[0]}**{others}{warn}"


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


def choice_note(choice: SymChoice) -> str:
    """The class folder's note: the kappa class's (:func:`kappa_note`), or for a group its
    type, order and axes, its kappa if it has one, and what it offers to colour by."""
    g = choice.group
    harm = f"harmonic embedding: {len(choice.harmonic)} components" if choice.harmonic else "no harmonic components (every pose looks the same)"
    if choice.name.startswith("group:"):
        base = f"group **{escape(g.describe())}**"
        if choice.cls is not None:
            return f"{base}\n\nκ = ({choice.cls.kappa_str}) is this whole group: SARR applies; {harm}" + _failure(choice.cls)
        sub = g.kappa_subgroup()
        return f"{base}\n\nno per-axis κ expresses it (the largest, {format_kappa(sub)}, is part of it): no SARR, canonic pose, symmetry boundaries or P2/P4 check; colour by the {harm}"
    assert choice.cls is not None
    return kappa_note(choice.cls) + f"\n\n|G| = {choice.order_text} ({g.type_name}); {harm}"


def _failure(cls: SymmetryClass) -> str:
    why = known_failure(cls.kappa)
    return f"\n\n⚠ SARR is known not to hold on SO(3) here: {why}" if why else ""


def no_kappa_note(choice: SymChoice) -> str | None:
    """The Euler box's canvas line for a group without a kappa (None with a kappa)."""
    if choice.cls is not None:
        return None
    return f"{choice.group.type_name} has no kappa: points coloured by the harmonic embedding; symmetry boundaries: none (it is continuous)"


def sphere_note(n: int, psi_deg: float, axis_label: str, component: str) -> str:
    """The sphere view's canvas line: what its points are."""
    return f"sphere: {n:,} directions of the {axis_label} axis · ψ = {psi_deg:g}° · {component}"


def orbit_note(choice: SymChoice, shown: int, stacks: Sequence[int] = ()) -> str:
    """The Inspect tab's line about the selected pose's orbit ``{R g}``; ``stacks``: how many
    copies share each direction in the sphere view, where some do (the cube: six of 4)."""
    note = _orbit_line(choice, shown)
    if len(stacks) and max(stacks) > 1:
        sizes = sorted(set(int(k) for k in stacks))
        each = f"{sizes[0]}" if len(sizes) == 1 else "/".join(str(k) for k in sizes)
        note += (f"\n\nsphere view: the {sum(stacks)} copies stack on **{len(stacks)} directions** ({each} each, told apart by "
                 "their in-plane angle: one spoke per copy); the other glyphs are dimmed")
    return note


def _orbit_line(choice: SymChoice, shown: int) -> str:
    g = choice.group
    if g.is_so3:
        return f"orbit: every pose looks the same ({g.type_name}); {shown} random poses shown as ghosts"
    if not g.is_finite:
        return f"orbit: |G| infinite ({g.type_name}); {shown} poses shown as ghosts ({len(g.elements)} coset(s), {shown // max(len(g.elements), 1)} turns each)"
    return f"orbit: |G| = {int(g.order)} ({g.type_name}): all {shown} poses R·g shown as ghost glyphs (tint: in-plane angle)"


def read_report_markdown(lines: Sequence[str]) -> str:
    """What a lenient read let through (one line per file or warning), for the predictions panel."""
    if not lines:
        return ""
    return "Notes from reading and scoring:\n\n" + "\n\n".join(f"⚠ {escape(line)}" for line in lines)


def upload_markdown(name: str, faces: int, offset_mm: np.ndarray, detection: Any, error: str | None) -> str:
    """The object folder's note after an upload: faces, recentring, the detected group and kappa."""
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
        lines += _detection_lines(detection)
    return "\n\n".join(lines)


def _detection_lines(detection: Any) -> list[str]:
    g = detection.group
    out = [f"detected group **{escape(g.describe())}** — press **Use detected group** to explore it"]
    units = getattr(detection, "units", None) or {}
    if units.get("warning"):
        out.append(f"⚠ {escape(units['warning'])}; distances in mm")
    if detection.kappa_exact:
        cls = f" = {', '.join(detection.classes)}" if detection.classes else " (no shipped class)"
        out.append(f"detected κ = ({detection.kappa_str}){cls}, the whole group — **Use detected κ** explores it with SARR")
    else:
        out.append(f"κ ({detection.kappa_str}) covers only part of it: {escape(str(detection.covers))}; SARR cannot express the group")
    if detection.problem:
        out.append(f"⚠ {escape(detection.problem)}")
    out.append("detection report:\n\n```\n" + detection.summary().replace("`", "'") + "\n```")
    return out
