"""The ``printprep`` command: ``repair`` and ``analyze`` run the pipeline on a file;
``serve``, ``api`` and ``worker`` run the service (see ``worker.service_cli``); ``submit`` sends
files to a running service (``worker.submit_cli``).

Heavy imports happen inside each command so ``printprep --help`` stays instant.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence


def _add_repair_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", help="mesh file: STL (binary or ASCII), OBJ, PLY, OFF, 3MF")
    p.add_argument("--report", metavar="R.json", help="write the JSON report here")
    p.add_argument("--epsilon", type=float, metavar="MM", help="voting threshold ε in mm (default: estimate)")
    p.add_argument("--discretization", type=float, metavar="MM", help="border step s in mm (default 0.1, scaled to the part: report parameters)")
    p.add_argument("--max-mismatches", type=int, help="successive mismatches allowed in a match (default 2)")
    p.add_argument("--min-votes", type=int, help="votes a match needs (default: more than 10)")
    p.add_argument("--min-score", type=float, help="score a match needs (default: above 25)")
    p.add_argument("--no-fill-holes", action="store_true", help="do not triangulate remaining holes")
    p.add_argument("--remove-intersections", action=argparse.BooleanOptionalAction, default=None,
                   help="cut away crossing faces and merge overlapping shells into their union (Segal & Sequin; "
                        "default on; --no-remove-intersections turns it off)")
    p.add_argument("--solidify", choices=("none", "thicken", "wrap"),
                   help="make an input the repair refuses (open sheet, soup) or cannot verify into a solid: thicken "
                        "= offset the sheet by --thickness (half each side, border rounded); wrap = the surface at "
                        "--wrap-distance around everything, cavities filled (default none: refuse)")
    p.add_argument("--thickness", type=float, metavar="MM",
                   help="--solidify thicken: total thickness in mm (default 1%% of the bounding-box diagonal)")
    p.add_argument("--wrap-distance", type=float, metavar="MM",
                   help="--solidify wrap: distance from the input in mm (default 0.5%% of the bounding-box diagonal)")
    p.add_argument("--solidify-resolution", type=float, metavar="MM",
                   help="level-set lattice spacing in mm (default: the offset / 2, within the lattice budget)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")


def _params_from_args(args: argparse.Namespace):  # -> RepairParams
    from worker.repair.params import RepairParams, solidify_conflict

    problem = solidify_conflict(args.solidify, args.thickness, args.wrap_distance, args.solidify_resolution)
    if problem:
        raise ValueError("--" + problem.replace("solidify=", "--solidify ").replace("_", "-"))

    given = {
        "epsilon": args.epsilon,
        "discretization": args.discretization,
        "max_mismatches": args.max_mismatches,
        "min_votes": args.min_votes,
        "min_score": args.min_score,
        "solidify": args.solidify,
        "thickness": args.thickness,
        "wrap_distance": args.wrap_distance,
        "solidify_resolution": args.solidify_resolution,
    }
    values = {k: v for k, v in given.items() if v is not None}
    if args.no_fill_holes:
        values["fill_holes"] = False
    if args.remove_intersections is not None:
        values["remove_intersections"] = args.remove_intersections
    return RepairParams(**values)


def _stderr_progress(quiet: bool):
    if quiet:
        return None

    def progress(stage: str, fraction: float) -> None:
        print(f"[{fraction * 100:5.1f}%] {stage}", file=sys.stderr, flush=True)

    return progress


def _thumbnail_drawer():  # -> worker.repair.objects.Thumbnail | None
    try:
        from worker.render.preview import render_thumbnail
    except ImportError:
        return None
    return render_thumbnail


def _unusable(where: str, exc: Exception) -> int:
    """Say why an input could not be used, on stderr; its exit status (2 for unreadable input)."""
    from worker.repair.errors import RepairError

    code = f" ({exc.code})" if isinstance(exc, RepairError) else ""
    print(f"printprep: {where}{exc}{code}", file=sys.stderr)
    return exc.exit_code if isinstance(exc, RepairError) else 2


def _one_repair_process() -> None:
    """Start-up settings for a process that runs one repair, as the service's repair processes have
    them (``worker/child.py``): single-threaded numeric libraries (OpenBLAS's thread start-up cost
    0.05 s of CPU in numpy's import; a repair's matrices are small), and no scan of the installed
    packages for pydantic plugins (0.04 s). Set before numpy is imported; the environment wins.
    Then numpy's submodules a repair never uses are deferred, scipy's docstrings kept as written and
    pydantic's plugin loader (``importlib.metadata``) not imported (``worker.startup``)."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "PYDANTIC_DISABLE_PLUGINS"):
        os.environ.setdefault(name, "1")
    from worker.startup import defer_unused_modules, keep_scipy_docstrings, skip_pydantic_plugin_scan

    defer_unused_modules()
    keep_scipy_docstrings()
    skip_pydantic_plugin_scan()


