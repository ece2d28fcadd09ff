"""Preview benchmark: the worker's pictures of every case of ../shared/corpus/real.

    python bench/preview_bench.py [--corpus ../shared/corpus/real] [--repeat 3]

Each case is repaired once (``repair_path``, default parameters, in this process), then its
preview PNG (``render_preview``: input and result, added faces coloured) and overlay GLB are
drawn ``--repeat`` times; the best of those times counts (the machine is shared). Prints one
line per case — faces, added faces, overlay pixels, seconds — then p50 / p95 / max, and every
case where the picture disagrees with the repair: overlay pixels without additions, or
additions without overlay pixels. Results: bench/README.md, "Previews".
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # as in a repair process (worker/child.py)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
from worker.render.kinds import ORIGINAL  # noqa: E402
from worker.render.overlay import overlay_glb  # noqa: E402
from worker.render.png import decode_png  # noqa: E402
from worker.render.preview import PANEL, overlay_pixels, render_preview  # noqa: E402
from worker.repair.errors import RepairError  # noqa: E402
from worker.repair.pipeline import repair_path  # noqa: E402


def best_of(repeat: int, draw, *args) -> tuple[float, float, bytes]:
    """Shortest wall time, shortest CPU time (this process: less disturbed by a busy machine), result."""
    wall, cpu, data = float("inf"), float("inf"), b""
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        data = draw(*args)
        wall, cpu = min(wall, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    return wall, cpu, data


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--corpus", type=Path, default=REPO.parent / "shared" / "corpus" / "real")
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args(argv)
    files = sorted(args.corpus.glob("*.stl"))
    if not files:
        raise SystemExit(f"no STL files in {args.corpus}")
    rows, cpus, disagree = [], [], []
    print(f"{'case':<34} {'faces':>7} {'added':>6} {'pixels':>7} {'preview s':>9} {'cpu s':>6} {'glb s':>6} status")
    for path in files:
        try:
            run = repair_path(path, {})
        except RepairError as exc:
            print(f"{path.stem:<34} unreadable: {exc.code}")
            continue
        out = run.outcome
        if not out.report.ok:  # the worker draws succeeded repairs only
            print(f"{path.stem:<34} {len(out.faces):>7} {'':>6} {'':>7} {'':>9} {'':>6} {out.report.status} (no preview)")
            continue
        added = int(np.count_nonzero(out.face_kind != ORIGINAL))
        seconds, cpu, png = best_of(args.repeat, render_preview, run.input.vertices, run.input.faces, out.vertices,
                                    out.faces, out.face_kind)
        glb_seconds, _, _ = best_of(args.repeat, overlay_glb, out.vertices, out.faces, out.face_kind)
        image = decode_png(png)
        pixels = overlay_pixels(image[:, PANEL:])
        rows.append(seconds)
        cpus.append(cpu)
        print(f"{path.stem:<34} {len(out.faces):>7} {added:>6} {pixels:>7} {seconds:>9.3f} {cpu:>6.3f} "
              f"{glb_seconds:>6.3f} {out.report.status}")
        if (added > 0) != (pixels > 0) or overlay_pixels(image[:, :PANEL]):
            disagree.append(f"{path.stem}: {added} faces added, {pixels} overlay pixels")
    for name, t in (("wall", np.array(rows)), ("cpu", np.array(cpus))):
        print(f"{len(t)} previews, {name}: p50 {np.percentile(t, 50):.3f} s, p95 {np.percentile(t, 95):.3f} s, "
              f"max {t.max():.3f} s (best of {args.repeat}); PNG {2 * PANEL}x{PANEL}")
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    print("picture and repair disagree: " + ("; ".join(disagree) if disagree else "never"))


if __name__ == "__main__":
    main()
