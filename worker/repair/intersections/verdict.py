"""Whether a result can be trusted: closed (every edge of two faces, manifold3d accepts it), not
pinched apart, and (of resolve) the union of what its input encloses at check points.

A result that fails is kept but marked not closed, with a note and a flag: the pipeline keeps the
input then (paper, "Numerical accuracy": ambiguous topology is flagged, not hidden).
"""

from __future__ import annotations

import manifold3d
import numpy as np

from worker.repair.report import IntersectionReport

from .agreement import changed_faces, disagreements
from .arrangement import Arrangement
from .flags import Flag, pt
from .geometry import F64, I64, edge_table
from .slivers import genus
from .tolerances import MAX_MERGE_SPAN_FACTOR


def closed_surface(faces: I64) -> bool:
    """Every edge has exactly two faces, using it once in each direction."""
    if len(faces) == 0:
        return True
    edges, fe = edge_table(faces)
    cnt = np.bincount(fe.ravel(), minlength=len(edges))
    if (cnt != 2).any():
        return False
    forward = (faces.ravel() < faces[:, [1, 2, 0]].ravel()).astype(np.int64)
    fw = np.bincount(fe.ravel(), weights=forward, minlength=len(edges))
    return bool((fw == 1).all())


def manifold_accepts(vertices: F64, faces: I64) -> bool:
    """manifold3d accepts the result (the pipeline's and the scorer's validity test)."""
    if len(faces) == 0:
        return True
    mesh = manifold3d.Mesh(vert_properties=np.ascontiguousarray(vertices, np.float32),
                           tri_verts=np.ascontiguousarray(faces, np.uint32))
    try:
        return bool(manifold3d.Manifold(mesh).status() == manifold3d.Error.NoError)
    except Exception:  # noqa: BLE001 - manifold3d raises ManifoldError on some non-manifold input
        return False


def mark_untrusted(report: IntersectionReport, flags: list[Flag], arr: Arrangement, op: str, vertices: F64,
                   faces: I64, source: I64, n_out: int, out_shell: I64, before_slivers: F64) -> None:
    """report.closed set False, with a note and a flag, where the result is not closed, or (of resolve)
    pinched apart or not the union of its input. before_slivers (t,3,3): resolve's triangles before
    the sliver drops (a boolean's: none)."""
    if not report.closed:
        report.note = "some edge of the result does not have exactly two faces, or manifold3d rejects it"
        flags.append(Flag("not_closed", [], pt(vertices.mean(axis=0)) if len(vertices) else
                          (0.0, 0.0, 0.0), "some edge of the result does not have exactly two faces, or "
                          "manifold3d rejects it"))
    elif op == "resolve" and n_out > arr.shells_in and _pinched(arr, out_shell, source):
        # a union joins shells or drops them; more shells than came in means vertices merged within
        # tolerance pinched a shell apart (a fold of a stitched crack), not a union, unless the shells
        # that came apart meet themselves (the lobes of a shell crossing or folding onto itself may meet
        # at points only: split there, they are shells of their own)
        report.closed = False
        report.note = f"{arr.shells_in} shells in, {n_out} out: vertices merged within tolerance pinched a shell apart"
        flags.append(Flag("shell_split", [], pt(vertices.mean(axis=0)), f"{arr.shells_in} shells in, {n_out} "
                          "out: result not trusted"))
    elif op == "resolve" and len(faces):
        wrong = _not_the_union(arr, vertices, faces, before_slivers)
        if len(wrong):
            # a patch kept or dropped by a wrong decision: the result is closed but not the union
            report.closed = False
            report.note = f"{len(wrong)} check points inside the result but not the input, or the other way"
            flags.append(Flag("not_the_union", [], pt(wrong[0]), f"{len(wrong)} of the check points are "
                              "inside the result but not the input, or the other way: result not trusted"))


def _pinched(arr: Arrangement, out_shell: I64, source: I64) -> bool:
    """Some input shell that neither crosses nor touches itself is in more than one output shell."""
    split = np.unique(np.stack([arr.face_shell[source], out_shell], axis=1), axis=0)[:, 0]
    pieces = np.bincount(split, minlength=arr.shells_in)
    return bool(((pieces > 1) & ~arr.meets_itself).any())


def _not_the_union(arr: Arrangement, vertices: F64, faces: I64, before_slivers: F64) -> F64:
    """(w,3) check points inside the result but not the input, or the other way (agreement.disagreements)."""
    pockets = _dropped_triangles(before_slivers, vertices, faces) if len(before_slivers) > len(faces) else None
    wrong = disagreements(arr.vertices, arr.faces, vertices, faces,
                          merge_span=MAX_MERGE_SPAN_FACTOR * arr.tol.vertex, dropped=pockets)
    if not len(wrong) and pockets is not None and genus(faces, len(vertices)) > genus(arr.faces, len(arr.vertices)):
        # cavities of no volume filled cannot make a handle, but a result with handles its input has
        # not has them through folds of the shell (a turned-over needle over a crack's stitch,
        # bench/README.md fillet5): the filled cavities do not excuse it
        wrong = disagreements(arr.vertices, arr.faces, vertices, faces,
                              merge_span=MAX_MERGE_SPAN_FACTOR * arr.tol.vertex, dropped=pockets,
                              cavities_filled=False)
    return wrong


def _dropped_triangles(before: F64, vertices: F64, faces: I64) -> F64:
    """(d, 3, 3) the triangles of before (t, 3, 3) that the sliver drops took out of the result."""
    v_before = before.reshape(-1, 3)
    gone, _ = changed_faces(v_before, np.arange(len(v_before)).reshape(-1, 3), vertices, faces)
    return before[gone]
