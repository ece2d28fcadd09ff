"""Stage timing and progress for the pipeline, and what repair and analysis of a file share."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from worker.repair.errors import InternalError, RepairError
from worker.repair.io.formats import read_mesh
from worker.repair.io.stl import ReadResult
from worker.repair.report import RepairReport

logger = logging.getLogger(__name__)

Progress = Callable[[str, float], None]

# Share of a whole repair's time each stage is expected to take (the progress fractions).
STAGE_WEIGHTS = {
    "read": 0.10, "cleanup": 0.10, "topology": 0.15, "matching": 0.15, "selection": 0.02,
    "stitching": 0.08, "holes": 0.10, "shells": 0.05, "needles": 0.01, "intersections": 0.09,
    "separate": 0.01, "rounding": 0.01, "verify": 0.09, "write": 0.05,
}


class StageTimer:
    """Times stages and reports progress as a fraction of the expected total."""

    def __init__(self, progress: Progress | None) -> None:
        self.progress = progress
        self.timings: dict[str, float] = {}
        self.done = 0.0

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as stage ``name``. ``RepairError`` (bad input, or an internal error
        already named), ``MemoryError`` (the job's memory limit) and ``OSError`` (reading or
        writing files) pass as they are; any other
        ``Exception`` is a bug of ours and becomes ``InternalError`` naming the stage."""
        if self.progress:
            self.progress(name, round(self.done, 4))
        t0 = time.perf_counter()
        try:
            yield
        except (RepairError, MemoryError, OSError):  # bad input, the memory limit, the file system
            raise
        except Exception as exc:
            logger.exception("internal error in stage %s", name)
            raise InternalError(name, exc) from exc
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0
            self.done = min(1.0, self.done + STAGE_WEIGHTS.get(name, 0.0))


def run_on_file(
    input_path: str | Path, progress: Progress | None, run: Callable[[ReadResult, StageTimer], RepairReport]
) -> RepairReport:
    """What repair and analysis of a file share: read it, run, record the timings, report done."""
    stages = StageTimer(progress)
    t0 = time.perf_counter()
    with stages.stage("read"):
        read = read_mesh(Path(input_path))
    report = run(read, stages)
    report.timings.update(stages.timings)
    report.timings["total"] = time.perf_counter() - t0
    if progress:
        progress("done", 1.0)
    return report
