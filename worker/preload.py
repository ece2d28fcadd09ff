"""Imported once by the forkserver that forks repair processes (``worker.child.PRELOAD``).

It imports the pipeline and then runs it once on a tiny mesh — a cube missing a side, read
as STL, written as STL, 3MF, OBJ and PLY, the results read back, its preview and overlay
drawn (``worker.render``) — so that everything the
pipeline imports lazily (readers, writers, manifold3d, scipy, ...) is loaded here once
instead of in every repair process. It must never raise: the forkserver would die.
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)


def warm_pipeline() -> None:
    try:
        import numpy as np

        from worker.render.overlay import overlay_glb
        from worker.render.preview import render_preview
        from worker.repair import pipeline
        from worker.repair.io.stl import write_stl
        from worker.repair.match import stitch  # noqa: F401  (imported by a repair with matches; the cube has none)

        corners = np.array([[x, y, z] for z in (0, 10) for y in (0, 10) for x in (0, 10)], dtype=np.float64)
        # A 10 mm cube without its +z side (outward winding): one 4-vertex hole to fill.
        faces = np.array([[0, 2, 3], [0, 3, 1], [0, 1, 5], [0, 5, 4], [1, 3, 7], [1, 7, 5],
                          [3, 2, 6], [3, 6, 7], [2, 0, 4], [2, 4, 6]], dtype=np.int64)
        with tempfile.TemporaryDirectory(prefix="printprep-warm-") as tmp:
            src = Path(tmp) / "in.stl"
            write_stl(src, corners, faces)
            outputs = {fmt: Path(tmp) / f"out.{fmt}" for fmt in ("stl", "3mf", "obj", "ply")}
            run = pipeline.repair_path(src, outputs)  # type: ignore[arg-type]
            out = run.outcome
            render_preview(run.input.vertices, run.input.faces, out.vertices, out.faces, out.face_kind, panel=32)
            overlay_glb(out.vertices, out.faces, out.face_kind)
            for path in (src, *outputs.values()):
                if path.exists():
                    pipeline.analyze_file(path)
    except Exception:  # a broken pipeline shows in the jobs; the forkserver must live on
        log.exception("warming the repair pipeline failed")


warm_pipeline()
