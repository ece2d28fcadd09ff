"""Peers on the same inputs: admesh, pymeshfix and trimesh as ratios to printprep.

    python bench/peers.py [--quick] [--repeat N] [--tools printprep,admesh,...]

Inputs: the clean torus (1M triangles; 125k with --quick) and the cracked torus (~100k
border points; ~12k with --quick). Each tool runs in its own process (wall, CPU, peak RSS);
"open edges" counts the edges of the written file, welded exactly, not shared by two faces
(0 = closed).

``python bench/peers.py --child {pymeshfix,trimesh} IN OUT INFO.json`` is the child process
the harness starts for the two Python peers.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
import meshes  # noqa: E402


def child(tool: str, inp: str, out: str, info_path: str) -> int:
    """Load, repair and write one file with a Python peer; timings go to ``info_path``."""
    if tool == "printprep-api":
        sys.path.insert(0, str(harness.ROOT))
        from worker.repair.pipeline import repair_file

        report = repair_file(inp, {"stl": out})
        Path(info_path).write_text(report.model_dump_json())
        return 0 if report.ok else 1

    import numpy as np
    import trimesh

    info: dict[str, float | int | bool] = {}
    t0, c0 = time.perf_counter(), time.process_time()
    mesh = trimesh.load(inp, force="mesh")  # trimesh's default processing merges vertices
    info["load_s"] = time.perf_counter() - t0
    t1, c1 = time.perf_counter(), time.process_time()
    if tool == "pymeshfix":
        import pymeshfix

        fix = pymeshfix.MeshFix(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32))
        fix.repair()
        mesh = trimesh.Trimesh(fix.points, fix.faces, process=False)
    elif tool == "trimesh":
        trimesh.repair.fill_holes(mesh)
        trimesh.repair.fix_normals(mesh)
        info["watertight"] = bool(mesh.is_watertight)
    else:
        raise SystemExit(f"unknown peer {tool!r}")
    info["repair_s"] = time.perf_counter() - t1
    info["repair_cpu_s"] = time.process_time() - c1
    t2 = time.perf_counter()
    mesh.export(out, file_type="stl")
    info["write_s"] = time.perf_counter() - t2
    info["total_cpu_s"] = time.process_time() - c0
    info["faces_out"] = len(mesh.faces)
    Path(info_path).write_text(json.dumps(info))
    return 0


def inputs(quick: bool) -> list[tuple[str, meshes.MeshFile]]:
    clean, cracked = meshes.clean_mesh(quick), meshes.cracked_mesh(quick)
    return [(f"clean {clean.triangles:,} tri", clean),
            (f"cracked {cracked.border_vertices:,} border pts", cracked)]


def faces_out(run: harness.Run) -> str:
    """Triangles in the written binary STL (from its size)."""
    if run.ok and run.output and run.output.exists():
        return f"{(run.output.stat().st_size - 84) // 50:,}"
    return "-"


def outcome(run: harness.Run) -> str:
    if not run.ok:
        return run.error or f"exit {run.returncode}"
    if run.tool.startswith("printprep"):
        return str(run.report.get("status", "?"))
    return ""


def peers_table(runner: harness.Runner, cases: list[tuple[str, meshes.MeshFile]], tools: list[str],
                *, check_output: bool = True) -> str:
    rows = []
    for label, mesh in cases:
        base = runner.run("printprep", mesh.path)
        if not base.ok:
            base = harness.Run("printprep")  # no baseline: ratios print as "-"
        for tool in tools:
            run = runner.run(tool, mesh.path)
            open_edges = "-"
            if check_output and run.ok and run.output is not None and run.output.exists():
                open_edges = f"{meshes.boundary_edges(run.output):,}"
            rows.append([label, tool, harness.fmt(run.wall), harness.fmt(run.cpu), harness.fmt(run.peak_rss_mb, 0),
                         harness.ratio(run.wall, base.wall), harness.ratio(run.cpu, base.cpu),
                         harness.ratio(run.peak_rss_mb, base.peak_rss_mb), faces_out(run), open_edges,
                         outcome(run)])
    headers = ["input", "tool", "wall s", "CPU s", "peak RSS MB", "wall/pp", "CPU/pp", "RSS/pp",
               "faces out", "open edges", "status"]
    return harness.table(headers, rows, title="Peers on the same inputs (ratios to printprep = pp)",
                         left=(0, 1, len(headers) - 1))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        return child(*argv[1:5])
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small inputs (smoke run)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N runs for printprep and admesh")
    ap.add_argument("--tools", default=",".join(harness.TOOLS))
    args = ap.parse_args(argv)
    runner = harness.Runner(meshes.cache_dir() / "runs", repeat=args.repeat)
    print(peers_table(runner, inputs(args.quick), args.tools.split(",")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
