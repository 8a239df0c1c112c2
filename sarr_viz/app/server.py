"""Start and stop the explorer: a viser server with one :class:`Session` per browser tab.

``sarr-viz serve`` calls :func:`serve`.  The server binds ``127.0.0.1`` unless told otherwise
(viser's own default is every interface), moves to the next free port when the asked one
is taken, and prints one flushed line ``sarr-viz explorer ready: http://HOST:PORT`` once a
client could connect.  :meth:`ExplorerServer.wait` blocks until Ctrl-C and then stops
cleanly.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import socket
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Sequence, TextIO

from ..errors import InputError
from ..geometry import ASSETS_DIR
from ..symmetry import parse_group, resolve
from .choice import check_component, group_name, is_group_name, symmetry_choice
from .files import FileAccess
from .gui import ExplorerGui, colorbar_for
from .model import DEFAULT_POINT_BUDGET, Model
from .predictions import load_prediction_set
from .session import Session
from .state import SPACE_STEPS, VIEWS, ViewSettings, default_sparsity, default_step
from .webgl import new_token, read_renderer

__all__ = ["ExplorerServer", "serve", "serve_from_options", "initial_settings", "READY_PREFIX", "find_port"]

READY_PREFIX = "sarr-viz explorer ready: "
PORT_TRIES = 100  # ports tried upwards from --port before giving up


def _bind_error(host: str, port: int) -> OSError | None:
    """Try to bind a TCP socket at ``(host, port)``: None if it worked, else the error."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        return exc
    family, kind, proto, _, addr = infos[0]
    with socket.socket(family, kind, proto) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(addr)
        except OSError as exc:
            return exc
    return None


def find_port(host: str, port: int, tries: int = PORT_TRIES) -> int:
    """The first port from ``port`` up that ``host`` can bind (0: one the OS picks).

    Raises:
        InputError: in one line, naming the value: a port outside 0..65535, a host that does
            not resolve or is not an address of this machine, or no free port in ``tries``.
    """
    if not 0 <= int(port) <= 65535:
        raise InputError(f"--port {port}: must lie in 0..65535")
    for p in range(int(port), min(int(port) + tries, 65536)) if port else [0]:
        err = _bind_error(host, p)
        if err is None:
            return p
        if isinstance(err, socket.gaierror):
            raise InputError(f"--host {host}: cannot resolve it ({err.strerror or err})")
        if err.errno != errno.EADDRINUSE:
            raise InputError(f"--host {host}: cannot listen there ({err.strerror or err}); use 127.0.0.1 or an address of this machine")
    raise InputError(f"--port {port}: no free port in {port}..{min(int(port) + tries, 65536) - 1} on {host}")


