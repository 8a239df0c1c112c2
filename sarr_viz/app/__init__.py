"""The interactive explorer (``sarr-viz serve``): a viser web app.

Heavy imports (viser, pyrender) happen only when a server or session is created::

    from sarr_viz.app import serve
    server = serve(port=8080, block=False)   # prints "sarr-viz explorer ready: http://127.0.0.1:8080"
    ...
    server.stop()

Modules, lowest first (each imports only those before it): :mod:`.state` (settings,
caches), :mod:`.events` (callback lists), :mod:`.files` (what the browser may read),
:mod:`.layout` (pure placement maths of the Euler box), :mod:`.scene` (views: the viser
nodes), :mod:`.text` (wording), :mod:`.inspect` (one pose: values, images, why it fails),
:mod:`.model` (what sessions share), :mod:`.predictions`, :mod:`.session` (per-client state
and API; notifies listeners), :mod:`.webgl`, :mod:`.gui` (the panel, subscribes to a
session), :mod:`.server` (start/stop, one session and panel per browser tab).
"""

from __future__ import annotations

from typing import Any

__all__ = ["serve", "serve_from_options", "ExplorerServer", "Session", "Model", "ViewSettings", "initial_settings"]


def __getattr__(name: str) -> Any:
    if name in ("serve", "serve_from_options", "ExplorerServer", "initial_settings"):
        from . import server

        return getattr(server, name)
    if name == "Session":
        from .session import Session

        return Session
    if name == "Model":
        from .model import Model

        return Model
    if name == "ViewSettings":
        from .state import ViewSettings

        return ViewSettings
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
