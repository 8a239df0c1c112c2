"""``sarr-viz plot``: headless figures (matplotlib, Agg), deterministic PNG/PDF/SVG.

``sarr-viz plot --class II --out fig.png`` draws the paper's Fig. 2; the subcommands draw
the other figures: ``curves``, ``check``, ``so3``, ``sphere``, ``recall``, ``confusion``, ``overlay``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ..colors import COLORMAPS, DEFAULT_CMAP
from ..errors import InputError
from ..mapping import ClassMap, resolve_object_class
from ..plot.check import plot_check
from ..plot.common import default_output
from ..plot.confusion import plot_confusion
from ..plot.curves import plot_curves
from ..plot.grid import plot_grid
from ..plot.overlay import plot_overlay
from ..plot.recall import plot_recall
from ..plot.representation import representation_names
from ..plot.so3 import plot_so3, plot_sphere, plot_track
from .common import add_class_map_args, class_map_from_args

_FORMATS = "The format follows the extension of --out: .png, .pdf or .svg (byte-identical on every run)."


def _add_figure_args(p: argparse.ArgumentParser, kind: str) -> None:
    p.add_argument("--out", "-o", metavar="FILE", help=f"output file (.png, .pdf, .svg); default sarr_{kind}_<class>.png in the current folder")
    p.add_argument("--dpi", type=float, default=150, help="resolution of raster output (default 150)")
    p.add_argument("--size", metavar="WxH", help="figure size in inches (10x4.6) or pixels (1500x690px); default depends on the figure")


def _add_class_args(p: argparse.ArgumentParser) -> None:
    g = p.add_mutually_exclusive_group()
    g.add_argument("--class", dest="sym", metavar="CLASS", help="symmetry class: II (= tless:II, the default), tless:V, itodd:IX, CUB_XY ...")
    g.add_argument("--kappa", metavar="K", help="a kappa instead of a class, e.g. 1,1,6 or 2,2,inf")
    g.add_argument(
        "--group", metavar="SPEC",
        help="a rotation group instead: C<n>, D<n>, T, O, I, Cinf, Dinf, SO3 with an optional frame (D6, C4@axis=1,0,0, T@0.1,0.2,0.3) "
        "or group:FILE.json; figures in Euler angles need one that some kappa expresses (else use plot so3)",
    )


def _add_repr_arg(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--repr", default="sarr", choices=representation_names(), help=f"the representation {what} (default sarr)")


def _betas(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v]
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid beta list {text!r}: write degrees like -60,0,60") from None
    if not vals:
        raise argparse.ArgumentTypeError("the beta list is empty")
    return vals


def _triple(text: str) -> tuple[float, float, float]:
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid angles {text!r}: write alpha,beta,gamma in degrees, e.g. 30,0,0") from None
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"invalid angles {text!r}: need three numbers alpha,beta,gamma (degrees)")
    return vals[0], vals[1], vals[2]


def _name(args: argparse.Namespace) -> str:
    return args.kappa or args.sym or getattr(args, "group", None) or "II"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "plot",
        help="headless figures: the Fig. 2 grid (default), curves, check, so3, sphere, recall, confusion, overlay",
        description=(
            "Without a subcommand: the paper's Fig. 2. (a) every pose of a rotation grid drawn as a dot at its "
            "Euler angles (degrees), coloured by one SARR component (fixed range -1..1, the web app's colours), "
            "the symmetry boundaries in orange and the class's glyph drawn in its pose at a sparse subset of "
            "dots; (b) a zoom on a symmetry boundary, where similar colours on both sides show continuity. "
            "On T (beta = 0) the view is alpha across, gamma up; on SO(3) it is a set of beta slices. "
            "With --repr harmonic the poses are coloured by a component of the harmonic embedding instead (a range "
            "symmetric about 0, no symmetry boundaries), which also draws groups no kappa expresses (--group T). "
            + _FORMATS
        ),
        epilog=(
            "examples: sarr-viz plot --class II --out fig.png;  sarr-viz plot --class II --component all --out all.png;  "
            "sarr-viz plot --class itodd:IX --space so3 --out ix.pdf;  sarr-viz plot --group O --repr harmonic --component 'l4 m0' --out o.png;  "
            "sarr-viz plot curves --class II --out curves.png;  "
            "sarr-viz plot so3 --group O --out cube.png. Put a subcommand's options after its name."
        ),
    )
    _register_grid(p)
    kinds = p.add_subparsers(dest="plot_kind", metavar="FIGURE")
    for add in (_register_curves, _register_check, _register_so3, _register_sphere, _register_recall, _register_confusion, _register_overlay):
        add(kinds)


def _register_grid(p: argparse.ArgumentParser) -> None:
    _add_class_args(p)
    p.add_argument(
        "--component",
        default=None,
        metavar="NAME",
        help="component to colour by: for SARR s_alpha, s_beta, s_gamma, c_alpha, c_beta, c_gamma, or all (2 x 3 panels); default the sine of the class's symmetry axis "
        "(s_gamma for II), or the first component that is not constant on the grid. With --repr harmonic a harmonic component such as 'l4 m-2' "
        "(sarr_viz.harmonic.component_names) or all; default the first of the highest band",
    )
    _add_repr_arg(p, "that colours the poses: sarr, or harmonic (the harmonic embedding, SPEC §9: no symmetry boundaries; it draws every group except SO3, T and I among them)")
    p.add_argument("--space", help="rotation space: T, T1, T2 or so3 (default the class's own: T for T-LESS, T1 for V, so3 otherwise)")
    p.add_argument("--step", type=float, help="grid step in degrees (gamma step for T, default 5; SO(3) step, default 10)")
    p.add_argument("--beta", type=_betas, metavar="B1,B2,...", help="so3 only: the beta slices in degrees, written --beta=-60,0,60 (default -60,-30,0,30,60)")
    p.add_argument("--mesh", metavar="FILE", help="draw this mesh (PLY/OBJ/STL/GLB/OFF) as the glyph instead of the class's asset")
    p.add_argument("--no-glyphs", action="store_true", help="dots only, no glyphs")
    p.add_argument("--cmap", default=DEFAULT_CMAP, help=f"colormap (default {DEFAULT_CMAP}; e.g. {', '.join(COLORMAPS)})")
    _add_figure_args(p, "grid")
    p.set_defaults(func=run_grid)


def _register_curves(kinds: argparse._SubParsersAction) -> None:
    c = kinds.add_parser(
        "curves",
        help="each representation along full turns about x, y, z: where trig|C jumps and SARR does not",
        description=(
            "Full turns about the object's x, y and z axis, R = R_base R_axis(theta); rows: the plain "
            "trigonometric representation, the canonic Euler angles |C, trig|C and SARR (with --repr harmonic a fifth "
            "row: the harmonic embedding, whose jump test is its Lipschitz bound). Jumps are marked red "
            "and each panel says whether it is continuous and unique (two identical-looking poses marked). "
            + _FORMATS
        ),
    )
    _add_class_args(c)
    c.add_argument("--base", type=_triple, default=(0.0, 0.0, 0.0), metavar="A,B,G", help="Euler angles (deg) of the start pose (default 0,0,0)")
    c.add_argument("--sweep-step", type=float, metavar="DEG", help="sample spacing of the sweeps in degrees (default fine enough for jump detection)")
    _add_repr_arg(c, "drawn next to the default rows: harmonic adds the harmonic embedding (continuous; for a group without a kappa, beside the plain trigonometric row)")
    _add_figure_args(c, "curves")
    c.set_defaults(func=run_curves)


def _register_check(kinds: argparse._SubParsersAction) -> None:
    k = kinds.add_parser(
        "check",
        help="P2 uniqueness and P4 continuity (sarr-viz check) drawn on the grid",
        description=(
            "Runs the P1-P4 check of a class on a grid and draws, per pose, whether SARR is unique (P2) and its "
            "local Lipschitz estimate with the poses where a jump was found (P4); gimbal-lock poses are grey. "
            + _FORMATS
        ),
        epilog="example: sarr-viz plot check --class V --space so3 --out check_V.png",
    )
    _add_class_args(k)
    k.add_argument("--space", help="T, T1, T2 or so3 (default the class's own)")
    k.add_argument("--step", type=float, help="grid step in degrees")
    k.add_argument("--beta", type=_betas, metavar="B1,B2,...", help="so3 only: beta slices, written --beta=-90,0,90 (default -90,-45,0,45,90, snapped to the grid)")
    _add_figure_args(k, "check")
    k.set_defaults(func=run_check)


def _tagged(kind: str):
    return lambda text: (kind, text)


def _register_so3(kinds: argparse._SubParsersAction) -> None:
    o = kinds.add_parser(
        "so3",
        help="orbits on the sphere (Mollweide): every pose that looks identical, any rotation group; or ground truth and predictions",
        description=(
            "Each pose's orbit {R g : g in G} (the poses that look identical) on the Mollweide projection of the sphere: "
            "position = the direction a model axis points to in the camera frame, hue = the in-plane angle about it (a "
            "colour wheel), a spoke towards the model's reference axis; continuous symmetries draw closed curves. With "
            "--gt (and --pred), the ground truth as rings and the SiSo-matched predictions as dots coloured by d_G, one "
            "panel per class or object. " + _FORMATS
        ),
        epilog=(
            "examples: sarr-viz plot so3 --group O --class II --out orbits.png;  sarr-viz plot so3 --class IV --axis x --out iv.png;  "
            "sarr-viz plot so3 --gt tless_gt_bop19_canonic-test.csv --pred vidal-sensors18_tless-test.csv --dataset tless --out vidal.png"
        ),
    )
    s = o.add_argument_group("symmetry (repeat --class/--kappa/--group for one panel each; default II)")
    s.add_argument("--class", dest="syms", action="append", type=_tagged("class"), metavar="CLASS", help="a symmetry class (II, tless:V, itodd:IX, CUBE ...)")
    s.add_argument("--kappa", dest="syms", action="append", type=_tagged("kappa"), metavar="K", help="a kappa such as 1,1,6")
    s.add_argument("--group", dest="syms", action="append", type=_tagged("group"), metavar="SPEC", help="a rotation group: O, T, I, D6, C4@axis=1,0,0, Cinf, group:FILE.json ...")
    s.add_argument("--dataset", choices=("tless", "itodd"), help="with --gt: the shipped classes of a BOP dataset")
    s.add_argument("--classes", metavar="FILE.json", help='with --gt: JSON object mapping obj_id to a class or kappa, e.g. {"1": "tless:IV"}')
    o.add_argument("--pose", action="append", metavar="A,B,G", help="a pose as Euler angles in degrees (intrinsic XYZ), repeatable (default three sample poses)")
    o.add_argument("--axis", default="main", metavar="x|y|z|main", help="the model axis whose direction is drawn (default main: each group's main axis)")
    o.add_argument("--gt", metavar="GT.csv", help="ground truth (BOP results CSV): draw it instead of orbits")
    o.add_argument("--pred", metavar="PRED.csv", help="predictions (BOP results CSV), matched to --gt as sarr-viz eval's SiSo")
    o.add_argument("--panels", choices=("class", "object"), default="class", help="with --gt: one panel per class (default) or per object")
    o.add_argument("--obj", type=int, action="append", metavar="ID", help="with --gt: only these object ids (repeatable)")
    o.add_argument("--max-error", type=float, default=45.0, metavar="DEG", help="with --pred: top of the error colour scale (default 45)")
    o.add_argument("--track", metavar="PRED.csv", help="predictions over frames: one object's path in one scene, raw and tracked (sarr-viz track); needs --scene, one --obj and the classes")
    o.add_argument("--scene", type=int, metavar="N", help="with --track: the scene_id")
    o.add_argument("--hue-cmap", default="hsv", metavar="NAME", help="cyclic colormap of the in-plane angle (default hsv; twilight, twilight_shifted)")
    o.add_argument("--samples", type=int, default=360, metavar="N", help="samples per closed curve of a continuous symmetry (default 360)")
    _add_figure_args(o, "so3")
    o.set_defaults(func=run_so3)


def _register_sphere(kinds: argparse._SubParsersAction) -> None:
    h = kinds.add_parser(
        "sphere",
        help="a representation component over all viewing directions at fixed in-plane angles, with the symmetry boundaries",
        description=(
            "For a fixed in-plane angle, every direction of the shown model axis is one pose; the map colours each "
            "direction by one component of a representation (SARR) and draws where its canonic angles jump (the "
            "symmetry boundaries, orange) and gimbal lock. The default in-plane angles 0 and 360/n hold symmetric "
            "copies, so a unique representation draws two equal maps. " + _FORMATS
        ),
        epilog="examples: sarr-viz plot sphere --class II --out sphere.png;  sarr-viz plot sphere --class V --inplane=0,90 --component s_alpha",
    )
    _add_class_args(h)
    _add_repr_arg(h, "to draw")
    h.add_argument("--component", metavar="NAME", help="the component (default the sine of the symmetry axis for SARR)")
    h.add_argument("--inplane", metavar="PSI1,PSI2,...", help="in-plane angles in degrees, one panel each, written --inplane=0,90 (default 0 and 360/n)")
    h.add_argument("--axis", default="main", metavar="x|y|z|main", help="the model axis whose direction is the position (default main)")
    h.add_argument("--step", type=float, default=1.5, metavar="DEG", help="cell size in degrees (default 1.5)")
    h.add_argument("--cmap", default=DEFAULT_CMAP, help=f"colormap (default {DEFAULT_CMAP}; e.g. {', '.join(COLORMAPS)})")
    _add_figure_args(h, "sphere")
    h.set_defaults(func=run_sphere)


def _register_recall(kinds: argparse._SubParsersAction) -> None:
    r = kinds.add_parser(
        "recall",
        help="recall against the error threshold for several prediction files (SiSo, ViVo)",
        description=(
            "Recall (fraction of ground-truth instances with rotational error below the threshold) against the "
            "threshold, one curve per prediction file, one panel per task; the AR_C thresholds 2, 5, 10, 15, 25, "
            "40 deg are marked and the legend gives each file's AR_C. Matching as in sarr-viz eval. " + _FORMATS
        ),
        epilog="example: sarr-viz plot recall --gt tless_gt_bop19_canonic-test.csv --pred vidal.csv --pred mine.csv --out recall.png",
    )
    r.add_argument("--gt", metavar="GT.csv", help="ground truth, BOP results CSV (canonic, or raw with --canonicalize-gt); not with --bop")
    r.add_argument("--pred", required=True, action="append", metavar="PRED.csv", help="predictions (repeat for several files)")
    r.add_argument("--bop", metavar="DATASET_DIR", help="a BOP dataset folder for --score vsd/mssd/mspd: BOP's errors and matching "
                   "(as sarr-viz eval --bop), recall redone at every threshold")
    r.add_argument("--split", default="test", help="the split of --bop (default test)")
    r.add_argument("--label", action="append", metavar="NAME", help="legend name of each --pred, in order (default the file name)")
    add_class_map_args(r, required=False)
    r.add_argument("--task", choices=("siso", "vivo", "both"), default="both", help="which task(s) to draw (default both)")
    r.add_argument("--score", choices=("c", "s", "g", "vsd", "mssd", "mspd"), default="c",
                   help="c: error e against the ground truth (AR_C, default); s: d_G (AR_S, needs classes); "
                   "g: the A(M)GPD curve, accuracy against the distance threshold 0-10 cm (AR_G, needs --grouped-primitives); "
                   "vsd, mssd, mspd: BOP's errors (need --bop)")
    r.add_argument("--grouped-primitives", metavar="FILE.json", help="ES6D grouped primitives, for --score g")
    r.add_argument("--as-published", action="store_true", help="score as the authors did (see sarr-viz eval --help)")
    r.add_argument("--targets", metavar="FILE.json", help="BOP targets: keep the first inst_count ground-truth rows per target")
    r.add_argument("--canonicalize-gt", action="store_true", help="canonicalize the ground truth first (needs classes)")
    r.add_argument("--canonicalize-pred", action="store_true", help="canonicalize the predictions first (needs classes)")
    r.add_argument("--max-threshold", type=float, metavar="X", help="right end of the threshold axis (default 60 deg; BOP scores: 0.6, MSPD 60 px)")
    _add_figure_args(r, "recall")
    r.set_defaults(func=run_recall)


def _register_confusion(kinds: argparse._SubParsersAction) -> None:
    f = kinds.add_parser(
        "confusion",
        help="symmetry-classification confusion matrices from gt_sym_cls / pred_sym_cls columns",
        description=(
            "Confusion matrices of a symmetry-class prediction: rows the true class, columns the predicted one, "
            "normalised per row (percent) and absolute counts, for SiSo (the first row per scene_id, im_id, "
            "obj_id) and ViVo (every row). " + _FORMATS
        ),
        epilog="example: sarr-viz plot confusion --pred sarr-dataset-star_tless-test.csv --out cfm.png",
    )
    f.add_argument("--pred", required=True, metavar="PRED.csv", help="BOP results CSV with the class columns")
    f.add_argument("--gt-column", default="gt_sym_cls", help="column of the true class (default gt_sym_cls)")
    f.add_argument("--pred-column", default="pred_sym_cls", help="column of the predicted class (default pred_sym_cls)")
    f.add_argument("--task", choices=("siso", "vivo", "both"), default="both", help="which task(s) to draw (default both)")
    f.add_argument("--cmap", default="Blues", help="colormap of the matrices (default Blues)")
    _add_figure_args(f, "confusion")
    f.set_defaults(func=run_confusion)


def _register_overlay(kinds: argparse._SubParsersAction) -> None:
    o = kinds.add_parser(
        "overlay",
        help="rendered instances: ground truth (green), canonic ground truth, prediction (blue), error in the title",
        description=(
            "A grid of ground-truth instances, each rendered offscreen (pyrender) at its ground-truth rotation "
            "(green), its canonic ground-truth rotation (orange) and the matched prediction (blue), plus the "
            "ground truth and prediction overlaid; the title gives e and d_G in degrees. Objects are centred "
            "in the view (rotation only). " + _FORMATS
        ),
        epilog="example: sarr-viz plot overlay --gt gt.csv --pred pred.csv --dataset tless --models tless/models --out overlay.png",
    )
    o.add_argument("--gt", required=True, metavar="GT.csv", help="ground truth, BOP results CSV")
    o.add_argument("--pred", required=True, metavar="PRED.csv", help="predictions, BOP results CSV")
    add_class_map_args(o, required=False)
    src = o.add_mutually_exclusive_group()
    src.add_argument("--models", metavar="DIR", help="BOP models folder with obj_XXXXXX.ply (mm)")
    src.add_argument("--primitive", metavar="NAME", help="draw this shipped asset for every object (e.g. tless_II, CUBOID)")
    o.add_argument("--task", choices=("siso", "vivo"), default="vivo", help="matching of predictions to instances (default vivo)")
    o.add_argument("--select", choices=("worst", "best", "first", "random"), default="worst", help="which instances to show (default the worst)")
    o.add_argument("-n", "--count", type=int, default=6, help="how many instances (default 6)")
    o.add_argument("--obj", type=int, action="append", metavar="ID", help="only these object ids (repeatable)")
    o.add_argument("--seed", type=int, default=0, help="seed of --select random")
    o.add_argument("--tile", type=int, default=160, metavar="PX", help="rendered tile size in pixels (default 160)")
    _add_figure_args(o, "overlay")
    o.set_defaults(func=run_overlay)


def _report(path) -> int:
    print(f"wrote {path}")
    return 0


def run_grid(args: argparse.Namespace) -> int:
    out = args.out or default_output("grid", _name(args), "" if args.repr == "sarr" else args.repr, args.component or "")
    return _report(
        plot_grid(
            out,
            sym=args.sym,
            kappa=args.kappa,
            component=args.component,
            space=args.space,
            step=args.step,
            mesh=args.mesh,
            cmap=args.cmap,
            size=args.size,
            dpi=args.dpi,
            glyphs=not args.no_glyphs,
            betas=args.beta,
            group=args.group,
            repr_name=args.repr,
        )
    )


def run_curves(args: argparse.Namespace) -> int:
    out = args.out or default_output("curves", _name(args), "" if args.repr == "sarr" else args.repr)
    return _report(
        plot_curves(
            out, sym=args.sym, kappa=args.kappa, group=args.group, base_deg=args.base, step_deg=args.sweep_step, size=args.size, dpi=args.dpi,
            repr_name=args.repr,
        )
    )


def run_check(args: argparse.Namespace) -> int:
    out = args.out or default_output("check", _name(args), args.space or "")
    return _report(plot_check(out, sym=args.sym, kappa=args.kappa, group=args.group, space=args.space, step=args.step, betas=args.beta, size=args.size, dpi=args.dpi))


def _so3_symmetries(args: argparse.Namespace) -> list[str]:
    """The symmetries in the order given; a --group becomes ``group:SPEC`` (so a bare I is the icosahedral group)."""
    out = []
    for kind, text in args.syms or []:
        out.append(f"group:{text}" if kind == "group" and not text.lower().startswith("group:") else text)
    return out


def _run_track(args: argparse.Namespace, class_map: Any) -> int:
    """``plot so3 --track PRED.csv --scene N --obj K``: one object's track, raw and tracked."""
    if args.gt or args.pred or args.pose:
        raise InputError("give either --track (a track) or --gt/--pred/--pose, not both")
    if args.scene is None or not args.obj or len(args.obj) != 1:
        raise InputError("--track needs --scene N and one --obj K")
    syms = _so3_symmetries(args)
    if class_map is None and len(syms) == 1:
        class_map = ClassMap.from_args(kappa=resolve_object_class(syms[0]))
    if class_map is None or syms and len(syms) != 1:
        raise InputError("--track needs the objects' symmetry once: --dataset, --classes, or one --class/--kappa/--group")
    out = args.out or default_output("so3", f"track_{args.scene}_{args.obj[0]}")
    return _report(
        plot_track(out, pred=args.track, class_map=class_map, scene_id=args.scene, obj_id=args.obj[0], axis=args.axis,
                   hue_cmap=args.hue_cmap, size=args.size, dpi=args.dpi)
    )


