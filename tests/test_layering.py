"""The package's layers (docs/architecture.md): imports go downward only, and never in a circle.

Every ``import`` and ``from ... import`` between the package's own modules counts, at the top
of a file or inside a function alike (a lazy import is still a dependency).  For cycles,
package ``__init__`` re-exports are left out, as the shared hook does; for the direction of
imports they count (importing ``sarr_viz.geometry`` is importing the geometry layer).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "sarr_viz"

# Rank of each module (longest matching prefix wins); a module may import only modules of a
# rank no higher than its own.  The same table is drawn in docs/architecture.md.
LAYERS: dict[str, int] = {
    "sarr_viz.errors": 0,
    "sarr_viz._backend": 0,
    "sarr_viz.io.atomic": 0,
    "sarr_viz.io.jsonfile": 0,
    "sarr_viz.resources": 0,
    "sarr_viz.groups": 1,
    "sarr_viz.symmetry": 2,
    "sarr_viz.sarr": 3,
    "sarr_viz.sarr_torch": 3,
    "sarr_viz.harmonic": 3,
    "sarr_viz.conversions": 3,
    "sarr_viz.grids": 4,
    "sarr_viz.metrics": 4,
    "sarr_viz.amgpd": 4,
    "sarr_viz.bop_metrics": 4,
    "sarr_viz.colors": 4,
    "sarr_viz.orbits": 4,
    "sarr_viz.io": 5,
    "sarr_viz.io.bop": 5,
    "sarr_viz.io.bop_table": 5,
    "sarr_viz.io.bop_write": 5,
    "sarr_viz.io.bop_targets": 5,
    "sarr_viz.render": 5,
    "sarr_viz.geometry": 6,
    "sarr_viz.analysis": 7,
    "sarr_viz.mapping": 7,
    "sarr_viz.evaluate": 7,
    "sarr_viz.evaluate.inputs": 7,
    "sarr_viz.evaluate.result": 7,
    "sarr_viz.evaluate.scoring": 7,
    "sarr_viz.bop_eval": 7,
    "sarr_viz.track": 7,
    "sarr_viz.representations": 7,
    "sarr_viz.datasets": 8,
    "sarr_viz.plot": 9,
    "sarr_viz.app": 9,
    # the session's parts (issue 22): its shared state, then the collaborators, then the facade
    "sarr_viz.app.sessionstate": 9,
    "sarr_viz.app.camera": 9,
    "sarr_viz.app.checkoverlay": 9,
    "sarr_viz.app.selection": 9,
    "sarr_viz.app.predpanel": 9,
    "sarr_viz.app.controls": 9,
    "sarr_viz.app.session": 9,
    "sarr_viz.train": 9,
    "sarr_viz.cli": 10,
}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        rel = p.relative_to(PKG.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        out[name] = p
    return out


def _edges(mods: dict[str, Path], with_packages: bool = False) -> dict[str, set[str]]:
    """Import edges; package ``__init__`` targets only ``with_packages`` (never the root)."""
    edges: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        pkg = m if p.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                for a in node.names:
                    targets.append(next((c for c in (f"{base}.{a.name}", base) if c in mods), ""))
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            for t in targets:
                is_pkg = t in mods and mods[t].name == "__init__.py"
                if t in mods and t != m and t != "sarr_viz" and (with_packages or not is_pkg):
                    edges[m].add(t)
    return edges


def _rank(module: str) -> int | None:
    best = None
    for prefix, rank in LAYERS.items():
        if module == prefix or module.startswith(prefix + "."):
            if best is None or len(prefix) > len(best[0]):
                best = (prefix, rank)
    return None if best is None else best[1]


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


@pytest.fixture(scope="module")
def graph() -> tuple[dict[str, Path], dict[str, set[str]]]:
    mods = _modules()
    return mods, _edges(mods)


@pytest.fixture(scope="module")
def package_graph() -> dict[str, set[str]]:
    return _edges(_modules(), with_packages=True)


def test_the_package_has_no_import_cycles(graph):
    _, edges = graph
    assert _cycles(edges) == []


def test_every_module_has_a_layer(graph):
    mods, _ = graph
    missing = [m for m in mods if m not in ("sarr_viz", "sarr_viz.__main__") and _rank(m) is None]
    assert missing == [], "add these modules to LAYERS (and docs/architecture.md)"


def test_imports_go_downward_only(package_graph):
    edges = package_graph
    upward = [
        f"{m} ({_rank(m)}) imports {t} ({_rank(t)})"
        for m, targets in edges.items()
        for t in targets
        if _rank(m) is not None and _rank(t) is not None and _rank(t) > _rank(m)  # type: ignore[operator]
    ]
    assert upward == []


def test_the_group_maths_reads_no_files(package_graph):
    """``groups`` (layer 1) imports nothing of ``io``: group files are read a layer up, in ``symmetry``."""
    assert sorted(t for t in package_graph["sarr_viz.groups"] if t.startswith("sarr_viz.io")) == []
    assert "open(" not in (PKG / "groups.py").read_text(encoding="utf-8")


# The session's parts, lowest first: each imports only those before it (the shared state
# knows no collaborator; a collaborator reaches a later one only through a callback).
SESSION_PARTS = ["sessionstate", "camera", "checkoverlay", "selection", "predpanel", "controls", "session"]


def test_the_session_parts_import_in_order(graph):
    _, edges = graph
    parts = [f"sarr_viz.app.{p}" for p in SESSION_PARTS]
    later = [f"{m} imports {t}" for i, m in enumerate(parts) for t in sorted(edges[m]) if t in parts[i + 1:]]
    assert later == []


def test_the_cycle_finder_finds_a_cycle():
    """The oracle itself: a two-module loop and a three-module loop are reported."""
    edges = {"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"e"}, "e": {"c"}, "f": set()}
    assert sorted(_cycles(edges)) == [["a", "b"], ["c", "d", "e"]]


def _function_level_own_imports(source: str) -> list[tuple[int, str]]:
    """``(line, text)`` of every import of the package's own modules inside a function that is not
    marked ``# lazy: <reason>`` (a heavy backend such as torch that ``--help`` should not load)."""
    lines = source.splitlines()
    found = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            own = (isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("sarr_viz"))) or (
                isinstance(node, ast.Import) and any(a.name.startswith("sarr_viz") for a in node.names)
            )
            text = " ".join(lines[node.lineno - 1 : node.end_lineno]) if own else ""
            if own and "# lazy:" not in text:
                found.append((node.lineno, text.strip()))
    return sorted(set(found))


