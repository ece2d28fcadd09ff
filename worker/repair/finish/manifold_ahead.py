"""manifold3d's verdict on a large clean mesh, started before the repair reaches verification.

manifold3d's ingest is the largest single cost of repairing a clean 1M-triangle mesh (1.3–1.5 s
of CPU on the trimesh torus, more than admesh's whole run; bench/README.md). Its verdict is
decided by its first phase: the input's checks (finite coordinates, indices in range) and the
pairing of every halfedge with one opposite one (``IsManifold``). The phases after it (pinched
vertices split, normals and coplanar faces, degenerate edges collapsed, sorting for its
collider) build the ``Manifold`` and reject nothing finite input can reach; they are half of the
ingest's CPU. So the ingest runs under an ``ExecutionContext`` whose progress is watched: once
the first phase is done (progress > 0: manifold3d counts a phase only after it passed), the
ingest is cancelled, and manifold3d's verdict is ``no_error`` with ``manifold3d_scope``
``"manifold_check"`` in the report. An ingest that fails fails in that first phase, with its
own status, as a full one would.

``ExecutionContext.from_mesh`` releases the GIL, so run in a thread it overlaps the topology
and shell work on a second core. It is started on the cleaned mesh, the mesh verified when the
repair changes nothing, and cancelled as soon as topology finds something to repair (a border, a
pinch, a flip). Its memory is its first phase's, so beside topology's temporaries the peak RSS stays
lower than a whole ingest after topology gave (bench/README.md).

The verdict is used only for the very arrays that verification passes to manifold3d
(float32 coordinates, uint32 indices, compared bit for bit) and only when manifold3d
accepted them; anything else runs ``manifold3d_status`` as before, so the report is the
same either way but for its scope.
"""

from __future__ import annotations

import threading

import numpy as np

from worker.repair.background import Background, core_to_spare
from worker.repair.report import ManifoldScope

# Below this many faces manifold3d takes under ~0.25 s and the thread buys little.
AHEAD_MIN_FACES = 250_000
# The manifold3d whose ingest's first phase holds every check it makes of finite input (its
# ``Impl(const MeshGLP&)``); under another the ingest runs to its end.
EARLY_STOP_MAJOR = 4
# How often the watcher looks at the ingest's progress (s). The two short phases after the check run to
# their end anyway (a cancel is observed between phases: ~0.1 s at 1M faces), so a look every 10 ms stops
# it before the costly ones; each look takes the GIL from the stages, so not more often.
WATCH_INTERVAL = 0.01


class ManifoldAhead:
    """manifold3d's ingest of (vertices, faces) running in a thread, stopped once its manifold
    check passed; ``accepts`` asks for its verdict."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import manifold3d as m3d

        # the Mesh holds manifold3d's own copy; its arrays are views of that copy, what it ingests
        self._mesh = m3d.Mesh(vert_properties=np.ascontiguousarray(vertices, dtype=np.float32),
                              tri_verts=np.ascontiguousarray(faces, dtype=np.uint32))
        self._context = m3d.ExecutionContext()
        self._ok_in_full = False  # the whole ingest ran and said NoError
        self._checked = False  # its first phase (the manifold check) was seen passed, then it was stopped
        self._stopped = threading.Event()  # the ingest returned or raised
        # not daemons: manifold3d asks that a thread in its calls be joined before the interpreter exits
        self._thread = threading.Thread(target=self._run, args=(self._mesh,), name="manifold-ahead")
        self._watcher = threading.Thread(target=self._watch, name="manifold-ahead-watch")
        self._thread.start()
        try:
            self._watcher.start()
        except RuntimeError:  # no second thread: stop the first and let verification run manifold3d
            self._context.cancel()
            self._thread.join()
            raise

    @property
    def scope(self) -> ManifoldScope:
        """What of manifold3d's ingest ran (valid once ``accepts`` returned)."""
        return "manifold_check" if self._checked and not self._ok_in_full else "ingest"

    def _run(self, mesh: object) -> None:
        try:
            status = self._context.from_mesh(mesh).status()  # type: ignore[arg-type]
            self._ok_in_full = getattr(status, "name", str(status)) == "NoError"
        except Exception:  # noqa: BLE001 - stopped by the watcher, or rejected: ``_checked`` says which
            pass
        finally:
            self._stopped.set()

    def _watch(self) -> None:
        import manifold3d as m3d

        if m3d.version()[0] != EARLY_STOP_MAJOR:
            return
        # progress is 1.0 before the ingest starts and when it ends; a phase counts once passed
        while not self._stopped.wait(WATCH_INTERVAL):
            if 0.0 < self._context.progress() < 1.0:
                self._checked = True
                self._context.cancel()
                return

    def cancel(self, *, wait: bool = True) -> None:
        """Stop the ingest (the mesh will change) and wait for the threads, unless not ``wait``: a cancel is
        observed only between phases, so the first one runs to its end (they are not daemons: the
        interpreter joins them before it exits)."""
        self._context.cancel()
        if wait:
            self._join()

    def _join(self) -> None:
        self._thread.join()
        self._watcher.join()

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
        self._join()
        return self._ok_in_full or self._checked


