"""Imported once by the forkserver that forks repair processes (``worker.child.PRELOAD``).

It imports the pipeline and then runs it once on a tiny mesh — a cube missing a side, read
as STL, written as STL, 3MF, OBJ and PLY, the results read back — so that everything the
pipeline imports lazily (readers, writers, manifold3d, scipy, ...) is loaded here once
instead of in every repair process. It must never raise: the forkserver would die.
"""

from __future__ import annotations

import logging
import struct
import tempfile
from pathlib import Path

log = logging.getLogger(__name__)

_CUBE = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
# Outward triangles of a unit cube without its +z side: one 4-vertex hole to fill.
_OPEN_CUBE = [(0, 2, 1), (0, 3, 2), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5), (2, 3, 7), (2, 7, 6),
              (3, 0, 4), (3, 4, 7)]


def _open_cube_stl(size: float = 10.0) -> bytes:
    records = b"".join(
        struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *(size * c for c in _CUBE[i])) for i in tri)
        + b"\0\0" for tri in _OPEN_CUBE)
    return b"printprep warm-up".ljust(80) + struct.pack("<I", len(_OPEN_CUBE)) + records


def warm_pipeline() -> None:
    try:
        from worker.repair import pipeline

        with tempfile.TemporaryDirectory(prefix="printprep-warm-") as tmp:
            src = Path(tmp) / "in.stl"
            src.write_bytes(_open_cube_stl())
            outputs = {fmt: Path(tmp) / f"out.{fmt}" for fmt in ("stl", "3mf", "obj", "ply")}
            pipeline.repair_file(src, outputs)  # type: ignore[arg-type]
            for path in (src, *outputs.values()):
                if path.exists():
                    pipeline.analyze_file(path)
    except Exception:  # a broken pipeline shows in the jobs; the forkserver must live on
        log.exception("warming the repair pipeline failed")


warm_pipeline()
