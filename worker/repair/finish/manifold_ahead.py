"""manifold3d's verdict on a large clean mesh, started before the repair reaches verification.

manifold3d's ingest is the largest single cost of repairing a clean 1M-triangle mesh (about
1 s, as much as admesh's whole run; bench/README.md). ``Manifold(mesh)`` holds the GIL for
all of it, but ``ExecutionContext.from_mesh`` (the same ingest, cancellable) releases it, so
run in a thread it overlaps the topology, shell, intersection and write work on a second
core. It is started on the cleaned mesh once topology finds nothing to repair (closed,
edge- and vertex-manifold, consistently oriented): the mesh verified when the repair changes
nothing. Started before topology it overlapped more, but beside topology's temporaries the
peak RSS of a 1.31M-face mesh reached 994 MB (bench/README.md).

The verdict is used only for the very arrays that verification passes to manifold3d
(float32 coordinates, uint32 indices, compared bit for bit) and only when manifold3d
accepted them; anything else runs ``manifold3d_status`` as before, so the report is the
same either way.
"""

from __future__ import annotations

import threading

import numpy as np

# Below this many faces manifold3d takes under ~0.25 s and the thread buys little.
AHEAD_MIN_FACES = 250_000


class ManifoldAhead:
    """manifold3d's ingest of (vertices, faces) running in a thread; ``accepts`` asks for its verdict."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import manifold3d as m3d

        # the Mesh holds manifold3d's own copy; its arrays are views of that copy, what it ingests
        self._mesh = m3d.Mesh(vert_properties=np.ascontiguousarray(vertices, dtype=np.float32),
                              tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
        self._context = m3d.ExecutionContext()
        self._ok = False
        # not a daemon: manifold3d asks that a thread in its calls be joined before the interpreter exits
        self._thread = threading.Thread(target=self._run, args=(self._mesh,), name="manifold-ahead")
        self._thread.start()

    def _run(self, mesh: object) -> None:
        try:
            status = self._context.from_mesh(mesh).status()  # type: ignore[arg-type]
        except Exception:  # noqa: BLE001 - cancelled or rejected: verification runs manifold3d itself
            return
        self._ok = getattr(status, "name", str(status)) == "NoError"

    def cancel(self) -> None:
        """Stop the ingest (the mesh will change) and wait for the thread."""
        self._context.cancel()
        self._thread.join()

    def accepts(self, vertices: np.ndarray, faces: np.ndarray) -> bool:
        """Did manifold3d accept exactly this mesh (as ``manifold3d_status`` passes it)? False: ask it again."""
        ingested_v, ingested_f = self._mesh.vert_properties, self._mesh.tri_verts
        same = vertices.shape == ingested_v.shape and faces.shape == ingested_f.shape
        same = same and np.array_equal(faces, ingested_f) and np.array_equal(
            np.ascontiguousarray(vertices, dtype=np.float32).view(np.uint32),
            np.ascontiguousarray(ingested_v).view(np.uint32))
        if not same:
            self.cancel()
            return False
        self._thread.join()
        return self._ok


def start_ahead(vertices: np.ndarray, faces: np.ndarray) -> ManifoldAhead | None:
    """A ``ManifoldAhead`` on a mesh of at least ``AHEAD_MIN_FACES`` faces, else None (also when no
    thread can be started, as under a job's address-space limit: verification then runs manifold3d)."""
    if len(faces) < AHEAD_MIN_FACES:
        return None
    try:
        return ManifoldAhead(vertices, faces)
    except RuntimeError:
        return None
