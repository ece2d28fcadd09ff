"""Per-object repair: a thin loop around the pipeline's single-mesh repair (``repair_arrays``).

A file with several objects (a 3MF plate: one per build item; an OBJ with ``o``/``g`` groups)
is repaired object by object, each in its own frame; an object that cannot be read or repaired,
or is refused or does not verify, is left out of the result and named in the report
(``objects``, ``warnings``) while the others are kept. The result: a 3MF with one object per
kept input object (its name and build transform, millimetres, the model's metadata plus
printprep's, a thumbnail), or every kept object placed in one mesh for STL, OBJ and PLY.
A file with one object is repaired exactly as ``pipeline.repair_path`` would.

    read (io/parts.py) → for each object: repair_arrays → combine reports → verify the whole → write
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from worker.repair.errors import RepairError
from worker.repair.finish.verify import verify_solid
from worker.repair.io.formats import write_mesh
from worker.repair.io.parts import FileParts, MeshPart, read_mesh_parts
from worker.repair.io.threemf_write import OutputPart, write_3mf_parts
from worker.repair.params import MeshFormat, RepairParams
from worker.repair.pipeline import FileRepair, RepairOutcome, repair_arrays
from worker.repair.report import ObjectReport, RepairReport
from worker.repair.stages import Progress

log = logging.getLogger(__name__)

APPLICATION = "printprep"
METADATA_NS = "http://printprep.dev/3mf/2026"  # printprep's own 3MF metadata (repair summary, job id)
_IDENTITY = np.eye(4)
Thumbnail = Callable[[np.ndarray, np.ndarray, np.ndarray], bytes]  # (vertices, faces, face_kind) -> PNG


def repair_file(input_path: str | Path, outputs: Mapping[MeshFormat, str | Path], *, params: RepairParams | None = None,
                progress: Progress | None = None, job_id: str | None = None, title: str | None = None,
                thumbnail: Thumbnail | None = None) -> RepairReport:
    """``repair_path``, reduced to the report."""
    return repair_path(input_path, outputs, params=params, progress=progress, job_id=job_id, title=title,
                       thumbnail=thumbnail).outcome.report


def repair_path(input_path: str | Path, outputs: Mapping[MeshFormat, str | Path], *,
                params: RepairParams | None = None, progress: Progress | None = None,
                job_id: str | None = None, title: str | None = None, thumbnail: Thumbnail | None = None) -> FileRepair:
    """Repair every object of ``input_path``, write ``outputs``; the input as read (all objects
    placed) and the outcome (kept objects placed, their face kinds, the report).

    ``job_id`` and ``title`` (default: the file's Title, else its name) go into an output 3MF's metadata, ``thumbnail`` draws its Metadata/thumbnail.png
    (the worker passes ``worker.render.preview.render_thumbnail``; geometry imports no renderer).

    Raises the InvalidMeshError family when the file itself cannot be read (one object that
    cannot be repaired is recorded instead). Nothing is written when no object is kept.
    """
    params = params or RepairParams()
    t0 = time.perf_counter()
    if progress:
        progress("read", 0.0)
    t_read = time.perf_counter()
    file = read_mesh_parts(input_path)
    read_s = time.perf_counter() - t_read
    n = len(file.parts)
    runs: list[tuple[MeshPart, RepairOutcome | None, str | None]] = []
    timings: dict[str, float] = {"read": read_s}
    for i, part in enumerate(file.parts):
        timer = _StageClock(progress, i, n, timings)
        try:
            outcome = repair_arrays(part.read.vertices, part.read.faces, part.read.report, params=params,
                                    progress=timer)
            runs.append((part, outcome, None))
        except RepairError as exc:
            runs.append((part, None, f"{exc.code}: {exc}"))
            if n == 1:
                raise
        except Exception as exc:  # one object's crash must not sink the plate
            if n == 1:
                raise
            log.exception("object %d (%s) of %s failed", i, part.name, input_path)
            runs.append((part, None, f"internal_error: {type(exc).__name__}: {exc}"))
        timer.close()
    report, kept = _combine(file, runs)
    if progress:
        progress("write", 0.95)
    t_write = time.perf_counter()
    placed = [_placed(part, outcome) for part, outcome in kept]
    if kept:
        v, f, kinds = _joined(placed, [outcome.face_kind for _, outcome in kept])
        if n > 1 or _scales(file.parts[0].transform):  # the object's own check is not of what is written
            report.verification = verify_solid(v, f)
            report.warnings.extend(_overlaps([part.name for part, _ in kept], [p[0] for p in placed]))
        if report.status != "refused":
            meta = _metadata(file, report, job_id, title)
            _write(outputs, kept, v, f, kinds, meta, thumbnail)
    else:
        v, f, kinds = np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int8)
    timings["write"] = time.perf_counter() - t_write
    report.timings = {**timings, "total": time.perf_counter() - t0}
    report.table1.total_time = report.timings["total"]
    if progress:
        progress("done", 1.0)
    return FileRepair(file.whole, RepairOutcome(v, f, report, kinds))


class _StageClock:
    """The progress callback of one object's repair: the file's progress (object i of n) and
    each stage's seconds (the time between one stage's start and the next's)."""

    def __init__(self, progress: Progress | None, index: int, count: int, timings: dict[str, float]):
        self.progress, self.index, self.count, self.timings = progress, index, count, timings
        self.stage: str | None = None
        self.since = time.perf_counter()

    def __call__(self, stage: str, fraction: float) -> None:
        self._lap()
        self.stage = stage
        if self.progress:
            self.progress(stage, round(0.1 + 0.85 * (self.index + fraction) / self.count, 4))

    def _lap(self) -> None:
        now = time.perf_counter()
        if self.stage is not None:
            self.timings[self.stage] = self.timings.get(self.stage, 0.0) + now - self.since
        self.since = now

    def close(self) -> None:
        self._lap()
        self.stage = None


def _joined(placed: list[tuple[np.ndarray, np.ndarray]],
            kinds: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The placed objects as one mesh (vertices, faces renumbered, face kinds); one object is its own
    arrays (no 50 MB of copies at 1M faces)."""
    if len(placed) == 1:
        return placed[0][0], np.ascontiguousarray(placed[0][1]), kinds[0]
    v = np.concatenate([p[0] for p in placed])
    offsets = np.cumsum([0] + [len(p[0]) for p in placed[:-1]])
    f = np.concatenate([p[1] + o for p, o in zip(placed, offsets, strict=True)])
    return v, f, np.concatenate(kinds)


def _scales(transform: np.ndarray) -> bool:
    """The placement changes sizes (not a rotation, reflection and shift): volume and area as
    written differ from the object's own."""
    m = transform[:3, :3]
    return not np.allclose(m.T @ m, np.eye(3), rtol=0.0, atol=1e-9)


def _placed(part: MeshPart, outcome: RepairOutcome) -> tuple[np.ndarray, np.ndarray]:
    t = part.transform
    if np.array_equal(t, _IDENTITY) and np.isfinite(outcome.vertices).all():
        return outcome.vertices + 0.0, outcome.faces  # what the product with I gives: -0.0 becomes 0.0
    v = outcome.vertices @ t[:3, :3].T + t[:3, 3]
    f = outcome.faces[:, ::-1] if np.linalg.det(t[:3, :3]) < 0 else outcome.faces
    return v, f


def _overlaps(names: list[str], placed: list[np.ndarray], limit: int = 20) -> list[str]:
    """Kept objects whose bounding boxes overlap in the build: a slicer prints them as one body
    (each object's own intersections are the pipeline's; the STL holds both as they are)."""
    if len(placed) > 2000:
        return []
    lo = np.array([v.min(axis=0) for v in placed])
    hi = np.array([v.max(axis=0) for v in placed])
    pad = 1e-6 * float(np.linalg.norm(hi.max(axis=0) - lo.min(axis=0)))
    hit = np.all((lo[:, None, :] < hi[None, :, :] - pad) & (lo[None, :, :] < hi[:, None, :] - pad), axis=2)
    pairs = [(i, j) for i, j in zip(*np.nonzero(np.triu(hit, 1)), strict=True)]
    out = [f"objects {names[i]!r} and {names[j]!r} overlap in the build (bounding boxes)" for i, j in pairs[:limit]]
    if len(pairs) > limit:
        out.append(f"… and {len(pairs) - limit} more overlapping pairs")
    return out


def _object_report(i: int, part: MeshPart, outcome: RepairOutcome | None, error: str | None) -> ObjectReport:
    r = part.read.report
    base = dict(index=i, name=part.name, triangles_read=r.triangles_read, vertices_read=r.vertices_read,
                bbox_min=r.bbox_min, bbox_max=r.bbox_max,
                transform=None if np.array_equal(part.transform, np.eye(4)) else part.transform.reshape(-1).tolist())
    if outcome is None:
        return ObjectReport(**base, status="failed", error=error, in_output=False)  # type: ignore[arg-type]
    rep = outcome.report
    return ObjectReport(**base, status=rep.status, reason=rep.reason,  # type: ignore[arg-type]
                        in_output=rep.status not in ("refused", "unverified"),
                        matches=sum(m.accepted for m in rep.matches), matches_considered=len(rep.matches),
                        holes=len(rep.holes), faces_flipped=rep.topology.faces_flipped_for_consistency
                        + rep.selection.faces_flipped, verification=rep.verification)


def _combine(file: FileParts, runs: list[tuple[MeshPart, RepairOutcome | None, str | None]]
             ) -> tuple[RepairReport, list[tuple[MeshPart, RepairOutcome]]]:
    """The file's report and the objects kept in the result."""
    objects = [_object_report(i, part, outcome, error) for i, (part, outcome, error) in enumerate(runs)]
    if len(runs) == 1:
        part, outcome, _ = runs[0]
        assert outcome is not None  # a single object's failure was raised
        report = outcome.report.model_copy(update={"input": file.whole.report})
        return report, [(part, outcome)]
    kept = [(part, outcome) for (part, outcome, _), o in zip(runs, objects, strict=True)
            if outcome is not None and o.in_output]
    done = [outcome for _, outcome, _ in runs if outcome is not None]
    first = (kept[0][1] if kept else done[0]).report if (kept or done) else None
    report = RepairReport(status="refused", input=file.whole.report) if first is None else \
        first.model_copy(deep=True, update={"input": file.whole.report})
    report.matches, report.holes, report.removed, report.warnings = [], [], [], []
    for k, outcome in enumerate(done):
        rep = outcome.report
        offset = len(report.matches)
        report.matches.extend(m.model_copy(update={"id": m.id + offset}) for m in rep.matches)
        report.holes.extend(rep.holes)
        report.removed.extend(rep.removed)
        report.warnings.extend(f"object {runs[k][0].name!r}: {w}" for w in rep.warnings)
        if rep is not first:  # the report started as a copy of first's
            for section in ("cleanup", "topology", "table1"):
                _add_counts(getattr(report, section), getattr(rep, section))
    # a file of several objects is not one solid, however clean each object is
    report.topology.clean_solid = report.topology.clean_solid and len(runs) == 1
    if kept:
        oks = [o for o in objects if o.in_output]
        report.status = "repaired" if any(o.status == "repaired" for o in oks) else "already_solid"
        report.reason = None
    else:
        worst = next((o for o in objects if o.status in ("refused", "unverified")), objects[0])
        report.status = "refused" if worst.status in ("refused", "failed") else worst.status  # type: ignore[assignment]
        report.reason = "no object of the file could be repaired: " + "; ".join(
            f"{o.name!r} {o.status}" + (f" ({o.reason or o.error})" if (o.reason or o.error) else "") for o in objects)
    for o in objects:
        if not o.in_output:
            report.warnings.append(f"object {o.index} {o.name!r} left out of the result: {o.status}"
                                   + (f" ({o.reason or o.error})" if (o.reason or o.error) else ""))
    report.objects = objects
    return report, kept


def _add_counts(into: object, other: object) -> None:
    for name, value in vars(other).items():
        mine = getattr(into, name, None)
        if isinstance(value, int) and not isinstance(value, bool) and isinstance(mine, int):
            setattr(into, name, mine + value)


def _write(outputs: Mapping[MeshFormat, str | Path], kept: list[tuple[MeshPart, RepairOutcome]],
           v: np.ndarray, f: np.ndarray, kinds: np.ndarray, metadata: dict[str, str],
           thumbnail: Thumbnail | None) -> None:
    for fmt, path in outputs.items():
        if fmt == "3mf":
            parts = [OutputPart(part.name, outcome.vertices, outcome.faces, part.transform) for part, outcome in kept]
            write_3mf_parts(Path(path), parts, metadata=metadata,
                            thumbnail_png=_thumbnail(thumbnail, v, f, kinds))
        else:
            write_mesh(Path(path), v, f, fmt)


def _metadata(file: FileParts, report: RepairReport, job_id: str | None, title: str | None) -> dict[str, str]:
    """The input model's metadata (3MF), printprep as Application, a Title, the repair summary, the job id."""
    out = {k: v for k, v in (file.model.metadata if file.model else {}).items()}
    out["Application"] = APPLICATION
    if title or "Title" not in out:
        out["Title"] = title or file.name
    summary: dict[str, object] = {"status": report.status, "objects": len(file.parts),
               "kept": sum(o.in_output for o in report.objects) if report.objects else 1,
               "matches": sum(m.accepted for m in report.matches), "holes": len(report.holes),
               "watertight": report.verification.watertight, "volume_mm3": round(report.verification.volume, 6)}
    if file.model and file.model.unit != "millimeter":
        summary["converted_from"] = file.model.unit
    out[f"{{{METADATA_NS}}}repair"] = json.dumps(summary, separators=(",", ":"))
    if job_id:
        out[f"{{{METADATA_NS}}}job_id"] = job_id
    return out


def _thumbnail(draw: Thumbnail | None, v: np.ndarray, f: np.ndarray, kinds: np.ndarray) -> bytes | None:
    if draw is None:
        return None
    try:
        return draw(v, f, kinds)
    except Exception:  # a picture is no reason to fail a repair
        log.exception("3MF thumbnail failed")
        return None


__all__ = ["APPLICATION", "METADATA_NS", "repair_file", "repair_path"]
