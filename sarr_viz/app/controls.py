"""A session's settings and views: the ``set_*`` controls and building the scene they change.

:class:`ViewControls` changes the :class:`~sarr_viz.app.state.ViewSettings` held in the
:class:`~sarr_viz.app.sessionstate.SessionState` (symmetry, component, colormap, grid, view,
in-plane angle, shown axis, object, sparsity, glyph pose, check, visible parts), builds the
Euler box's grid and glyphs and the sphere view, and takes uploads.  It owns no state of its
own: what it changes is the shared state's (``settings``, ``sphere``, ``sphere_poses``,
``shown_glyph``, ``glyph_scale``, ``planes``, ``uploads``, ``custom``, ``kappa_message``,
``busy``), and it tells the other collaborators (camera, check overlay, selection,
predictions panel) to follow.
"""

from __future__ import annotations

import contextlib
import functools
import math
import time
from typing import Iterator, Sequence

import numpy as np

from ..colors import COLORMAPS, check_signed_cmap
from ..errors import InputError, SarrVizError
from ..geometry.detect import SymmetryDetection, detect_symmetry, tolerance_sweep
from ..mapping import fold_problem
from ..orbits import shown_axis
from ..symmetry import SymmetryClass, classes_for_kappa, format_kappa, resolve
from . import layout as lo
from .camera import CameraLights
from .checkoverlay import CheckOverlay
from .choice import SymChoice, check_component, group_name, parse_typed_group, symmetry_choice
from .files import load_uploaded_mesh
from .predpanel import PredictionsPanel
from .scene import PARTS, Part
from .selection import Selection
from .sessionstate import SessionState, UploadInfo
from .sphereview import SphereView
from .state import SHOWN_AXES, SPACE_STEPS, VIEWS, default_sparsity, default_step, glyph_from_mesh
from .text import budget_note, no_kappa_note, sphere_note, typed_kappa_note

__all__ = ["ViewControls", "SPACES_SHOWN", "BUSY_POSES"]

SPACES_SHOWN = ("T", "T1", "T2", "so3")
# A grid of at least this many poses says "drawing N poses…" while it is drawn (seconds in software WebGL).
BUSY_POSES = 20_000


