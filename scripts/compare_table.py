"""The README / docs tables of ``sarr-viz compare``, regenerated from its ``compare.json`` (never hand-typed).

    python scripts/compare_table.py runs/cpu/compare.json [runs/cpu-shared/compare.json ...] [--sort ar_c] [--bold]

The first file is the comparison; each further one adds its rows to the same table, labelled
with what differs from the first (``SARR (one shared output)`` for a run with
``--train class_heads=false``, or ``--label`` given once per further file).  Files whose
other settings (data, network, epochs, scope, ...) differ from the first are refused: a table
compares representations under one protocol.  ``--sort ar_c`` orders the rows by a figure
(highest first; the T-LESS table); ``--bold`` puts the best figure of every column in bold.
The tables are those of ``compare.md`` (:func:`sarr_viz.train.compare.format_markdown`:
mean ± std over the seeds, the per-class and per-group columns), followed by its note.

Exit code 2 with one line naming the file for a missing or malformed file or settings that differ.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from pathlib import Path
from typing import Any, Sequence

# Settings that may differ between the merged files (they name the rows' variant).
_VARIANT_KEYS = ("class_heads",)
_SORT_KEYS = ("ar_c", "ar_s", "ar_c_symmetric", "median_dg", "acc15")


class TableError(ValueError):
    """A file that cannot be merged into the table (the message names it)."""


def _load(path: Path) -> dict[str, Any]:
    from sarr_viz.errors import InputError
    from sarr_viz.io.jsonfile import read_json

    try:
        doc = read_json(path)
    except InputError as exc:
        raise TableError(str(exc)) from None
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list) or not isinstance(doc.get("config"), dict):
        raise TableError(f"{path}: not a compare.json (expected {{'rows': [...], 'config': {{...}}}})")
    return doc


def _protocol(config: dict[str, Any]) -> dict[str, Any]:
    """What must agree for two files to share a table (the variant keys and run bookkeeping left out)."""
    keep = ("classes", "groups", "space", "n_train", "n_val", "n_test", "render_size", "inplane_deg", "depth_noise_mm")
    train = {k: v for k, v in config.get("train", {}).items() if k not in _VARIANT_KEYS}
    return {**{k: config.get(k) for k in keep}, "train": train}


def _variant(config: dict[str, Any]) -> str:
    return "one output block per class" if config.get("train", {}).get("class_heads") else "one shared output"


def merge(docs: Sequence[tuple[Path, dict[str, Any]]], labels: Sequence[str] = ()) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Rows of every file in one list (later files' labels suffixed) and the first file's config.

    Args:
        docs: ``(path, compare.json document)`` pairs, the first the comparison itself.
        labels: suffixes for the second, third... file (default: the output structure, when it differs).

    Raises:
        TableError: a later file was made under another protocol, or its rows' labels clash.
    """
    (path0, first), rest = docs[0], docs[1:]
    rows = [dict(r) for r in first["rows"]]
    seen = {(r["label"], r["group"]) for r in rows}
    for k, (path, doc) in enumerate(rest):
        if _protocol(doc["config"]) != _protocol(first["config"]):
            diff = sorted(key for key, v in _protocol(doc["config"]).items() if _protocol(first["config"]).get(key) != v)
            raise TableError(f"{path}: made with other settings than {path0} ({', '.join(diff)}); a table compares one protocol")
        suffix = labels[k] if k < len(labels) else (_variant(doc["config"]) if _variant(doc["config"]) != _variant(first["config"]) else "")
        for r in doc["rows"]:
            label = f"{r['label']} ({suffix})" if suffix else r["label"]
            if (label, r["group"]) in seen:
                raise TableError(f"{path}: row {label!r} ({r['group']}) is already in the table; give --label")
            seen.add((label, r["group"]))
            rows.append({**r, "label": label})
    return rows, first["config"]


