"""Blob storage: uploads, results and reports as files under the data dir.

Layout (the same on a local disk and on a volume shared by API and workers)::

    <data_dir>/staging/<uuid>.part        an upload while it streams in
    <data_dir>/jobs/<job id>/input.<ext>  the accepted upload (ext: app.core.formats)
    <data_dir>/jobs/<job id>/result.<ext> repaired mesh, one per requested format
    <data_dir>/jobs/<job id>/input-<i>.<ext>       a CSG job's operand i > 0 (operand 0: input.<ext>)
    <data_dir>/jobs/<job id>/result.<op>.<ext>     a CSG job's result of one operation, per format
    <data_dir>/jobs/<job id>/report.json  the pipeline's report
    <data_dir>/jobs/<job id>/preview.png  input and result side by side, additions coloured
    <data_dir>/jobs/<job id>/overlay.glb  the result, one glTF primitive per face kind
    <data_dir>/jobs/<job id>/run-<token>/ a run's scratch dir, renamed into place on success

Only job ids (random UUIDs, validated) and our own names reach the filesystem; client
filenames never do.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
import uuid
from pathlib import Path

from worker.repair.params import InputFormat, MeshFormat

from .formats import FORMATS, INPUT_FORMATS

PREVIEW, OVERLAY = "preview.png", "overlay.glb"  # a succeeded repair's pictures (worker/render)


class BlobStore:
    def __init__(self, root: Path, write_through: bool = True):
        self.root = Path(root).resolve()
        self.staging = self.root / "staging"
        self.jobs = self.root / "jobs"
        self.write_through = write_through

    def ensure(self) -> None:
        self.staging.mkdir(parents=True, exist_ok=True)
        self.jobs.mkdir(parents=True, exist_ok=True)

    def job_dir(self, job_id: str) -> Path:
        return self.jobs / str(uuid.UUID(job_id))  # raises ValueError on anything but a UUID

    def input_path(self, job_id: str, fmt: InputFormat) -> Path:
        return self.job_dir(job_id) / f"input.{INPUT_FORMATS[fmt].extension}"

    def result_path(self, job_id: str, fmt: MeshFormat) -> Path:
        return self.job_dir(job_id) / result_name(fmt)

    def operand_path(self, job_id: str, index: int, fmt: InputFormat) -> Path:
        """A CSG job's operand ``index`` (the first is where a repair job's input is)."""
        if index == 0:
            return self.input_path(job_id, fmt)
        return self.job_dir(job_id) / f"input-{int(index)}.{INPUT_FORMATS[fmt].extension}"

    def csg_result_path(self, job_id: str, op: str, fmt: MeshFormat) -> Path:
        return self.job_dir(job_id) / csg_result_name(op, fmt)

    def report_path(self, job_id: str) -> Path:
        return self.job_dir(job_id) / "report.json"

    def preview_path(self, job_id: str) -> Path:
        return self.job_dir(job_id) / PREVIEW

    def overlay_path(self, job_id: str) -> Path:
        return self.job_dir(job_id) / OVERLAY

    def run_dir(self, job_id: str, token: str) -> Path:
        return self.job_dir(job_id) / f"run-{uuid.UUID(token)}"

    def new_staging_file(self) -> Path:
        return self.staging / f"{uuid.uuid4()}.part"

    def stage(self, limit: int, *, hashing: bool = True) -> StagedFile:
        """A new upload in staging, written through to disk unless the store says otherwise."""
        return StagedFile(self.new_staging_file(), limit, write_through=self.write_through, hashing=hashing)

    def adopt_upload(self, staged: Path, job_id: str, fmt: InputFormat) -> Path:
        """Move a staged upload into its job's directory."""
        target = self.input_path(job_id, fmt)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged, target)
        return target

    def delete_job(self, job_id: str) -> None:
        shutil.rmtree(self.job_dir(job_id), ignore_errors=True)

    def clean_staging(self, older_than_s: float = 3600.0) -> int:
        """Remove uploads left half-written by a process that died (other live APIs sharing the
        volume are never that slow); returns how many."""
        cutoff = time.time() - older_than_s
        removed = 0
        for path in self.staging.glob("*.part"):
            try:
                if path.stat().st_mtime < cutoff:
                    path.unlink()
                    removed += 1
            except FileNotFoundError:
                pass
        return removed

    def probe(self) -> None:
        """Raise OSError unless the data dir takes a write (for /readyz)."""
        self.ensure()
        probe = self.staging / f".probe-{uuid.uuid4()}"
        probe.write_bytes(b"ok")
        probe.unlink()