def run_so3(args: argparse.Namespace) -> int:
    class_map = None
    if args.dataset or args.classes:
        class_map = class_map_from_args(argparse.Namespace(dataset=args.dataset, classes=args.classes, kappa=None))
    if args.track:
        return _run_track(args, class_map)
    if args.scene is not None:
        raise InputError("--scene goes with --track")
    name = "_".join(t for _, t in (args.syms or [])) or ("gt" if args.gt else "II")
    out = args.out or default_output("so3", name)
    return _report(
        plot_so3(
            out, symmetries=_so3_symmetries(args), poses=args.pose, axis=args.axis, gt=args.gt, pred=args.pred, class_map=class_map,
            by=args.panels, obj_ids=args.obj, max_error=args.max_error, hue_cmap=args.hue_cmap, n_continuous=args.samples,
            size=args.size, dpi=args.dpi,
        )
    )


def run_sphere(args: argparse.Namespace) -> int:
    out = args.out or default_output("sphere", _name(args), args.component or "")
    sym = args.kappa or args.sym
    return _report(
        plot_sphere(
            out, sym=sym, group=args.group, repr_name=args.repr, component=args.component, inplane=args.inplane, axis=args.axis,
            step=args.step, cmap=args.cmap, size=args.size, dpi=args.dpi,
        )
    )