def sort_rows(rows: list[dict[str, Any]], key: str) -> list[dict[str, Any]]:
    """Rows ordered by ``key`` (highest first; lowest first for ``median_dg``), each row group kept together."""
    sign = 1.0 if key == "median_dg" else -1.0

    def value(r: dict[str, Any]) -> float:
        v = r.get(key)
        return sign * float(v) if v is not None and math.isfinite(float(v)) else math.inf

    groups = list(dict.fromkeys(r["group"] for r in rows))
    return [r for g in groups for r in sorted((r for r in rows if r["group"] == g), key=value)]


_NUMBER = re.compile(r"^(-?\d+(?:\.\d+)?)")


def bold_best(markdown: str) -> str:
    """Every Markdown table's best figure per numeric column in bold (highest; lowest in tables
    about the median ``d_G``), ties all bold; labels and ``–`` cells unchanged."""
    out, lines = [], markdown.splitlines()
    i = 0
    while i < len(lines):
        if not (lines[i].startswith("|") and i + 1 < len(lines) and lines[i + 1].startswith("|--")):
            out.append(lines[i])
            i += 1
            continue
        lower = any("Median d_G" in line for line in out[-3:])
        j = i + 2
        while j < len(lines) and lines[j].startswith("|"):
            j += 1
        cells = [_split_escaped(line) for line in lines[i + 2 : j]]
        for col in range(1, len(cells[0]) if cells else 0):
            vals = [float(m.group(1)) if (m := _NUMBER.match(row[col].strip("*"))) else None for row in cells]
            known = [v for v in vals if v is not None]
            if not known:
                continue
            best = min(known) if lower else max(known)
            for row, v in zip(cells, vals):
                if v == best and not row[col].startswith("**"):
                    row[col] = f"**{row[col]}**"
        out += lines[i : i + 2] + ["| " + " | ".join(row) + " |" for row in cells]
        i = j
    return "\n".join(out) + ("\n" if markdown.endswith("\n") else "")


def _split_escaped(line: str) -> list[str]:
    """The cells of a table line ``| a | b\\|c |``, an escaped ``\\|`` staying inside its cell."""
    return [p.strip() for p in re.split(r"(?<!\\)\|", line.strip()[1:-1])]


def table(paths: Sequence[Path], labels: Sequence[str] = (), sort: str | None = None, bold: bool = False) -> str:
    """The Markdown of ``compare.md`` for the merged files (see the module docstring)."""
    from sarr_viz.train.compare import format_markdown

    rows, config = merge([(p, _load(p)) for p in paths], labels)
    if sort:
        rows = sort_rows(rows, sort)
    md = format_markdown(rows, config)
    for path, suffix in zip(paths[1:], [*labels, *[""] * len(paths)]):
        cfg = _load(path)["config"]
        why = suffix or _variant(cfg)
        md += f"Rows marked ({why}): {path}" + (f", trained with class_heads = {str(cfg['train'].get('class_heads')).lower()}" if not suffix else "") + ".\n"
    return bold_best(md) if bold else md


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog="example: python scripts/compare_table.py "
                                 "runs/cpu/compare.json runs/cpu-shared/compare.json --sort ar_c --bold")
    ap.add_argument("files", nargs="+", type=Path, metavar="COMPARE_JSON", help="compare.json files; the first is the comparison")
    ap.add_argument("--label", action="append", default=[], help="suffix for the rows of the 2nd, 3rd... file (repeatable)")
    ap.add_argument("--sort", choices=_SORT_KEYS, help="order the rows by this figure (best first)")
    ap.add_argument("--bold", action="store_true", help="the best figure of every column in bold")
    ap.add_argument("--out", type=Path, help="write the Markdown here (atomically) instead of to stdout")
    args = ap.parse_args(argv)
    try:
        md = table(args.files, args.label, args.sort, args.bold)
    except TableError as exc:
        print(f"compare_table: {exc}", file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(md)
    else:
        from sarr_viz.io.atomic import atomic_write_text

        atomic_write_text(args.out, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