def start_ahead(vertices: np.ndarray, faces: np.ndarray) -> ManifoldAhead | None:
    """A ``ManifoldAhead`` on a mesh of at least ``AHEAD_MIN_FACES`` faces, else None (also when no
    thread can be started, as under a job's address-space limit, or manifold3d has no ``ExecutionContext``
    (3.x): verification then runs manifold3d)."""
    if len(faces) < AHEAD_MIN_FACES:
        return None
    try:
        return ManifoldAhead(vertices, faces)
    except (RuntimeError, AttributeError):
        return None


class SolidAhead:
    """The per-face volume and area terms (``six_volumes_and_areas``) of a large cleaned mesh, the sums of
    the shells stage and verification, made in a thread beside topology (numpy releases the GIL: on the
    second core they cost no wall time). Handed out only for the very arrays they were computed on
    (compared bit for bit), so the report is the same either way; ``cancel`` stops the work between two
    quarters once topology finds something to repair or more than one shell."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self._vertices, self._faces = vertices, faces
        self._stop = threading.Event()
        self._work = Background(self._compute)

    def _compute(self) -> tuple[np.ndarray, np.ndarray] | None:
        from worker.repair.geometry import FACE_BLOCK, six_volumes_and_areas

        # in quarters (whole blocks: the same per-face numbers) so that a cancel is seen soon
        step = FACE_BLOCK * max(1, -(-len(self._faces) // (4 * FACE_BLOCK)))
        parts = []
        for s in range(0, len(self._faces), step):
            if self._stop.is_set():
                return None
            parts.append(six_volumes_and_areas(self._vertices, self._faces[s : s + step]))
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def cancel(self) -> None:
        """Stop (the mesh will change, or the terms are not wanted); returns at once."""
        self._stop.set()

    def terms(self, vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """``six_volumes_and_areas(vertices, faces)`` if computed on exactly this mesh, else None."""
        same_v = vertices is self._vertices or (vertices.shape == self._vertices.shape and vertices.dtype
                                                == self._vertices.dtype and np.array_equal(
            vertices.view(np.uint64), self._vertices.view(np.uint64)))
        same_f = faces is self._faces or (faces.shape == self._faces.shape and np.array_equal(faces, self._faces))
        if not (same_v and same_f):
            return None
        try:
            return self._work.result()
        except Exception:  # noqa: BLE001 - the shells stage computes them again, and raises there
            return None


def start_solid_ahead(vertices: np.ndarray, faces: np.ndarray) -> SolidAhead | None:
    """A ``SolidAhead`` on a float64 mesh of at least ``AHEAD_MIN_FACES`` faces with a core to spare, else
    None."""
    if len(faces) < AHEAD_MIN_FACES or vertices.dtype != np.float64 or not core_to_spare():
        return None
    return SolidAhead(vertices, faces)
