"""The interactive explorer (``sarr-viz serve``): a viser web app.

viser is imported when a server starts, pyrender when a pose is first rendered::

    from sarr_viz.app import serve
    server = serve(port=8080, block=False)   # prints "sarr-viz explorer ready: http://127.0.0.1:8080"
    ...
    server.stop()

Modules, lowest first (each imports only those before it): :mod:`.state` (settings,
caches), :mod:`.events` (callback lists), :mod:`.files` (what the browser may read),
:mod:`.layout` (pure placement maths of the Euler box), :mod:`.scene` (views: the viser
nodes), :mod:`.text` (wording), :mod:`.inspect` (one pose: values, images, why it fails),
:mod:`.model` (what sessions share), :mod:`.predictions`, the session's parts
(:mod:`.sessionstate` the shared state, :mod:`.camera`, :mod:`.checkoverlay`,
:mod:`.selection`, :mod:`.predpanel`, :mod:`.controls`), :mod:`.session` (per-client state
and API, a facade over those parts; notifies listeners), :mod:`.webgl`, :mod:`.gui` (the panel, subscribes to a
session), :mod:`.server` (start/stop, one session and panel per browser tab).
"""

from __future__ import annotations

from .model import Model
from .server import ExplorerServer, initial_settings, serve, serve_from_options
from .session import Session
from .state import ViewSettings

__all__ = ["serve", "serve_from_options", "ExplorerServer", "Session", "Model", "ViewSettings", "initial_settings"]