def test_own_modules_are_imported_at_the_top(graph):
    """A dependency between the package's modules shows at the top of the file; inside a function
    only where it is marked ``# lazy:`` with its reason (it pulls torch into ``--help``)."""
    mods, _ = graph
    hidden = [f"{p.relative_to(PKG.parent)}:{line}: {text}" for p in mods.values()
              for line, text in _function_level_own_imports(p.read_text(encoding="utf-8"))]
    assert hidden == []


def test_the_hidden_import_finder_finds_one():
    """The oracle: a bare function-level relative import is reported, a marked one and a top-level one are not."""
    src = "from .a import b\n\ndef f():\n    from .c import d\n    from .e import g  # lazy: torch\n    import sarr_viz.h\n"
    assert [line for line, _ in _function_level_own_imports(src)] == [4, 6]


# ---------------------------------------------------------------- one numpy/torch backend
# A numpy/torch switch (``isinstance(x, torch.Tensor)``, ``torch.is_tensor(x)``, the backend's
# ``is_tensor`` under any name, ``xp is np``) belongs in ``sarr_viz._backend``; elsewhere the
# maths is written once against its operations.  The places that must still decide, with why:
SWITCH_ALLOWED: dict[str, tuple[int, str]] = {
    "sarr_viz.groups": (4, "group_distance takes a numpy and a tensor argument mixed (the tensor's kind, dtype "
                           "and device win), and _closest_product keeps numpy's BLAS fast path that forms only "
                           "the chosen product"),
    "sarr_viz.harmonic": (2, "encode fills a preallocated float64 numpy array chunk by chunk where torch "
                             "concatenates (keeping the graph); decode runs in numpy (not differentiable, "
                             "documented) and converts a tensor there and back"),
}


