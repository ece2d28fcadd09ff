"""The repair process: one per job run, forked from a forkserver that has the pipeline imported.

It limits its own address space (``RLIMIT_AS``) first, dies with its parent
(``PR_SET_PDEATHSIG``), lowers its CPU priority to ``spec.nice`` (``PRINTPREP_JOB_NICE``: the API
stays responsive while repairs run), runs the pipeline and tells the supervisor over a pipe::

    ("upload_sha256", hex digest)      first, when ``spec.hash_input`` (the API left it to us)
    ("progress", stage, fraction)      as the pipeline reports stages (then "preview" while the
                                       pictures of a repaired mesh are drawn, and "done")
    ("done", report_status)            report written to spec.report_path
    ("error", code, message)           InvalidMeshError and friends (their .code), memory_limit,
                                       internal_error

The supervisor (``worker.executor``) turns a silent death into ``worker_crash`` and a
run past the wall clock into ``timeout``. This module imports nothing heavy at top level:
the supervisor pickles a reference to :func:`run_child`, and the forkserver preloads
the pipeline (``worker.preload``).
"""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import sys
import threading
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from typing import Any

MEMORY_EXIT = 86  # exit status after a MemoryError the child could not report
PEAK_SAMPLE_S = 0.005  # how often a repair process records its peak address space for the supervisor

PRELOAD = ["worker.preload"]  # the pipeline, warmed up once (see worker.preload)


@dataclass(frozen=True)
class ChildSpec:
    mode: str  # "repair" | "analyze" | "csg"
    input_path: str
    outputs: dict[str, str]  # format -> path
    report_path: str
    params: dict[str, Any]
    memory_limit_bytes: int
    delay_s: float = 0.0
    nice: int = 0
    hash_input: bool = False
    job_id: str | None = None  # and title: an output 3MF's metadata
    title: str | None = None
    preview_path: str | None = None  # preview.png and overlay.glb of a repaired mesh (None: not drawn)
    overlay_path: str | None = None
    # mode "csg" (worker.csg_job): the operands in order, their names, the operation, op -> format -> path
    operands: tuple[str, ...] = ()
    operand_names: tuple[str, ...] = ()
    operation: str | None = None
    csg_outputs: dict[str, dict[str, str]] | None = None


# Parallelism comes from concurrent jobs; keep each repair's numeric libraries single-threaded.
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def start_forkserver() -> None:
    """Start the forkserver that forks repair processes, preloading the pipeline (idempotent).

    Called as early as a worker starts, so that the pipeline's imports in the forkserver
    overlap the worker's own.
    """
    import multiprocessing
    from multiprocessing import forkserver

    for name in _THREAD_ENV:
        os.environ.setdefault(name, "1")
    multiprocessing.get_context("forkserver").set_forkserver_preload(PRELOAD)
    forkserver.ensure_running()


def warm_up() -> None:
    """A repair process that does nothing: once it has run, the forkserver has preloaded."""


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL("libc.so.6", use_errno=True)
            libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass
    if os.getppid() == 1:  # the parent died before prctl took effect
        os._exit(1)


def lower_priority(nice: int, who: int = 0) -> None:
    """Run at niceness ``nice``, never raised back if already nicer. ``who``: a thread id (Linux
    sets niceness per thread), or 0 for the calling process. A repair gives the CPU to the API
    and its clients first, and takes whatever they leave."""
    current = os.getpriority(os.PRIO_PROCESS, who)
    if nice > current:
        os.setpriority(os.PRIO_PROCESS, who, min(nice, 19))