class ExplorerServer:
    """A running explorer.

    Attributes:
        viser: the ``viser.ViserServer``.
        model: what the sessions share.
        sessions: ``{client_id: Session}`` of the connected clients.
        host, port, url: where it listens (``port`` is the one actually bound).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        meshes: Sequence[str | os.PathLike] = (),
        data_root: str | os.PathLike | None = None,
        environment_map: bool = True,
        settings: ViewSettings | None = None,
        verbose: bool = False,
        point_budget: int = DEFAULT_POINT_BUDGET,
    ) -> None:
        import viser

        # viser itself retries the next port on any bind error, forever for a host that
        # is not ours: check host and port here, and hand viser a port that binds.
        free = find_port(host, port)
        files = FileAccess.build(data_root, [ASSETS_DIR], meshes)
        self.model = Model(files, meshes, environment_map=environment_map, point_budget=point_budget)
        self.settings = settings or ViewSettings()
        self.sessions: dict[int, Session] = {}
        self.panels: dict[int, ExplorerGui] = {}
        self.preloaded: Any = None
        self._lock = threading.Lock()
        self._connected = threading.Condition(self._lock)
        # viser prints a banner with its own URL; ours is the one line users and scripts read.
        with contextlib.redirect_stdout(io.StringIO()):
            self.viser = viser.ViserServer(host=host, port=free, verbose=verbose)
        self.host = host
        self.port = int(self.viser.get_port())
        self.viser.scene.world_axes.visible = False
        self.viser.gui.configure_theme(control_width="large", show_logo=False, show_share_button=False)
        self.viser.on_client_connect(self._on_connect)
        self.viser.on_client_disconnect(self._on_disconnect)
        self.viser.scene.on_click()(self._on_scene_click)
        self._stopped = False
        # The first page's grid, colours and glyph, computed while the ready line goes out.
        self._warm = threading.Thread(target=self._warm_up, name="sarr-viz-warm", daemon=True)
        self._warm.start()

    def _warm_up(self) -> None:
        try:
            self.model.warm(self.settings)
            colorbar_for(self.settings.cmap, self.settings.component)  # imports matplotlib's colour bar
        except Exception:  # the first client computes (and reports) it instead
            traceback.print_exc()

    @property
    def url(self) -> str:
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        if ":" in host and not host.startswith("["):
            host = f"[{host}]"
        return f"http://{host}:{self.port}"

    # -- clients ---------------------------------------------------------------------------
    def _on_connect(self, client: Any) -> None:
        # A plain def: viser runs it in its thread pool, so a slow first build for one
        # tab never stalls the others.
        token = new_token()
        try:
            session = Session(self.model, client.scene, client=client, settings=self.settings)
            panel = ExplorerGui(session, client.gui, webgl_token=token)
        except Exception as exc:  # keep serving the other tabs
            traceback.print_exc()
            try:
                client.add_notification("sarr-viz", f"could not build the scene: {exc}", color="red")
            except Exception:
                pass
            return
        if self.preloaded is not None:
            session.guarded(lambda: session.show_prediction_set(self.preloaded))
        with self._connected:
            if client.client_id not in self.viser.get_clients():
                return  # the tab closed while its scene was being built
            self.sessions[client.client_id] = session
            self.panels[id(session)] = panel
            self._connected.notify_all()
        renderer = read_renderer(client, token)
        if renderer is not None:
            session.guarded(lambda: session.set_renderer(renderer))

    def panel(self, session: Session) -> ExplorerGui:
        """The control panel of a session (tests read its widgets)."""
        return self.panels[id(session)]

    def _on_disconnect(self, client: Any) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is not None:
                self.panels.pop(id(session), None)
        if session is not None:
            session.close()

    def _on_scene_click(self, event: Any) -> None:
        session = self.sessions.get(event.client_id)
        if session is None or event.ray_origin is None:
            return
        session.on_scene_click(event.ray_origin, event.ray_direction)

    def preload_predictions(
        self, gt: str | None, pred: str, dataset: str | None = None, classes: str | None = None, models: str | None = None,
        targets: str | None = None, bop: str | None = None, split: str = "test", vsd: bool = False,
    ) -> None:
        """Open these files in the predictions panel of every client (checked now); with ``bop``
        the ground truth is that dataset's split and the panel shows BOP's errors."""
        files = self.model.files
        paths = [Path(p).resolve() for p in (gt, pred, classes, targets) if p]
        for p in paths:
            if not p.is_file():
                raise InputError(f"{p}: no such file")
            if not files.allowed(p):
                files.files.append(p)
        if models:
            mdir = Path(models).resolve()
            if not mdir.is_dir():
                raise InputError(f"--models {models}: not a folder")
            if not any(mdir == r or mdir.is_relative_to(r) for r in files.roots):
                files.roots.append(mdir)
        # Score once now: a bad file is a start-up error, and each tab reuses the result.
        self.preloaded = load_prediction_set(
            files.resolve(str(Path(gt).resolve())) if gt else None, files.resolve(str(Path(pred).resolve())), dataset=dataset,
            classes=files.resolve(str(Path(classes).resolve())) if classes else None,
            models=Path(models).resolve() if models else None,
            targets=files.resolve(str(Path(targets).resolve())) if targets else None,
            bop=Path(bop).resolve() if bop else None, split=split, vsd=vsd,
        )

    def wait_for_session(self, timeout: float = 30.0, count: int = 1) -> list[Session]:
        """Block until ``count`` clients have their scene built (tests use this)."""
        deadline = time.monotonic() + timeout
        with self._connected:
            while len(self.sessions) < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"{len(self.sessions)} of {count} client(s) connected within {timeout:.0f} s")
                self._connected.wait(left)
            return list(self.sessions.values())

    def headless_session(self, settings: ViewSettings | None = None, build_gui: bool = True) -> Session:
        """A session on the server-wide scene and GUI (no browser needed): for tests,
        benchmarks and scripts; every client that connects also sees it.  With
        ``build_gui`` its panel is :meth:`panel` ``(session)``."""
        session = Session(self.model, self.viser.scene, client=None, settings=settings or self.settings, initial_camera=self.viser.initial_camera)
        if build_gui:
            self.panels[id(session)] = ExplorerGui(session, self.viser.gui)
        return session

    # -- lifecycle ---------------------------------------------------------------------------
    def announce(self, stream: TextIO | None = None) -> None:
        """Print the one ready line (flushed)."""
        out = stream or sys.stdout
        print(f"{READY_PREFIX}{self.url}", file=out, flush=True)

    def stop(self) -> None:
        if self._stopped:
            return
        self._stopped = True
        with contextlib.redirect_stdout(io.StringIO()):
            self.viser.stop()

    def serve_forever(self) -> None:
        """Print the ready line, then serve until Ctrl-C (what ``sarr-viz serve`` does)."""
        try:
            self.announce()
            self.wait()
        except KeyboardInterrupt:  # Ctrl-C right after the ready line, before wait() began
            self.stop()

    def run(self, headless: Callable[[Session], Any] | None = None) -> Any:
        """Serve browsers until Ctrl-C, or, given ``headless``, call it with a session on
        the server-wide scene (no browser) and stop: how ``apps/`` run their ``--smoke``."""
        if headless is None:
            self.serve_forever()
            return None
        try:
            return headless(self.headless_session())
        finally:
            self.stop()

    def wait(self) -> None:
        """Serve until Ctrl-C (KeyboardInterrupt), then stop."""
        try:
            while not self._stopped:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def __enter__(self) -> "ExplorerServer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def serve(
    host: str = "127.0.0.1",
    port: int = 8080,
    meshes: Sequence[str | os.PathLike] = (),
    data_root: str | os.PathLike | None = None,
    environment_map: bool = True,
    settings: ViewSettings | None = None,
    block: bool = True,
    stream: TextIO | None = None,
    point_budget: int = DEFAULT_POINT_BUDGET,
) -> ExplorerServer:
    """Start the explorer and print its ready line; with ``block`` serve until Ctrl-C.

    Args:
        host: interface to bind (``127.0.0.1``: this machine only; ``0.0.0.0``: all).
        port: port to try first; the next free one is used when it is taken.
        meshes: mesh files offered as glyphs (``--mesh``).
        data_root: folder the browser may read CSVs, class maps and models from.
        environment_map: viser's image-based lighting on clients with GPU WebGL (never on
            software WebGL; False: never).
        settings: the first view (default T-LESS class II on ``T``).
        block: wait for Ctrl-C (False returns the running server).
        point_budget: most points sent to one browser (larger grids send the box's faces).

    Returns:
        The :class:`ExplorerServer` (already stopped when ``block``).
    """
    server = ExplorerServer(host, port, meshes, data_root, environment_map, settings, point_budget=point_budget)
    if block:
        server.serve_forever()
    else:
        server.announce(stream)
    return server


def _command_line_group(sym: str) -> str:
    """``group:FILE.json`` read here (the command line may name files, the browser may not) and
    returned as the settings name of its group (``group:SPEC``); any other ``group:`` name as is."""
    body = sym[len("group:"):].strip()
    if body.lower().endswith(".json") or "/" in body or os.sep in body:
        return group_name(parse_group(sym))
    return sym


def initial_settings(
    sym: str = "tless:II", space: str | None = None, step: float | None = None, component: str = "s_gamma", view: str = "euler"
) -> ViewSettings:
    """The first view from command-line style options (validated: InputError on bad values).

    ``sym`` is a class name or kappa, or a group ``group:SPEC`` (:mod:`sarr_viz.app.choice`);
    ``component`` a SARR or harmonic (``h:l4 m0``) component it offers; ``view`` ``euler`` or ``sphere``."""
    name = _command_line_group(sym) if is_group_name(sym) else resolve(sym).name
    choice = symmetry_choice(name)
    cls = choice.cls
    if space is None:
        own = cls.space if cls is not None and not is_group_name(name) else "so3"
        space = "T" if name.startswith("tless:") and own == "T" else ("T1" if own == "T1" else "so3")
    if space not in SPACE_STEPS:
        raise InputError(f"unknown space {space!r}; choose from {', '.join(SPACE_STEPS)}")
    st = float(step) if step is not None else default_step(space)
    if st not in SPACE_STEPS[space]:
        raise InputError(f"--step {step:g} is not offered for {space}; choose from {', '.join(f'{s:g}' for s in SPACE_STEPS[space])}")
    if component == "s_gamma" and choice.cls is None and choice.harmonic:
        component = choice.harmonic[0]  # the default component of a group without a kappa
    check_component(choice, component)
    if view not in VIEWS:
        raise InputError(f"unknown view {view!r}; choose from {', '.join(VIEWS)}")
    return ViewSettings(sym=name, space=space, step=st, component=component, sparsity=default_sparsity(space, st), view=view)


def _check_bop_options(gt: str | None, pred: str | None, bop: str | None, vsd: bool) -> None:
    """``--bop DIR`` replaces ``--gt`` and needs ``--pred``; ``--vsd`` needs ``--bop``."""
    if bop is not None and gt is not None:
        raise InputError("--gt and --bop exclude each other: with --bop the split's scene_gt.json is the ground truth")
    if bop is not None and pred is None:
        raise InputError("--bop needs --pred PRED.csv (the predictions to show)")
    if vsd and bop is None:
        raise InputError("--vsd needs --bop DATASET_DIR (VSD reads its depth images and models)")


def serve_from_options(
    host: str = "127.0.0.1",
    port: int = 8080,
    meshes: Sequence[str] = (),
    data_root: str | None = None,
    sym: str = "tless:II",
    space: str | None = None,
    step: float | None = None,
    component: str = "s_gamma",
    gt: str | None = None,
    pred: str | None = None,
    dataset: str | None = None,
    classes: str | None = None,
    models: str | None = None,
    environment_map: bool = True,
    block: bool = True,
    targets: str | None = None,
    point_budget: int | None = None,
    view: str = "euler",
    bop: str | None = None,
    split: str = "test",
    vsd: bool = False,
) -> ExplorerServer:
    """What ``sarr-viz serve`` does: validate the options, start, print the ready line, wait."""
    settings = initial_settings(sym, space, step, component, view)
    _check_bop_options(gt, pred, bop, vsd)
    if bop is None and (gt is None) != (pred is None):
        raise InputError("--gt and --pred go together")
    if gt is not None and dataset is None and classes is None:
        raise InputError("--gt/--pred need the objects' classes: --dataset tless|itodd or --classes FILE.json")
    if targets is not None and gt is None:
        raise InputError("--targets needs --gt and --pred")
    budget = DEFAULT_POINT_BUDGET if point_budget is None else point_budget
    server = ExplorerServer(host, port, meshes, data_root, environment_map, settings, point_budget=budget)
    if gt is not None or bop is not None:
        try:
            server.preload_predictions(gt, pred, dataset=dataset, classes=classes, models=models, targets=targets,  # type: ignore[arg-type]
                                       bop=bop, split=split, vsd=vsd)
        except Exception:
            server.stop()
            raise
    if block:
        server.serve_forever()
    else:
        server.announce()
    return server