def _numpy_torch_switches(source: str) -> list[int]:
    """Lines of every numpy/torch switch in ``source``."""
    tree = ast.parse(source)
    aliases = {a.asname or a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
               and (n.module or "").endswith("_backend") for a in n.names if a.name == "is_tensor"}
    found = []
    for n in ast.walk(tree):
        if isinstance(n, ast.Call):
            f = n.func
            if isinstance(f, ast.Name) and f.id == "isinstance" and len(n.args) == 2:
                kinds = n.args[1].elts if isinstance(n.args[1], ast.Tuple) else [n.args[1]]
                if any((isinstance(k, ast.Attribute) and k.attr == "Tensor") or (isinstance(k, ast.Name) and k.id == "Tensor")
                       for k in kinds):
                    found.append(n.lineno)
            elif (isinstance(f, ast.Attribute) and f.attr == "is_tensor") or (isinstance(f, ast.Name) and f.id in aliases):
                found.append(n.lineno)
        elif isinstance(n, ast.Compare) and any(isinstance(op, (ast.Is, ast.IsNot)) for op in n.ops):
            if any(isinstance(x, ast.Name) and x.id == "np" for x in [n.left, *n.comparators]):
                found.append(n.lineno)
    return sorted(found)


def test_no_numpy_torch_switch_outside_the_backend(graph):
    mods, _ = graph
    over = {}
    for m, p in sorted(mods.items()):
        if m == "sarr_viz._backend":
            continue
        lines = _numpy_torch_switches(p.read_text(encoding="utf-8"))
        allowed = SWITCH_ALLOWED.get(m, (0, ""))[0]
        if len(lines) != allowed:
            over[m] = (lines, allowed)
    assert over == {}, "numpy/torch switches outside sarr_viz._backend (lines, allowed): " + repr(over)


def test_the_switch_finder_finds_each_kind():
    src = ("import torch\nfrom ._backend import is_tensor as t\n\nif isinstance(x, torch.Tensor): pass\n"
           "if torch.is_tensor(x): pass\nif t(x): pass\nif xp is np: pass\nif isinstance(x, (int, float)): pass\n")
    assert _numpy_torch_switches(src) == [4, 5, 6, 7]


# ---------------------------------------------------------------- module size
MAX_MODULE_LINES = 800
SIZE_ALLOWED: dict[str, str] = {
    "sarr_viz.groups": "the group maths (construction, identification, BOP symmetries, d_G; no file I/O since "
                       "group_from_file moved up to symmetry); to split into construction and d_G",
    "sarr_viz.datasets": "its comma-list parsing moved to symmetry (issue 22 item 4); the renderer's parts "
                         "(targets, scenes, workers, records) are not split yet",
}


def test_no_module_over_800_lines(graph):
    mods, _ = graph
    long = {m: n for m, p in mods.items() if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert {m: n for m, n in long.items() if m not in SIZE_ALLOWED} == {}
    # An allow-listed module that shrank below the limit leaves the list.
    assert sorted(m for m in SIZE_ALLOWED if m not in long) == []


MAX_FUNCTION_LINES = 80


def test_no_function_over_80_lines(graph):
    """A function that needs a scroll bar wants named steps (docstring included in the count)."""
    mods, _ = graph
    long = []
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{m}.{node.name}: {n} lines")
    assert long == []
