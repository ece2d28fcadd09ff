"""Scaling: printprep over four sizes of clean and of cracked meshes; growth should be near linear.

    python bench/scaling.py [--quick] [--repeat N]

Clean tori of 125k / 250k / 500k / 1M triangles: time per stage (the report's timings),
in-process total, process wall time and peak RSS. Cracked tori (one 1.2M-triangle grid,
cut into more and more patches) of ~12.5k / 25k / 50k / 100k border points: matching,
selection and stitching time. Under each table, the fitted exponent b of time ~ size^b
(b = 1 is linear; log–log least squares over the four sizes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402
import meshes  # noqa: E402
import speed  # noqa: E402

CLEAN_SIZES = (125_000, 250_000, 500_000, 1_000_000)
CRACK_SIZES = (12_500, 25_000, 50_000, 100_000)
QUICK_DIVISOR = 8


def exponent(sizes: list[float], times: list[float]) -> str:
    pairs = [(s, t) for s, t in zip(sizes, times, strict=True) if t == t and t > 0]
    if len(pairs) < 2:
        return "-"
    x, y = np.log([p[0] for p in pairs]), np.log([p[1] for p in pairs])
    return f"{np.polyfit(x, y, 1)[0]:.2f}"


def clean_scaling(runner: harness.Runner, quick: bool) -> str:
    sizes = [s // QUICK_DIVISOR for s in CLEAN_SIZES] if quick else list(CLEAN_SIZES)
    cases = [meshes.clean_torus_triangles(s) for s in sizes]
    runs = [runner.run("printprep", m.path) for m in cases]
    stages: list[str] = []
    for run in runs:
        stages += [k for k in run.report.get("timings", {}) if k != "total" and k not in stages]
    rows, totals, walls, cpus = [], [], [], []
    for mesh, run in zip(cases, runs, strict=True):
        timings = run.report.get("timings", {})
        total = timings.get("total", float("nan"))
        totals.append(total)
        walls.append(run.wall if run.ok else float("nan"))
        cpus.append(run.cpu if run.ok else float("nan"))
        rows.append([f"{mesh.triangles:,}", *[harness.fmt(timings.get(k, float("nan")), 3) for k in stages],
                     harness.fmt(total, 3), harness.fmt(total / mesh.triangles * 1e6, 2),
                     harness.fmt(run.wall), harness.fmt(run.cpu), harness.fmt(run.peak_rss_mb, 0),
                     harness.fmt(run.peak_rss_mb * 1024 / mesh.triangles, 2),
                     str(run.report.get("status", "?")) if run.ok else (run.error or f"exit {run.returncode}")])
    headers = ["triangles", *[f"{k} s" for k in stages], "total s", "us/tri", "wall s", "CPU s", "RSS MB", "KB/tri",
               "status"]
    tris = [float(m.triangles) for m in cases]
    fits = [f"{k} {exponent(tris, [r.report.get('timings', {}).get(k, float('nan')) for r in runs])}"
            for k in stages]
    note = (f"exponent b (time ~ triangles^b): total {exponent(tris, totals)}, wall {exponent(tris, walls)}, "
            f"process CPU {exponent(tris, cpus)}"
            + (f"; per stage: {', '.join(fits)}" if fits else ""))
    title = "Scaling, clean tori (printprep repair, one process per size; stage times from the report)"
    return harness.table(headers, rows, title=title, left=(len(headers) - 1,)) + "\n" + note


def crack_scaling(runner: harness.Runner, quick: bool) -> str:
    if quick:
        cases = [meshes.cracked_torus_border_points(s // 4, nu=meshes.CRACK_NU // 2,
                                                    nv=meshes.CRACK_NV // 2) for s in CRACK_SIZES]
    else:
        cases = [meshes.cracked_torus_border_points(s) for s in CRACK_SIZES]
    rows, sums, per_stage = [], [], {k: [] for k in speed.CRACK_STAGES}
    for mesh in cases:
        run = runner.run("printprep", mesh.path)
        row, msum = speed.crack_row(run, mesh)
        rows.append(row)
        sums.append(msum)
        for k in speed.CRACK_STAGES:
            per_stage[k].append(run.report.get("timings", {}).get(k, float("nan")))
    pts = [float(m.border_vertices) for m in cases]
    note = (f"exponent b (time ~ border points^b): matching+selection+stitching {exponent(pts, sums)}; "
            + ", ".join(f"{k} {exponent(pts, v)}" for k, v in per_stage.items()))
    title = (f"Scaling, cracked tori ({cases[0].triangles:,} triangles each, more patches = more border points; "
             "stage times from the report)")
    return harness.table(list(rows[0]), [list(r.values()) for r in rows], title=title,
                         left=(len(rows[0]) - 1,)) + "\n" + note


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="clean sizes / 8, border points / 4 on a 4x coarser grid (smoke run)")
    ap.add_argument("--repeat", type=int, default=1, help="best of N runs per size")
    args = ap.parse_args(argv)
    runner = harness.Runner(meshes.cache_dir() / "runs", repeat=args.repeat)
    print(clean_scaling(runner, args.quick), end="\n\n")
    print(crack_scaling(runner, args.quick))
    return 0


if __name__ == "__main__":
    sys.exit(main())
