"""Speed and memory at scale: the issue's two targets, side by side with the peers.

    python bench/speed.py [--quick] [--repeat N] [--profile]

1. Clean ~1M-triangle inputs end to end through ``printprep repair`` (read, every check,
   verify, write): wall time and peak RSS beside admesh (and, on the first, pymeshfix and
   trimesh) on the same file in the same run: the bench's torus grid, trimesh's torus
   (``torus(40, 10, 1000, 500)``), a corpus CAD part subdivided, a noisy icosphere
   (``meshes.clean_inputs``). Targets: the slowest printprep/admesh ratio <= 1.5x, peak RSS
   < 1 GiB; and what the intersection stage (``remove_intersections``, off by default)
   would add on each, in-process.
2. A cracked torus with ~100,000 border points: matching + selection + stitching < 2 s,
   read from the report's per-stage timings.

``--profile`` runs the pipeline in this process under pyinstrument on both meshes and
prints the hot spots per stage (also saved as text and HTML in the cache directory).
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
import meshes  # noqa: E402

CLEAN_TARGET_S, CLEAN_TARGET_MB = 3.0, 1024.0
ADMESH_RATIO_NOW, ADMESH_RATIO_GOAL = 3.0, 1.5
CRACK_TARGET_S = 2.0
CRACK_STAGES = ("matching", "selection", "stitching")


def verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def clean_table(runner: harness.Runner, mesh: meshes.MeshFile, tools: list[str], label: str = "clean torus") -> str:
    pp = runner.run("printprep", mesh.path)
    ad = runner.run("admesh", mesh.path) if "admesh" in tools else harness.Run("admesh")
    rows = []
    for tool in tools:
        run = runner.run(tool, mesh.path)
        note = "" if run.ok else (run.error or f"exit {run.returncode}")
        if run.ok and tool == "printprep":
            note = str(run.report.get("status", "?"))
        rows.append([tool, harness.fmt(run.wall), harness.fmt(run.cpu), harness.fmt(run.peak_rss_mb, 0),
                     harness.ratio(run.wall, ad.wall) if ad.ok and run.ok else "-",
                     harness.ratio(run.cpu, ad.cpu) if ad.ok and run.ok else "-",
                     harness.ratio(run.wall, pp.wall) if pp.ok and run.ok else "-", note])
    title = (f"Speed: {label}, {mesh.triangles:,} triangles ({mesh.path.stat().st_size / 1e6:.0f} MB binary STL), "
             f"end to end, one process per run, printprep/admesh best of up to {runner.repeat} "
             f"(repeats while < {harness.REPEAT_BUDGET_S:.0f} s spent)")
    lines = [harness.table(["tool", "wall s", "CPU s", "peak RSS MB", "wall/admesh", "CPU/admesh",
                            "wall/printprep", "note"], rows, title=title, left=(0, 7))]
    if pp.ok:
        checks = [f"wall {pp.wall:.2f} s < {CLEAN_TARGET_S:g} s: {verdict(pp.wall < CLEAN_TARGET_S)}",
                  f"peak RSS {pp.peak_rss_mb:.0f} MB < {CLEAN_TARGET_MB:.0f} MB: "
                  f"{verdict(pp.peak_rss_mb < CLEAN_TARGET_MB)}"]
        if ad.ok:
            r = pp.wall / ad.wall
            checks.append(f"{r:.2f}x admesh <= {ADMESH_RATIO_NOW:g}x: {verdict(r <= ADMESH_RATIO_NOW)} "
                          f"(goal {ADMESH_RATIO_GOAL:g}x: {verdict(r <= ADMESH_RATIO_GOAL)})")
        lines.append("targets: " + "; ".join(checks))
        lines.append(stage_line(pp))
    else:
        lines.append(f"printprep did not run: {pp.error}")
    return "\n".join(lines)


def clean_summary(runner: harness.Runner, inputs: list[tuple[str, meshes.MeshFile]], *,
                  intersections: bool = True) -> str:
    """One line per clean input: printprep/admesh wall ratio, peak RSS, and the intersection
    stage's in-process seconds when turned on (``intersections``); then the slowest ratio
    against the goal."""
    rows, ratios, peaks = [], [], []
    for label, mesh in inputs:
        pp, ad = runner.run("printprep", mesh.path), runner.run("admesh", mesh.path)
        r = pp.wall / ad.wall if pp.ok and ad.ok else float("nan")
        ratios.append((r, label))
        peaks.append(pp.peak_rss_mb)
        inter = intersection_seconds(mesh) if intersections else "not run"
        rows.append([label, f"{mesh.triangles:,}", harness.fmt(pp.wall), harness.fmt(ad.wall), f"{r:.2f}x",
                     harness.fmt(pp.peak_rss_mb, 0), harness.fmt(ad.peak_rss_mb, 0), inter])
    table = harness.table(["input", "triangles", "printprep s", "admesh s", "pp/admesh", "pp RSS MB", "admesh RSS MB",
                           "+intersections s"], rows,
                          title="Clean inputs, printprep/admesh in the same run (best of the runs above); "
                                "+intersections: that stage's own seconds with remove_intersections on")
    worst, where = max(ratios, key=lambda x: x[0] if x[0] == x[0] else -1.0)
    peak = max(peaks)
    return (table + f"\nslowest ratio {worst:.2f}x ({where}) <= {ADMESH_RATIO_GOAL:g}x: "
            f"{verdict(worst <= ADMESH_RATIO_GOAL)}; peak RSS {peak:.0f} MB < {CLEAN_TARGET_MB:.0f} MB: "
            f"{verdict(peak < CLEAN_TARGET_MB)}")


# The intersection stage's own run is capped: on a clean 1M torus it passed 6 GiB after 3 min
# (bench/README.md), and the machine is shared.
INTERSECTIONS_LIMIT_S, INTERSECTIONS_LIMIT_GIB = 120.0, 3.0


def intersection_seconds(mesh: meshes.MeshFile) -> str:
    """The intersection stage's seconds on ``mesh`` (in a fresh process, from the report),
    or why it did not finish within ``INTERSECTIONS_LIMIT_S`` and ``INTERSECTIONS_LIMIT_GIB``."""
    import resource
    import subprocess

    code = ("import json,sys; from worker.repair.params import RepairParams; "
            "from worker.repair.pipeline import repair_file; "
            "r = repair_file(sys.argv[1], {}, params=RepairParams(remove_intersections=True)); "
            "print(json.dumps(r.timings))")
    limit = int(INTERSECTIONS_LIMIT_GIB * 2**30)

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    try:
        out = subprocess.run([harness.python(), "-c", code, str(mesh.path)], cwd=harness.ROOT, capture_output=True,
                             text=True, timeout=INTERSECTIONS_LIMIT_S, check=True, preexec_fn=cap).stdout
    except subprocess.TimeoutExpired:
        return f"> {INTERSECTIONS_LIMIT_S:.0f} s"
    except subprocess.CalledProcessError as exc:
        memory = "MemoryError" in (exc.stderr or "") or "memory" in (exc.stderr or "").lower()
        return f"> {INTERSECTIONS_LIMIT_GIB:g} GiB" if memory else f"failed (exit {exc.returncode})"
    except OSError as exc:
        return f"failed: {type(exc).__name__}"
    import json

    timings = json.loads(out.strip().splitlines()[-1])
    return harness.fmt(timings.get("intersections", float("nan")), 3)


def stage_line(run: harness.Run) -> str:
    timings = run.report.get("timings", {})
    parts = [f"{k} {v:.3f}" for k, v in timings.items() if k != "total"]
    total = timings.get("total", float("nan"))
    return (f"printprep stages (s, in-process): {', '.join(parts) or '(none reported)'}; "
            f"total {total:.3f}; process start + imports + exit {run.wall - total:.2f}")


def crack_row(run: harness.Run, mesh: meshes.MeshFile) -> tuple[dict[str, str], float]:
    """Columns shared by the speed and the scaling tables for one cracked-mesh run, and m+s+s seconds."""
    rep = run.report
    timings = rep.get("timings", {})
    stage = [timings.get(k, float("nan")) for k in CRACK_STAGES]
    msum = sum(stage) if all(t == t for t in stage) else float("nan")
    top = rep.get("topology", {})
    matches = rep.get("matches", [])
    discretized = mesh.border_length_mm / 0.1
    return {
        "border verts (gen)": f"{mesh.border_vertices:,}",
        "border pts (report)": f"{top.get('border_points', 0):,}" if rep else "-",
        "arc/0.1mm": f"{discretized:,.0f}",
        "borders": f"{top.get('borders', 0):,}" if rep else "-",
        "matches acc/all": f"{sum(m.get('accepted', False) for m in matches)}/{len(matches)}" if rep else "-",
        "holes": f"{len(rep.get('holes', []))}" if rep else "-",
        **{f"{k} s": harness.fmt(t, 3) for k, t in zip(CRACK_STAGES, stage, strict=True)},
        "m+s+s s": harness.fmt(msum, 3),
        "us/pt": harness.fmt(msum / max(mesh.border_vertices, 1) * 1e6, 1),
        "total s": harness.fmt(timings.get("total", float("nan"))),
        "wall s": harness.fmt(run.wall),
        "CPU s": harness.fmt(run.cpu),
        "RSS MB": harness.fmt(run.peak_rss_mb, 0),
        "status": (str(rep.get("status", "?")) if run.ok else (run.error or f"exit {run.returncode}")),
    }, msum


def crack_table(runner: harness.Runner, mesh: meshes.MeshFile) -> str:
    run = runner.run("printprep", mesh.path)
    row, msum = crack_row(run, mesh)
    title = (f"Speed: cracked torus, {mesh.triangles:,} triangles, {mesh.border_vertices:,} border vertices "
             f"({mesh.note})")
    lines = [harness.table(list(row), [list(row.values())], title=title, left=(len(row) - 1,))]
    if msum == msum:
        lines.append(f"target: matching + selection + stitching {msum:.3f} s < {CRACK_TARGET_S:g} s: "
                     f"{verdict(msum < CRACK_TARGET_S)}")
    else:
        lines.append("target: not measurable, the report has no matching/selection/stitching timings "
                     f"(timings: {sorted(run.report.get('timings', {}))})")
    return "\n".join(lines)


def profile_pipeline(mesh: meshes.MeshFile, *, top: int = 4) -> str:
    """pyinstrument over ``repair_file`` in this process: time per stage and its hottest functions."""
    sys.path.insert(0, str(harness.ROOT))
    from pyinstrument import Profiler

    from worker.repair.pipeline import repair_file

    tag = "clean" if mesh.border_vertices == 0 else "cracked"
    out = meshes.cache_dir() / "runs" / f"profile-{tag}.stl"
    out.parent.mkdir(parents=True, exist_ok=True)
    profiler = Profiler(interval=0.001)
    profiler.start()
    repair_file(mesh.path, {"stl": out})
    profiler.stop()
    text_path = meshes.cache_dir() / f"profile-{tag}.txt"
    text_path.write_text(profiler.output_text(unicode=False, color=False, show_all=False))
    text_path.with_suffix(".html").write_text(profiler.output_html())
    root = profiler.last_session.root_frame()
    pipeline = _find(root, "repair_file")
    if pipeline is None:
        return f"profile: repair_file not found in the profile; see {text_path}"
    stages: dict[str, list] = defaultdict(list)
    _stage_calls(pipeline, stages)
    rows = []
    for name, frames in sorted(stages.items(), key=lambda kv: -sum(f.time for f in kv[1])):
        seconds = sum(f.time for f in frames)
        if seconds < 0.002 * pipeline.time:
            continue
        hot: dict[str, float] = defaultdict(float)
        for frame in frames:
            _self_times(frame, hot, _name(frame))
        spots = sorted(hot.items(), key=lambda kv: -kv[1])[:top]
        rows.append([name, f"{seconds:.3f}", "; ".join(f"{k} {v:.3f}" for k, v in spots)])
    title = (f"Profile (pyinstrument, in-process repair_file, {mesh.triangles:,}-triangle {tag} torus, "
             f"{pipeline.time:.2f} s wall): per stage call, its hottest functions by self time (s), "
             "library calls attributed to the repair function that made them")
    return harness.table(["stage call", "s", "hot spots (self time)"], rows, title=title, left=(0, 2)) + \
        f"\nfull call tree: {text_path} (and .html)"


def _find(frame, function: str):
    if frame.function == function:
        return frame
    for child in frame.children:
        found = _find(child, function)
        if found is not None:
            return found
    return None


def _in_pipeline(frame) -> bool:
    return Path(frame.file_path or "").name.startswith("pipeline")


def _stage_calls(frame, acc: dict[str, list]) -> None:
    """The calls the pipeline module makes: descend through pipeline*.py frames, stop at the rest."""
    for child in frame.children:
        if child.is_synthetic:
            continue
        if _in_pipeline(child):
            _stage_calls(child, acc)
        elif _is_repair_code(child):
            acc[_name(child)].append(child)
        else:  # a library call made by the pipeline module itself
            acc[f"{child.function} (called in pipeline {frame.function})"].append(child)


def _name(frame) -> str:
    """``function (worker/repair/file.py:line)`` for repair code, the bare function name otherwise."""
    if not _is_repair_code(frame):
        return frame.function
    where = (frame.file_path or "").replace(str(harness.ROOT) + "/", "")
    return f"{frame.function} ({where}:{frame.line_no})"


def _is_repair_code(frame) -> bool:
    return "/worker/" in (frame.file_path or "")


def _self_times(frame, acc: dict[str, float], caller: str) -> None:
    if frame.is_synthetic:
        return
    name = _name(frame)
    if _is_repair_code(frame):
        caller = name
    self_time = frame.total_self_time
    if self_time > 0:
        acc[name if name == caller else f"{frame.function} in {caller}"] += self_time
    for child in frame.children:
        _self_times(child, acc, caller)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="125k triangles / 12.5k border points (smoke run)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs for printprep and admesh")
    ap.add_argument("--tools", default=",".join(harness.TOOLS))
    ap.add_argument("--profile", action="store_true", help="also profile the pipeline with pyinstrument")
    ap.add_argument("--clean-only", action="store_true", help="only the clean inputs (no cracked torus)")
    ap.add_argument("--no-intersections", action="store_true",
                    help="skip the in-process runs of the intersection stage on the clean inputs (minutes)")
    args = ap.parse_args(argv)
    runner = harness.Runner(meshes.cache_dir() / "runs", repeat=args.repeat)
    inputs = meshes.clean_inputs(args.quick)
    for k, (label, mesh) in enumerate(inputs):  # the slow peers on the first input only
        tools = args.tools.split(",") if k == 0 else [t for t in args.tools.split(",") if t in ("printprep", "admesh")]
        print(clean_table(runner, mesh, tools, label), end="\n\n")
    print(clean_summary(runner, inputs, intersections=not args.no_intersections), end="\n\n")
    if args.clean_only:
        return 0
    print(crack_table(runner, meshes.cracked_mesh(args.quick)), end="\n\n")
    if args.profile:
        print(profile_pipeline(meshes.clean_mesh(args.quick)), end="\n\n")
        print(profile_pipeline(meshes.cracked_mesh(args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
