"""The interactive explorer (``sarr-viz serve``): a viser web app.

Heavy imports (viser, pyrender) happen only when a server or session is created::

    from sarr_viz.app import serve
    server = serve(port=8080, block=False)   # prints "sarr-viz explorer ready: http://127.0.0.1:8080"
    ...
    server.stop()

Modules: :mod:`.server` (start/stop, one :class:`~.session.Session` per browser tab),
:mod:`.session` (per-client API), :mod:`.scene` (the 3D scene), :mod:`.gui` (the panel),
:mod:`.state` (settings, caches), :mod:`.inspect`, :mod:`.predictions`, :mod:`.files`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["serve", "serve_from_options", "ExplorerServer", "Session", "Model", "ViewSettings", "initial_settings"]


def __getattr__(name: str) -> Any:
    if name in ("serve", "serve_from_options", "ExplorerServer", "initial_settings"):
        from . import server

        return getattr(server, name)
    if name in ("Session", "Model"):
        from . import session

        return getattr(session, name)
    if name == "ViewSettings":
        from .state import ViewSettings

        return ViewSettings
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