def vm_peak_bytes(pid: int | str = "self") -> int:
    """Peak virtual size (what RLIMIT_AS bounds) of a process, from /proc; 0 where unknown."""
    try:
        with open(f"/proc/{pid}/status", "rb") as fh:
            for line in fh:
                if line.startswith(b"VmPeak:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 0


def watch_peak(peak: Any) -> None:
    """Keep ``peak`` (a shared ``RawValue('q')`` the supervisor reads after a death) at this
    process's peak address space, so a repair that native code kills with SIGSEGV/SIGABRT when
    an allocation fails under RLIMIT_AS is still reported as ``memory_limit``."""
    if peak is None:
        return

    def sample() -> None:
        while True:
            peak.value = max(peak.value, vm_peak_bytes())
            time.sleep(PEAK_SAMPLE_S)

    try:
        threading.Thread(target=sample, name="peak", daemon=True).start()
    except RuntimeError:  # no room for a thread: the supervisor falls back on the exit status
        pass


def run_child(spec: ChildSpec, conn: Connection, peak: Any = None) -> None:
    _die_with_parent()
    lower_priority(spec.nice)
    watch_peak(peak)  # before the limit: its thread's stack is mapped already
    resource.setrlimit(resource.RLIMIT_AS, (spec.memory_limit_bytes, spec.memory_limit_bytes))
    try:
        verdict = _run(spec, conn)
    except BaseException as exc:  # a verdict for everything, so nothing dies silently
        if isinstance(exc, MemoryError) or _looks_like_address_space_exhaustion(exc):
            verdict = ("error", "memory_limit",
                       f"the repair exceeded its memory limit of {spec.memory_limit_bytes / 2**20:.0f} MiB")
        else:
            verdict = ("error", "internal_error", f"{type(exc).__name__}: {exc}")
    try:
        conn.send(verdict)
        conn.close()
    except BaseException:
        os._exit(MEMORY_EXIT if verdict[1] == "memory_limit" else 1)


def _run(spec: ChildSpec, conn: Connection) -> tuple[str, ...]:
    if spec.hash_input:
        from app.core.blobs import file_sha256

        conn.send(("upload_sha256", file_sha256(spec.input_path)))
    if spec.delay_s:
        time.sleep(spec.delay_s)
    if spec.mode == "csg":
        from worker.csg_job import run_csg

        return run_csg(spec, conn)
    from worker.repair.errors import RepairError
    from worker.repair.objects import repair_path
    from worker.repair.params import RepairParams
    from worker.repair.pipeline import analyze_file

    pictures = spec.mode == "repair" and spec.preview_path is not None

    def progress(stage: str, fraction: float) -> None:
        if stage != "done" or not pictures:  # with pictures to draw, "done" comes after them
            conn.send(("progress", str(stage), float(fraction)))

    try:
        params = RepairParams.model_validate(spec.params)
        if spec.mode == "analyze":
            report = analyze_file(spec.input_path, params=params, progress=progress)
        else:
            run = repair_path(spec.input_path, spec.outputs, params=params, progress=progress,  # type: ignore[arg-type]
                              job_id=spec.job_id, title=spec.title, thumbnail=_thumbnail_drawer())
            report = run.outcome.report
            if pictures and report.ok:
                conn.send(("progress", "preview", 1.0))
                report.timings["preview"] = _draw_pictures(spec, run)
            if pictures:
                conn.send(("progress", "done", 1.0))
        with open(spec.report_path, "w", encoding="utf-8") as fh:
            fh.write(report.model_dump_json(indent=1))
    except RepairError as exc:
        cause = exc.__cause__  # an InternalError wraps what a stage raised: a failed allocation is the limit
        if cause is not None and (isinstance(cause, MemoryError) or _looks_like_address_space_exhaustion(cause)):
            raise cause from None
        return ("error", exc.code, str(exc) or type(exc).__name__)
    return ("done", report.status)


def _thumbnail_drawer() -> Any:
    """An output 3MF's thumbnail: the renderer's result-only picture (worker/render), if it is there."""
    try:
        from worker.render.preview import render_thumbnail
    except ImportError:
        return None
    return render_thumbnail


def _draw_pictures(spec: ChildSpec, run: Any) -> float:
    """Write preview.png and overlay.glb of a repaired mesh (``worker.render``); their seconds.

    A picture that fails is logged and left out (the job's links then omit it): the repair
    itself succeeded, and a preview is no reason to fail it."""
    import logging

    from worker.render.overlay import overlay_glb
    from worker.render.preview import render_preview

    t0 = time.perf_counter()
    read, out = run.input, run.outcome
    drawings = ((spec.preview_path, lambda: render_preview(read.vertices, read.faces, out.vertices, out.faces,
                                                                  out.face_kind)),
                (spec.overlay_path, lambda: overlay_glb(out.vertices, out.faces, out.face_kind)))
    for path, draw in drawings:
        if path is None:
            continue
        try:
            data = draw()
            with open(f"{path}.part", "wb") as fh:
                fh.write(data)
            os.replace(f"{path}.part", path)
        except MemoryError:
            raise
        except Exception:
            logging.getLogger(__name__).exception("drawing %s failed", os.path.basename(str(path)))
    return time.perf_counter() - t0


def _looks_like_address_space_exhaustion(exc: BaseException) -> bool:
    text = str(exc).lower()
    return (isinstance(exc, OSError) and exc.errno == 12) or any(
        marker in text for marker in ("cannot allocate memory", "bad_alloc", "failed to map segment"))
