"""Ask a browser which WebGL renderer it uses (a GPU, or a software rasteriser).

viser's client detects software WebGL (it shows a notification) but does not tell the
server.  The explorer's panel carries a tiny HTML element whose image fails to load on
purpose; its ``onerror`` handler reads the renderer string (``WEBGL_debug_renderer_info``)
and stores it, tagged with a per-tab token, in the page's localStorage under the prefix
viser's own localStorage API uses.  The server then reads it back with
``client.local_storage.get_item`` (:func:`read_renderer`).
"""

from __future__ import annotations

import time
import uuid
from typing import Any

__all__ = ["STORAGE_KEY", "new_token", "probe_html", "read_renderer"]

STORAGE_KEY = "sarr_viz_webgl"
_VISER_PREFIX = "viser-user:"  # what viser's client puts before keys of its localStorage API

_JS = (
    "(function(){var r='unknown';try{var c=document.createElement('canvas');"
    "var g=c.getContext('webgl2')||c.getContext('webgl');"
    "if(g){var e=g.getExtension('WEBGL_debug_renderer_info');"
    "r=e?g.getParameter(e.UNMASKED_RENDERER_WEBGL):g.getParameter(g.RENDERER);}else{r='none';}"
    "}catch(x){r='error';}"
    "try{localStorage.setItem('{key}','{token}|'+r);}catch(x){}})()"
)


def new_token() -> str:
    """A random tag that ties a stored answer to one tab's panel."""
    return uuid.uuid4().hex


def probe_html(token: str) -> str:
    """The HTML element that makes the browser store its WebGL renderer (invisible)."""
    if not token.isalnum():
        raise ValueError(f"token must be alphanumeric, got {token!r}")
    js = _JS.replace("{key}", _VISER_PREFIX + STORAGE_KEY).replace("{token}", token)
    return f'<img src="data:," alt="" width="1" height="1" style="opacity:0;position:absolute" onerror="{js}">'


def read_renderer(client: Any, token: str, timeout: float = 15.0, poll: float = 0.25) -> str | None:
    """The renderer string the tab with ``token`` stored, or None if it does not answer in time.

    Args:
        client: a viser ``ClientHandle``.
        token: the token passed to :func:`probe_html` for this tab.
        timeout: seconds to wait in all.
        poll: seconds between reads.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            value = client.local_storage.get_item(STORAGE_KEY, timeout=max(poll, 1.0))
        except TimeoutError:
            continue  # a busy page answers late
        except RuntimeError:
            return None  # disconnected, or localStorage blocked
        if value and value.startswith(token + "|"):
            return value.split("|", 1)[1]
        time.sleep(poll)
    return None
