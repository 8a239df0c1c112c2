"""A session's P2/P4 check overlay: the violations of ``sarr-viz check`` on the Euler box's grid.

:class:`CheckOverlay` owns the check shown (``result``, a
:class:`~sarr_viz.analysis.CheckResult`, None while off or running), its ``counts`` and
the grid whose check runs in the background (``running``); it colours the Euler box's
points and glyphs under it.  A kappa is needed (a group without one has no check).
"""

from __future__ import annotations

import threading
import traceback
from typing import Callable

import numpy as np

from ..analysis import CheckResult, violation_masks
from ..symmetry import SymmetryClass
from .scene import NEUTRAL_GLYPH, P2_COLOR, P4_COLOR, ViewNodes, fade
from .sessionstate import SessionState
from .sphereview import SphereView
from .text import check_canvas_note

__all__ = ["CheckOverlay"]


class CheckOverlay:
    """The check overlay of one session.

    Args:
        s: the shared state.
        after_apply: called (under the lock) when a background check has been drawn, before
            ``"check_ready"`` is emitted (the session refreshes the selection's explanation).
    """

    def __init__(self, s: SessionState, after_apply: Callable[[], None]) -> None:
        self.s = s
        self.after_apply = after_apply
        self.result: CheckResult | None = None
        self.counts: dict[str, int] = {}
        self.running: str | None = None

    def point_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        """The colours of a view's point cloud now: the component, faded under a check overlay
        (the Euler box's)."""
        rgb = self.s.base_colors(view)
        return fade(rgb) if self.result is not None and not isinstance(view, SphereView) else rgb

    def glyph_colors(self, view: ViewNodes | None = None) -> np.ndarray:
        v = view or self.s.euler
        n = len(v.glyph_index)
        col = np.tile(np.asarray(NEUTRAL_GLYPH, np.uint8), (n, 1))
        if self.result is not None and v is self.s.euler:
            p2, p4 = violation_masks(self.result)
            idx = self.s.euler.glyph_index
            col[p4[idx]] = P4_COLOR
            col[p2[idx]] = P2_COLOR
        return col

    def refresh(self, wait: bool) -> None:
        """Bring the overlay in line with the settings: off, cached, computed now (``wait``)
        or started in the background (the overlay follows when it is done)."""
        st = self.s.settings
        cls = self.s.choice.cls
        if not st.check or cls is None:
            self.clear()
            return
        if wait or self.s.model.has_check(cls, st.space, st.step):
            self.apply(self.s.model.check(cls, st.space, st.step))
            return
        self.clear()
        self.running = self.s.layout.grid.name
        key = (cls.kappa, st.space, st.step)
        threading.Thread(target=self._worker, args=(key, cls), name="sarr-viz-check", daemon=True).start()

    def _worker(self, key: tuple, sym: SymmetryClass) -> None:
        try:
            self.s.model.check(sym, key[1], key[2])
        except Exception as exc:  # shown in the panel; the session goes on
            traceback.print_exc()
            with self.s.lock:
                self.running = None
            self.s.show_error(f"check failed: {type(exc).__name__}: {exc}")
            return
        with self.s.lock:
            st = self.s.settings
            cls = self.s.choice.cls
            if self.s.closed or not st.check or cls is None or (cls.kappa, st.space, st.step) != key:
                return  # the tab closed, or the view moved on (its own check is on its way)
            try:
                self.apply(self.s.model.check(sym, key[1], key[2]))
                self.after_apply()
            except Exception:  # e.g. the scene was reset under us; the next change redraws
                traceback.print_exc()
                return
            self.s.emit("check_ready")

    def apply(self, result: CheckResult) -> None:
        self.result = result
        self.running = None
        p2, p4 = violation_masks(result)
        self.counts = {"p2": int(p2.sum()), "p4": int(p4.sum()), "n": int(len(p2)), "gimbal": int(np.sum(result.gimbal))}
        self.s.euler.set_colors(self.point_colors())
        self.show_violations()
        self.s.euler.set_glyph_colors(self.glyph_colors())
        note = check_canvas_note(self.counts, self.s.layout.grid.name)
        self.s.euler.show_note("check", note)
        if note and self.s.client is not None:  # also as a toast over the canvas (labels are drawn in WebGL)
            try:
                self.s.client.add_notification("check", note, color="green", auto_close_seconds=10.0)
            except Exception:
                pass

    def show_violations(self) -> None:
        assert self.result is not None
        p2, p4 = violation_masks(self.result)
        self.s.euler.show_violations(np.flatnonzero(p2), np.flatnonzero(p4 & ~p2), self.s.base_colors())

    def violations(self, which: str) -> np.ndarray:
        """Grid indices where the current check finds ``"p2"`` or ``"p4"`` violated (empty
        while the check is off or still running)."""
        if which not in ("p2", "p4"):
            raise ValueError(f"which must be 'p2' or 'p4', got {which!r}")
        if self.result is None:
            return np.zeros(0, np.int64)
        p2, p4 = violation_masks(self.result)
        return np.flatnonzero(p2 if which == "p2" else p4)

    def clear(self) -> None:
        was = self.result is not None
        self.result = None
        self.counts = {}
        self.running = None
        self.s.euler.show_note("check", None)
        if was:
            self.s.euler.set_colors(self.point_colors())
            self.s.euler.show_violations(np.zeros(0, np.int64), np.zeros(0, np.int64), self.s.base_colors())
            self.s.euler.set_glyph_colors(self.glyph_colors())