def _class_map(args: argparse.Namespace):
    return class_map_from_args(args, optional=True)


def run_recall(args: argparse.Namespace) -> int:
    out = args.out or default_output("recall")
    return _report(
        plot_recall(
            out,
            gt=args.gt,
            preds=args.pred,
            labels=args.label,
            class_map=_class_map(args),
            task=args.task,
            score=args.score,
            targets=args.targets,
            canonicalize_gt=args.canonicalize_gt,
            canonicalize_pred=args.canonicalize_pred,
            max_threshold=args.max_threshold,
            size=args.size,
            dpi=args.dpi,
            log=lambda w: print(f"sarr-viz plot recall: warning: {w}", file=sys.stderr),
            grouped_primitives=args.grouped_primitives,
            as_published=args.as_published,
            bop=args.bop,
            split=args.split,
        )
    )


def run_confusion(args: argparse.Namespace) -> int:
    out = args.out or default_output("confusion")
    return _report(
        plot_confusion(out, pred=args.pred, gt_column=args.gt_column, pred_column=args.pred_column, task=args.task, cmap=args.cmap, size=args.size, dpi=args.dpi)
    )


def run_overlay(args: argparse.Namespace) -> int:
    out = args.out or default_output("overlay")
    return _report(
        plot_overlay(
            out,
            gt=args.gt,
            pred=args.pred,
            class_map=_class_map(args),
            models=args.models,
            primitive=args.primitive,
            task=args.task,
            select=args.select,
            count=args.count,
            obj_ids=args.obj,
            seed=args.seed,
            tile=args.tile,
            size=args.size,
            dpi=args.dpi,
        )
    )