def result_name(fmt: MeshFormat) -> str:
    """The file name of a result in ``fmt``, in the job's dir and in a run's scratch dir."""
    return f"result.{FORMATS[fmt].extension}"


_CSG_OPERATIONS = frozenset({"union", "intersection", "difference"})


def csg_result_name(op: str, fmt: MeshFormat) -> str:
    """The file name of a CSG job's result of ``op`` in ``fmt`` (job dir and run scratch dir)."""
    if op not in _CSG_OPERATIONS:
        raise ValueError(f"not a CSG operation: {op!r}")
    return f"result.{op}.{FORMATS[fmt].extension}"


_IOV_MAX = 1024  # buffers per writev(2) call (Linux's IOV_MAX)
_fadvise = getattr(os, "posix_fadvise", None)  # not on macOS
_fdatasync = getattr(os, "fdatasync", os.fsync)


class StagedFile:
    """An upload being written: counts bytes, hashes them (unless not ``hashing``), stops at ``limit``.

    ``write_through``: each block's writeback starts as soon as it is written, the blocks
    already on disk leave the page cache, and :meth:`close` returns once the whole file is on
    disk (``fdatasync``). An accepted upload is then durable before its 202, and a stream of
    uploads reuses a few MiB of cache pages instead of taking fresh ones for every byte (the
    worker reads the file once, later, perhaps on another host; measured in bench/README.md,
    "Service benchmark").
    """

    def __init__(self, path: Path, limit: int, write_through: bool = False, hashing: bool = True):
        self.path = path
        self.limit = limit
        self.size = 0
        self.head = b""  # the first bytes, for sniffing
        self.write_through = write_through
        self._sha = hashlib.sha256() if hashing else None
        self._fh = open(path, "wb", buffering=0)  # noqa: SIM115  (closed in close())
        self._cached_from = 0  # with write_through: bytes before this have left the page cache

    def write(self, *chunks: bytes) -> bool:
        """Append the chunks (one gathered write, no copy); False, nothing written, past the limit."""
        size = sum(map(len, chunks))
        if self.size + size > self.limit:
            return False
        for chunk in chunks:
            if len(self.head) < 4096:
                self.head += chunk[: 4096 - len(self.head)]
            if self._sha is not None:
                self._sha.update(chunk)
        fd = self._fh.fileno()
        for i in range(0, len(chunks), _IOV_MAX):
            group = chunks[i:i + _IOV_MAX]
            done, want = os.writev(fd, group), sum(map(len, group))
            if done < want:  # a short write: finish the group the plain way
                rest = memoryview(b"".join(group))[done:]
                while rest:
                    rest = rest[os.write(fd, rest):]
        if self.write_through and _fadvise is not None:
            # DONTNEED starts writeback of the dirty range and drops the pages already clean:
            # the previous block's (its writeback began one call ago). A large folio is dropped
            # only when the range covers it whole; close() drops whatever is left.
            _fadvise(fd, self._cached_from, self.size + size - self._cached_from, os.POSIX_FADV_DONTNEED)
            self._cached_from = self.size
        self.size += size
        return True

    @property
    def hashing(self) -> bool:
        return self._sha is not None

    @property
    def sha256(self) -> str | None:
        """Hex digest of the bytes so far; None when not hashing."""
        return self._sha.hexdigest() if self._sha is not None else None

    def close(self) -> None:
        """Close the file; with ``write_through``, once its bytes are on disk and out of the cache."""
        if self._fh.closed:
            return
        if self.write_through:
            fd = self._fh.fileno()
            _fdatasync(fd)
            if _fadvise is not None:
                _fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
        self._fh.close()

    def discard(self) -> None:
        """Close without waiting for the disk, and remove the file."""
        self._fh.close()
        self.path.unlink(missing_ok=True)


def file_sha256(path: Path | str, block: int = 1024 * 1024, *, drop_cache: bool = False) -> str:
    """SHA-256 of a file, read in blocks. ``drop_cache``: the pages read leave the page cache as
    they are hashed (for a file nobody reads again soon: the API's writes reuse them)."""
    sha = hashlib.sha256()
    drop = _fadvise if drop_cache else None
    offset = 0
    with open(path, "rb", buffering=0) as fh:
        while chunk := fh.read(block):
            sha.update(chunk)
            if drop is not None:  # this block and the one before: a large folio spanning both goes only whole
                start = max(0, offset - block)
                drop(fh.fileno(), start, offset + len(chunk) - start, os.POSIX_FADV_DONTNEED)
            offset += len(chunk)
        if drop is not None:
            drop(fh.fileno(), 0, 0, os.POSIX_FADV_DONTNEED)
    return sha.hexdigest()