class ViewControls:
    """The settings and views of one session (``s``: the shared state; the others: the
    collaborators that follow a change)."""

    def __init__(self, s: SessionState, camera: CameraLights, check: CheckOverlay, selection: Selection, preds: PredictionsPanel) -> None:
        self.s = s
        self.camera = camera
        self.check = check
        self.selection = selection
        self.preds = preds

    # ------------------------------------------------------------------------------------
    # building the scene
    @contextlib.contextmanager
    def _busy(self, n_poses: int, n_drawn: int) -> Iterator[None]:
        """A "drawing N poses…" notification with a spinner on the client while the body runs,
        for grids of :data:`BUSY_POSES` poses or more (removed afterwards, also on an error)."""
        handle = None
        if self.s.client is not None and n_poses >= BUSY_POSES:
            shown = f"{n_poses:,} poses" if n_drawn >= n_poses else f"{n_drawn:,} of {n_poses:,} poses"
            try:
                handle = self.s.client.add_notification("sarr-viz", f"drawing {shown}…", loading=True, with_close_button=False)
            except Exception:  # a client gone away: nothing to tell
                handle = None
        self.s.busy = handle is not None
        try:
            yield
        finally:
            self.s.busy = False
            if handle is not None:
                with contextlib.suppress(Exception):
                    handle.remove()

    def rebuild_all(self) -> None:
        """The Euler box from scratch (a new grid), and what depends on the grid elsewhere."""
        lay = self.s.layout
        drawn = self.s.model.drawn(self.s.settings.space, self.s.settings.step)
        with self._busy(len(lay), len(drawn)):
            self._redraw_grid(lay, drawn)

    def _redraw_grid(self, lay: lo.GridLayout, drawn: np.ndarray) -> None:
        self.s.planes = self._planes()
        self.check.result = None
        for part in PARTS:
            self.s.euler.visible[part] = bool(getattr(self.s.settings, f"show_{part}"))
        self.s.euler.show_grid(lay, drawn, self.s.base_colors())
        self.s.euler.show_note("budget", budget_note(len(lay), len(drawn), self.s.model.point_budget), row=1)
        self._rebuild_glyphs()
        self.s.euler.show_boundaries(self.s.planes)
        self.s.euler.show_note("boundaries", no_kappa_note(self.s.choice), row=2)
        self.check.refresh(wait=not self.s.background)
        self.preds.refresh_cloud()

    def _planes(self) -> list[tuple[int, float]]:
        kappa = self.s.choice.kappa
        return lo.boundary_planes(kappa, self.s.layout) if kappa is not None else []

    def build_sphere(self) -> None:
        """The sphere view's nodes, once (afterwards they are kept and updated)."""
        a, b = self.s.shown_axes()
        sphere = SphereView(self.s.scene_api, self.s.model.sphere_layout(), a, b, math.radians(self.s.settings.psi))
        sphere.active = self.s.settings.view == "sphere"
        for part in PARTS:
            sphere.visible[part] = bool(getattr(self.s.settings, f"show_{part}"))
        self.s.sphere = sphere
        self.s.sphere_poses = self.s.model.sphere_poses(sphere)
        sphere.show_points(self.s.base_colors(sphere))
        self._sphere_glyphs()
        self._sphere_notes()
        self.selection.refresh()
        self.preds.refresh_cloud()

    def _rebuild_glyphs(self) -> None:
        st = self.s.settings
        lay = self.s.layout
        g = self.s.glyph()
        self.s.shown_glyph = g
        idx = lo.glyph_subset(lay, st.sparsity, self.s.planes)
        self.s.euler.glyph_index = idx
        self.s.glyph_scale = lo.glyph_scale(g.radius, lay, idx)
        wxyz = lo.matrix_to_wxyz(self.s.glyph_rotations())
        shown = self.s.model.display_glyph(g, len(idx))
        click = functools.partial(self.selection.on_glyph_click, self.s.euler)
        self.s.euler.show_glyphs(shown.vertices, shown.faces, idx, wxyz, self.s.glyph_scale, self.check.glyph_colors(), click)
        if self.s.sphere is not None:
            self._sphere_glyphs()

    def _sphere_glyphs(self) -> None:
        sphere = self.s.sphere
        assert sphere is not None
        g = self.s.shown_glyph or self.s.glyph()
        shown = self.s.model.display_glyph(g, len(sphere.glyph_index))
        wxyz = lo.matrix_to_wxyz(self.s.glyph_rotations(sphere))
        click = functools.partial(self.selection.on_glyph_click, sphere)
        sphere.show_glyphs(shown.vertices, shown.faces, wxyz, sphere.glyph_scale(g.radius), self.check.glyph_colors(sphere), click)

    def _sphere_notes(self) -> None:
        if self.s.sphere is not None:
            st = self.s.settings
            _, _, label = shown_axis(self.s.choice.group, st.shown_axis)
            self.s.sphere.show_note("slice", sphere_note(len(self.s.sphere.layout), st.psi, label, st.component), row=0)

    def _update_sphere_slice(self) -> bool:
        """Bring the sphere's poses in line with the shown axis and in-plane angle; True when they changed."""
        sphere = self.s.sphere
        if sphere is None:
            return False
        a, b = self.s.shown_axes()
        psi = math.radians(self.s.settings.psi)
        if np.allclose(a, sphere.a) and np.allclose(b, sphere.b) and abs(psi - sphere.psi) < 1e-12:
            return False
        sphere.set_pose_slice(a, b, psi)
        self.s.sphere_poses = self.s.model.sphere_poses(sphere)
        return True

    def _send_colors(self, what: str) -> None:
        t0 = time.perf_counter()
        for v in self.s.views():
            v.set_colors(self.check.point_colors(v))
        if self.check.result is not None:
            self.check.show_violations()
        self._sphere_notes()
        self.s.timings.record(what, time.perf_counter() - t0)

    # ------------------------------------------------------------------------------------
    # public API (each call takes the lock)
    def set_class(self, name: str) -> None:
        """Switch the symmetry: a shipped class, ``custom:K``, or a group ``group:SPEC``.
        Colours, glyphs, boundary planes and the orbit change; the grid's positions stay on
        the client.  A component the new symmetry does not offer falls back to ``s_gamma``
        (kappa) or the first harmonic one."""
        with self.s.lock:
            t0 = time.perf_counter()
            choice = symmetry_choice(name, self.s.custom)  # raises on a bad name
            self.s.kappa_message = None  # what a typed kappa turned into, until the class changes
            if choice.name == self.s.settings.sym:
                return
            component = choice.default_component(self.s.settings.component)
            self.s.settings = self.s.settings.with_(sym=choice.name, component=component, check=self.s.settings.check and choice.cls is not None)
            had_check = self.check.result is not None
            self.check.clear()  # the old class's overlay (sends the new colours)
            self._update_sphere_slice()
            for v in self.s.views():
                if v is not self.s.euler or not had_check:
                    v.set_colors(self.check.point_colors(v))
            self.s.timings.record("class_colors", time.perf_counter() - t0)
            self.s.planes = self._planes()
            self._rebuild_glyphs()
            self.s.euler.show_boundaries(self.s.planes)
            self.s.euler.show_note("boundaries", no_kappa_note(choice), row=2)
            self._sphere_notes()
            self.check.refresh(wait=not self.s.background)
            self.selection.refresh()
            self.s.timings.record("class", time.perf_counter() - t0)
            self.s.emit("view")

    def set_kappa(self, text: str, source: str = "typed") -> SymmetryClass:
        """A class from a typed kappa (``1,1,6``): the shipped class with that kappa where one
        exists (``inf,inf,inf`` is SPHERE), else a custom class; raises on bad input.  A kappa
        whose fold is not valid on SO(3) (``1,3,1``: ``map`` refuses it) is explored with a
        warning in the note; ``source`` names where the kappa came from (``"detected"``)."""
        with self.s.lock:
            kappa = resolve(text if "," in text else f"custom:{text}").kappa
            shipped = classes_for_kappa(kappa)
            if shipped:
                cls = resolve(shipped[0])
            else:
                cls = SymmetryClass(name=f"custom:{format_kappa(kappa)}", kappa=kappa, space=self.s.settings.space, description="typed in")
                self.s.custom = cls
                self.s.option_added.emit(("class", cls.name))
            self.set_class(cls.name)
            fold = fold_problem(cls, frame_change=False)
            self.s.kappa_message = typed_kappa_note(kappa, shipped, source, fold.split("; use --")[0] + " (sarr-viz map refuses it)" if fold else None)
            self.s.emit("view")
            return cls

    def set_group(self, text: str) -> SymChoice:
        """A rotation group from a typed spec (``T``, ``D6``, ``T@0.1,0.2,0.3``,
        ``C4@axis=1,0,0``; SPEC §9); raises on a bad spec, naming it."""
        with self.s.lock:
            name = group_name(parse_typed_group(text))
            choice = symmetry_choice(name)
            self.s.option_added.emit(("class", name))
            self.set_class(name)
            return choice

    def set_component(self, component: str) -> None:
        """Colour by another component (SARR or harmonic): sends only the colours."""
        with self.s.lock:
            check_component(self.s.choice, component)
            if component == self.s.settings.component:
                return
            self.s.settings = self.s.settings.with_(component=component)
            self._send_colors("component")
            self.s.emit("colors")

    def set_cmap(self, cmap: str) -> None:
        """Another colormap for the signed components (cyclic ones are refused)."""
        with self.s.lock:
            if cmap not in COLORMAPS:
                raise InputError(f"unknown colormap {cmap!r}; choose from {', '.join(COLORMAPS)}")
            check_signed_cmap(cmap)
            if cmap == self.s.settings.cmap:
                return
            self.s.settings = self.s.settings.with_(cmap=cmap)
            self._send_colors("cmap")
            self.s.emit("colors")

    def set_space(self, space: str, step: float | None = None) -> None:
        """Another rotation grid: rebuilds the Euler box's points, glyphs, planes and instance cloud."""
        with self.s.lock:
            st = self.checked_step(space, step)
            if (space, st) == (self.s.settings.space, self.s.settings.step):
                return
            t0 = time.perf_counter()
            self.s.settings = self.s.settings.with_(space=space, step=st, sparsity=default_sparsity(space, st))
            self.selection.clear()
            self.rebuild_all()
            self.camera.point_camera()
            self.s.timings.record("space", time.perf_counter() - t0)
            self.s.emit("view")

    def checked_step(self, space: str, step: float | None) -> float:
        """The step a space change would use (``None``: the current one on the same space,
        else the space's default); InputError for an unknown space or step."""
        if space not in SPACES_SHOWN:
            raise InputError(f"unknown space {space!r}; choose from {', '.join(SPACES_SHOWN)}")
        steps = SPACE_STEPS[space]
        # A new space starts at its own default step (10 deg on SO(3): 46,656 poses; the
        # 5 deg grid's 373,248 are there to choose, not to stumble into).
        if step is not None:
            st = float(step)
        elif space == self.s.settings.space:
            st = self.s.settings.step
        else:
            st = default_step(space)
        if st not in steps:
            raise InputError(f"grid step {step} is not offered for {space}; choose from {', '.join(f'{s:g}' for s in steps)}")
        return st

    def set_view(self, kind: str) -> None:
        """Show the Euler box (``"euler"``) or the sphere of viewing directions (``"sphere"``).

        The other view's nodes stay (hidden) and are kept up to date, so switching back and
        forth rebuilds nothing; the sphere is built the first time it is shown."""
        with self.s.lock:
            if kind not in VIEWS:
                raise InputError(f"unknown view {kind!r}; choose from {', '.join(VIEWS)}")
            if kind == self.s.settings.view:
                return
            t0 = time.perf_counter()
            self.s.settings = self.s.settings.with_(view=kind)
            if kind == "sphere" and self.s.sphere is None:
                self.build_sphere()
            for v in self.s.views():
                v.set_active(v.kind == kind)
            self.camera.point_camera()
            self.s.timings.record("view", time.perf_counter() - t0)
            self.s.emit("view")

    def set_psi(self, degrees: float) -> None:
        """The sphere view's in-plane angle (degrees): new poses for every direction, so new
        colours and glyph poses (positions stay)."""
        with self.s.lock:
            psi = float(degrees)
            if not math.isfinite(psi):
                raise InputError(f"in-plane angle must be a finite number of degrees, got {degrees!r}")
            psi = psi % 360.0
            if psi == self.s.settings.psi:
                return
            t0 = time.perf_counter()
            self.s.settings = self.s.settings.with_(psi=psi)
            self._refresh_sphere_slice()
            if self.selection.selected_direction is not None and self.s.sphere is not None:
                self.selection.select_direction(self.selection.selected_direction)  # the selection takes the new ψ
            self.s.timings.record("psi", time.perf_counter() - t0)
            self.s.emit("colors")

    def set_shown_axis(self, axis: str) -> None:
        """The sphere view's shown model axis: ``main`` (the group's), ``x``, ``y`` or ``z``."""
        with self.s.lock:
            if axis not in SHOWN_AXES:
                raise InputError(f"unknown axis {axis!r}; choose from {', '.join(SHOWN_AXES)}")
            if axis == self.s.settings.shown_axis:
                return
            self.s.settings = self.s.settings.with_(shown_axis=axis)
            self._refresh_sphere_slice()
            self.selection.refresh_orbit()
            self.preds.refresh_cloud()
            self.preds.draw_track()
            self.s.emit("view")

    def _refresh_sphere_slice(self) -> None:
        if self.s.sphere is None or not self._update_sphere_slice():
            return
        self.s.sphere.set_colors(self.check.point_colors(self.s.sphere))
        self.s.sphere.set_glyph_poses(lo.matrix_to_wxyz(self.s.glyph_rotations(self.s.sphere)))
        self._sphere_notes()

    def set_object(self, obj: str) -> None:
        """Another glyph mesh (an asset, a ``--mesh`` file, an upload, or ``auto``)."""
        with self.s.lock:
            if obj == self.s.settings.obj:
                return
            old = self.s.settings
            self.s.settings = self.s.settings.with_(obj=obj)
            try:
                self._rebuild_glyphs()
            except Exception:
                self.s.settings = old
                raise
            self.selection.refresh()
            self.s.emit("view")

    def upload_mesh(self, name: str, content: bytes) -> str:
        """Validate, load, centre and select an uploaded mesh and detect its symmetry group
        (:func:`sarr_viz.geometry.detect.detect_symmetry`) and its group vs the tolerance
        (``tolerance_sweep``, the panel's plot); returns its object key."""
        with self.s.lock:
            up = load_uploaded_mesh(name, content)
            key = f"upload:{up.name}"
            glyph = glyph_from_mesh(key, up.display, f"upload {up.name}")
            detection, problem, sweep = None, None, None
            try:
                detection = detect_symmetry(up.mesh)
                detection.units = up.units.to_json() if up.units is not None else None
                sweep = tolerance_sweep(up.mesh)
            except SarrVizError as exc:
                problem = str(exc)
            self.s.uploads[key] = UploadInfo(glyph, up.offset_mm, detection, problem, sweep)
            self.s.option_added.emit(("object", key))
            self.s.settings = self.s.settings.with_(obj="")  # force the rebuild even on re-upload
            self.set_object(key)
            return key

    def upload_info(self) -> UploadInfo | None:
        """The current object's upload record (None for a shipped or ``--mesh`` glyph)."""
        return self.s.uploads.get(self.s.settings.obj)

    def _detection(self) -> SymmetryDetection:
        up = self.upload_info()
        if up is None or up.detection is None:
            raise InputError("no detected symmetry: upload a mesh first (Object → Upload mesh)")
        return up.detection

    def use_detected_kappa(self) -> SymmetryClass:
        """Explore the current upload with the kappa detected on it (where the kappa is the
        whole group; else InputError saying what it covers: use :meth:`use_detected_group`)."""
        with self.s.lock:
            det = self._detection()
            if not det.kappa_exact:
                raise InputError(f"the detected kappa {det.kappa_str} is not the object's symmetry: {det.covers}; use the detected group")
            return self.set_kappa(format_kappa(det.kappa), source="detected")

    def use_detected_group(self) -> SymChoice:
        """Explore the current upload with the full rotation group detected on it."""
        with self.s.lock:
            det = self._detection()
            name = group_name(det.group)
            choice = symmetry_choice(name)
            self.s.option_added.emit(("class", name))
            self.set_class(name)
            return choice

    def set_sparsity(self, sparsity: Sequence[int]) -> None:
        with self.s.lock:
            sp = tuple(max(1, int(s)) for s in sparsity)
            if len(sp) != 3:
                raise InputError(f"sparsity needs 3 values (alpha, beta, gamma), got {len(sp)}")
            if sp == self.s.settings.sparsity:
                return
            self.s.settings = self.s.settings.with_(sparsity=sp)
            self._rebuild_glyphs()
            self.s.emit("view")

    def set_glyph_pose(self, mode: str) -> None:
        with self.s.lock:
            if mode not in ("raw", "canonic"):
                raise InputError(f"glyph pose must be raw or canonic, got {mode!r}")
            if mode == self.s.settings.glyph_pose:
                return
            self.s.settings = self.s.settings.with_(glyph_pose=mode)
            for v in self.s.views():
                v.set_glyph_poses(lo.matrix_to_wxyz(self.s.glyph_rotations(v)))
            self.s.emit("view")

    def set_check(self, on: bool, wait: bool | None = None) -> dict[str, int]:
        """Mark the P2/P4 violations of ``sarr-viz check``; returns the counts (empty while
        the check still runs in the background; ``wait`` forces computing it now)."""
        with self.s.lock:
            on = bool(on)
            choice = self.s.choice
            if on and choice.cls is None:
                raise InputError(f"the P2/P4 check measures SARR, and {choice.name} ({choice.group.type_name}) has no kappa")
            if on != self.s.settings.check or (on and self.check.result is None and not self.check.running):
                self.s.settings = self.s.settings.with_(check=on)
                self.check.refresh(wait=not self.s.background if wait is None else wait)
                self.selection.refresh(scene=False)
                self.s.emit("check")
            return dict(self.check.counts) if on else {}

    def set_visible(self, part: Part, on: bool) -> None:
        with self.s.lock:
            key = f"show_{part}"
            if not hasattr(self.s.settings, key):
                raise InputError(f"unknown scene part {part!r}")
            self.s.settings = self.s.settings.with_(**{key: bool(on)})
            for v in self.s.views():
                v.set_visible(part, bool(on))
            self.s.emit("view")

