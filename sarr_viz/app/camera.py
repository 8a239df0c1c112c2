"""A session's camera and lights: framing the view shown, and image-based lighting on a GPU.

:class:`CameraLights` owns what the client's renderer is (``renderer``), whether the
environment map is on (``environment_on``) and the hemisphere light standing in for it
(``hemisphere``); it reads the view shown, the layout and the client from the
:class:`~sarr_viz.app.sessionstate.SessionState`.
"""

from __future__ import annotations

from typing import Any

from . import layout as lo
from .sessionstate import SessionState
from .sphere import sphere_camera
from .sphereview import SphereView

__all__ = ["CameraLights", "is_software_renderer", "SOFTWARE_RENDERERS"]

SOFTWARE_RENDERERS = ("swiftshader", "llvmpipe", "softpipe", "software")


def is_software_renderer(renderer: str) -> bool:
    """Whether a WebGL renderer string names a CPU rasteriser (as viser's own warning checks)."""
    r = renderer.lower()
    return any(word in r for word in SOFTWARE_RENDERERS)


class CameraLights:
    """The camera and the lights of one session's scene (``s``: the shared state)."""

    def __init__(self, s: SessionState) -> None:
        self.s = s
        self.renderer: str | None = None
        self.environment_on = False
        self.hemisphere: Any = None

    def configure_lights(self) -> None:
        """No shadow maps (extra render passes, slow under software WebGL); no environment
        map until the client says its WebGL runs on a GPU (:meth:`set_renderer`): a
        hemisphere light keeps the glyphs' shaded sides readable meanwhile."""
        scene = self.s.scene_api
        scene.configure_default_lights(enabled=True, cast_shadow=False)
        if self.s.client is None and self.s.model.environment_map:
            self.environment_on = True  # the server-wide scene keeps viser's default
            return
        scene.configure_environment_map(None)
        self.hemisphere = scene.add_light_hemisphere(
            "/sarr/lights/hemisphere", sky_color=(255, 255, 255), ground_color=(120, 120, 130), intensity=1.6
        )

    def point_camera(self, view: str = "default") -> None:
        """Frame the view shown in the part of the canvas the control panel leaves free."""
        fov = 0.9  # viser's default vertical field of view is about 50 degrees
        if self.s.client is not None:
            fov = float(self.s.client.camera.fov) or fov
        if isinstance(self.s.view, SphereView):
            pose = sphere_camera(self.s.view.layout, fov, view)
        else:
            pose = lo.camera_pose(self.s.layout, fov, view)
        if self.s.client is not None:
            cam = self.s.client.camera
            with self.s.client.atomic():
                cam.up_direction = pose.up
                cam.position = pose.position
                cam.look_at = pose.look_at
        elif self.s.initial_camera is not None:
            self.s.initial_camera.position = pose.position
            self.s.initial_camera.look_at = pose.look_at
            self.s.initial_camera.up = pose.up

    def reset_camera(self) -> None:
        """Back to the default camera of the current view."""
        with self.s.lock:
            self.point_camera("default")

    def front_view(self) -> None:
        """The flat alpha-gamma view of the paper's Fig. 2 (looking along +beta); on the sphere, looking along +y."""
        with self.s.lock:
            self.point_camera("front")

    def set_renderer(self, renderer: str) -> None:
        """What the client reported as its WebGL renderer: on a GPU (and with the server's
        environment map allowed) turn image-based lighting on; on a software rasteriser
        keep it off (it stalls such a page for seconds)."""
        with self.s.lock:
            self.renderer = str(renderer)
            if not is_software_renderer(self.renderer) and self.s.model.environment_map and not self.environment_on:
                self.s.scene_api.configure_environment_map()
                if self.hemisphere is not None:
                    self.hemisphere.remove()
                    self.hemisphere = None
                self.environment_on = True
            self.s.emit("renderer")