def _cmd_repair(args: argparse.Namespace) -> int:
    _one_repair_process()
    from worker.allocator import keep_heap_for_reuse
    from worker.repair.io.stl_records import forget_ahead, read_ahead

    keep_heap_for_reuse()
    read_ahead(args.input)  # a binary STL read in a thread while the pipeline is imported, with a core to spare
    from worker.repair.errors import RepairError
    from worker.repair.io.formats import format_from_extension
    from worker.repair.objects import repair_file

    try:
        params = _params_from_args(args)
        fmt = format_from_extension(args.output)
        # the renderer is imported only for the one format that stores a thumbnail
        report = repair_file(args.input, {fmt: args.output}, params=params, progress=_stderr_progress(args.quiet),
                             thumbnail=_thumbnail_drawer() if fmt == "3mf" else None)
    except (RepairError, OSError, ValueError) as exc:
        return _unusable(f"{args.input}: ", exc)
    finally:
        forget_ahead()  # a read started ahead that the repair never took (bad options: nothing was read)
    if args.report:
        with open(args.report, "w", encoding="utf-8") as fh:
            fh.write(report.model_dump_json(indent=1))
    v = report.verification
    summary = (f"{report.status}: {len(report.matches)} matches "
               f"({sum(m.accepted for m in report.matches)} accepted), {len(report.holes)} holes, "
               f"manifold3d {v.manifold3d_status}, volume {v.volume:.6g}")
    print(summary if not report.reason else f"{summary} — {report.reason}", file=sys.stderr)
    return 0 if report.ok else 1


def _cmd_analyze(args: argparse.Namespace) -> int:
    _one_repair_process()
    from worker.repair.errors import RepairError
    from worker.repair.pipeline import analyze_file

    try:
        report = analyze_file(args.input, params=_params_from_args(args))
    except RepairError as exc:
        print(f"printprep: {args.input}: {exc} ({exc.code})", file=sys.stderr)
        return exc.exit_code
    text = report.model_dump_json(indent=1)
    if args.report:
        with open(args.report, "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        print(text)
    return 0


def _cmd_csg(args: argparse.Namespace) -> int:
    from pathlib import Path

    from worker.repair.csg import SINGLE_OPERATIONS, csg_files
    from worker.repair.errors import RepairError
    from worker.repair.io.formats import format_from_extension

    out = Path(args.output)
    ops = SINGLE_OPERATIONS if args.op == "all" else (args.op,)
    paths = {op: out.with_name(f"{out.stem}.{op}{out.suffix}") if args.op == "all" else out for op in ops}
    try:
        fmt = format_from_extension(args.output)
        report = csg_files(args.inputs, args.op, {op: {fmt: path} for op, path in paths.items()})
    except (RepairError, OSError, ValueError) as exc:
        return _unusable("", exc)
    if args.report:
        Path(args.report).write_text(report.model_dump_json(indent=1))
    for op, result in report.results.items():
        v = result.verification
        print(f"{op}: {paths[op]}: {'empty' if result.empty else f'volume {v.volume:.6g}'}, "
              f"manifold3d {v.manifold3d_status}, {result.intersections.pairs_intersecting} face pairs cut",
              file=sys.stderr)
    for warning in report.warnings:
        print(f"printprep: {warning}", file=sys.stderr)
    return 0 if report.status == "done" else 1


ONE_SHOT = ("repair", "csg", "analyze")  # the commands that run once on files and end


def build_parser(one_shot_only: bool = False) -> argparse.ArgumentParser:
    """Every command's parser; ``one_shot_only``: the ONE_SHOT commands' alone (the service's and
    ``submit``'s modules not imported, for a process that runs one of them)."""
    parser = argparse.ArgumentParser(prog="printprep", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    rp = sub.add_parser("repair", help="repair a mesh file: close cracks and holes, verify, write")
    _add_repair_options(rp)
    rp.add_argument("-o", "--output", required=True, help="output file; format by extension (.stl .3mf .obj .ply)")
    rp.set_defaults(func=_cmd_repair, one_shot=True)

    cs = sub.add_parser("csg", help="union, intersection or difference of two or more solids (Segal & Sequin)")
    cs.add_argument("inputs", nargs="+", metavar="INPUT", help="two or more mesh files; difference = first minus rest")
    cs.add_argument("--op", required=True, choices=("union", "intersection", "difference", "all"),
                    help="all: the three at once, written as OUT with .union/.intersection/.difference before the "
                         "extension")
    cs.add_argument("-o", "--output", required=True, help="output file; format by extension (.stl .3mf .obj .ply)")
    cs.add_argument("--report", metavar="R.json", help="write the JSON report here")
    cs.set_defaults(func=_cmd_csg, one_shot=True)

    an = sub.add_parser("analyze", help="detect borders, matches, holes, flips; change nothing")
    _add_repair_options(an)
    an.set_defaults(func=_cmd_analyze, one_shot=True)
    if one_shot_only:
        return parser

    from worker import service_cli, submit_cli

    service_cli.add_commands(sub)
    submit_cli.add_command(sub)
    return parser


def _command(argv: Sequence[str]) -> str | None:
    """The subcommand named on the command line (its first word that is not an option)."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; ``argv`` None: this process's own arguments, as the ``printprep`` program,
    which then ends at once after a repair, an analysis or a CSG (``worker.startup.exit_at_once``)."""
    given = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(one_shot_only=_command(given) in ONE_SHOT).parse_args(given)
    code = int(args.func(args) or 0)
    if argv is None and getattr(args, "one_shot", False):
        from worker.startup import exit_at_once

        exit_at_once(code)
    return code


if __name__ == "__main__":
    sys.exit(main())
