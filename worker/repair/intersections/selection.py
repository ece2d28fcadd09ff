"""One operation's result from the classified arrangement: the patches it keeps and flips (paper,
"Solid modeling", Table 1; classify.select_faces), as one mesh, cleaned (of resolve: pockets.py) and
checked (verdict.py), with its report.
"""

from __future__ import annotations

import time

import numpy as np

from worker.repair.report import IntersectionReport

from .arrangement import Arrangement
from .classify import Patches, select_faces, touching_contact
from .coincidence import one_of_identical
from .flags import Flag, pt
from .geometry import I64, B, face_components
from .pockets import Kept, drop_closed, shell_volumes, split_and_drop_open
from .result import IntersectionResult, finish_flags
from .slivers import SLIVER_VOLUME
from .verdict import closed_surface, manifold_accepts, mark_untrusted


def select_result(arr: Arrangement, op: str, itself: B | None = None) -> IntersectionResult:
    """The result of op from the arrangement; itself (patches,): where a shell touching itself is
    kept as contact (classify.touching_itself), None nowhere."""
    t0 = time.perf_counter()
    flags = list(arr.flags)
    keep, flip, layered, dup_p = _membership(arr, op, itself)
    report = IntersectionReport(status="done", operation=op, tolerance=arr.tol.vertex, tolerance_derived=arr.tol_derived,
                                shells_in=arr.shells_in, **arr.counts)
    if op == "resolve" and arr.untouched and keep.all() and not flip.any():
        report.shells_out = arr.shells_in
        _close_report(report, arr, flags, t0)
        return IntersectionResult(arr.vertices, arr.faces, np.arange(len(arr.faces), dtype=np.int64), report)
    tris = arr.triangles[keep].copy()
    tris[flip[keep]] = tris[flip[keep]][:, ::-1]
    label = arr.patches.label
    contact = touching_contact(arr.patches, itself)[label][keep] if op == "resolve" else np.zeros(len(tris), bool)
    layer = layered[keep]
    dropped = ~keep
    _count_removed(report, arr, dropped, dup_p)
    used, inverse = np.unique(tris.ravel(), return_inverse=True)
    kept = Kept(arr.coords[used], inverse.reshape(-1, 3).astype(np.int64), arr.source[keep], contact)
    # the |volume| of the input shell each kept face comes from: a sliver is small beside its own shells
    # (resolve's: a boolean drops no slivers)
    shell_volume = shell_volumes(arr.vertices, arr.faces, arr.face_shell, arr.shells_in) if op == "resolve" else None
    before_slivers = np.zeros((0, 3, 3))
    if shell_volume is not None:
        kept, n_split, n_open, before_slivers = split_and_drop_open(arr, kept, layer, shell_volume)
        if n_split:
            report.note = (f"{n_split} vertices on edges or points where solids touch were split, one copy per "
                           "solid (coincident copies: push them apart before writing float32)")
        if n_open:
            flags.append(Flag("sliver_shells_dropped", [], pt(kept.vertices.mean(axis=0)), f"{n_open} pockets of "
                              "no volume, closed where coincident copies of their points are one, dropped"))
    report.closed = closed_surface(kept.faces) and manifold_accepts(kept.vertices, kept.faces)
    n_out, out_shell = face_components(kept.faces, len(kept.vertices))
    if shell_volume is not None and report.closed and n_out > arr.shells_in:
        kept, n_out, out_shell, n_slivers = drop_closed(arr, kept, n_out, out_shell, layer, shell_volume)
        if n_slivers:
            flags.append(Flag("sliver_shells_dropped", [], pt(kept.vertices.mean(axis=0)), f"{n_slivers} closed "
                              f"pockets of no volume (under {SLIVER_VOLUME:g} of the largest shell's and of their "
                              "own input shells'; of cut pieces, or flat) cut off and dropped"))
    report.shells_out = n_out
    if len(kept.faces):
        report.shells_merged = _shells_merged(arr.face_shell, kept.source, n_out, out_shell)
    mark_untrusted(report, flags, arr, op, kept.vertices, kept.faces, kept.source, n_out, out_shell, before_slivers)
    _close_report(report, arr, flags, t0)
    removed = arr.coords[arr.triangles[dropped]] if op == "resolve" else None
    return IntersectionResult(kept.vertices, kept.faces, kept.source.astype(np.int64), report, kept.contact, removed,
                              arr.source[dropped] if op == "resolve" else None)


def _membership(arr: Arrangement, op: str, itself: B | None) -> tuple[B, B, B, B]:
    """Per arrangement triangle: kept, flipped, lying on a layer (_layers); and per patch, dropped as a
    duplicate of a coplanar one. Of resolve, one of identical triangles kept (coincidence.one_of_identical)."""
    keep_p, flip_p, dup_p = select_faces(arr.patches, op, itself)
    label = arr.patches.label
    keep, flip = keep_p[label], flip_p[label]
    layered = _layers(arr.patches)[label]
    if op == "resolve":
        keep, flip = one_of_identical(arr.coords, arr.triangles, arr.source, keep, flip, arr.vertices[arr.faces],
                                      arr.tol.face, layered)
    return keep, flip, layered, dup_p


def _layers(patches: Patches) -> B:
    """(patches,) bool: a patch lying on a face of its own shell, or on a coincident face of another."""
    on_face = patches.on_own_face if patches.on_own_face is not None else np.zeros(patches.count, bool)
    return on_face | (patches.coincident_shell_min != np.iinfo(np.int64).max)


def _count_removed(report: IntersectionReport, arr: Arrangement, dropped: B, dup_p: B) -> None:
    """The report's counts of what the selection took out: interior faces (and their area), duplicate patches."""
    if dropped.any():
        t = arr.coords[arr.triangles[dropped]]
        report.area_removed_interior = float(
            0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())
    report.faces_removed_interior = int(dropped.sum())
    report.coplanar_patches_dropped = int(dup_p.sum())


def _shells_merged(face_shell: I64, source: I64, n_out: int, out_shell: I64) -> int:
    """How many input shells now share an output shell with another input shell."""
    nsh = int(face_shell.max()) + 1
    pairs = np.unique(out_shell * nsh + face_shell[source])
    per_out = np.bincount(pairs // nsh, minlength=n_out)
    return int(per_out[per_out > 1].sum())


def _close_report(report: IntersectionReport, arr: Arrangement, flags: list[Flag], t0: float) -> None:
    report.timings = {**arr.timings, "output": time.perf_counter() - t0}
    finish_flags(report, flags)
