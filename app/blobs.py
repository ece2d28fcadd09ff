"""Blob storage: uploads, results and reports as files under the data dir.

Layout (the same on a local disk and on a volume shared by API and workers)::

    <data_dir>/staging/<uuid>.part        an upload while it streams in
    <data_dir>/jobs/<job id>/input.<ext>  the accepted upload (ext = stl | 3mf | obj)
    <data_dir>/jobs/<job id>/result.<fmt> repaired mesh, one per requested format
    <data_dir>/jobs/<job id>/report.json  the pipeline's report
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


class BlobStore:
    def __init__(self, root: Path):
        self.root = Path(root).resolve()
        self.staging = self.root / "staging"
        self.jobs = self.root / "jobs"

    def ensure(self) -> None:
        self.staging.mkdir(parents=True, exist_ok=True)
        self.jobs.mkdir(parents=True, exist_ok=True)

    def job_dir(self, job_id: str) -> Path:
        return self.jobs / str(uuid.UUID(job_id))  # raises ValueError on anything but a UUID

    def input_path(self, job_id: str, ext: str) -> Path:
        return self.job_dir(job_id) / f"input.{ext}"

    def result_path(self, job_id: str, fmt: str) -> Path:
        return self.job_dir(job_id) / f"result.{fmt}"

    def report_path(self, job_id: str) -> Path:
        return self.job_dir(job_id) / "report.json"

    def run_dir(self, job_id: str, token: str) -> Path:
        return self.job_dir(job_id) / f"run-{uuid.UUID(token)}"

    def new_staging_file(self) -> Path:
        return self.staging / f"{uuid.uuid4()}.part"

    def adopt_upload(self, staged: Path, job_id: str, ext: str) -> Path:
        """Move a staged upload into its job's directory."""
        target = self.input_path(job_id, ext)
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


_IOV_MAX = 1024  # buffers per writev(2) call (Linux's IOV_MAX)


class StagedFile:
    """An upload being written: counts bytes, hashes them, stops at ``limit``."""

    def __init__(self, path: Path, limit: int):
        self.path = path
        self.limit = limit
        self.size = 0
        self.head = b""  # the first bytes, for sniffing
        self._sha = hashlib.sha256()
        self._fh = open(path, "wb", buffering=0)  # noqa: SIM115  (closed in close())

    def write(self, *chunks: bytes) -> bool:
        """Append the chunks (one gathered write, no copy); False, nothing written, past the limit."""
        size = sum(map(len, chunks))
        if self.size + size > self.limit:
            return False
        for chunk in chunks:
            if len(self.head) < 4096:
                self.head += chunk[: 4096 - len(self.head)]
            self._sha.update(chunk)
        fd = self._fh.fileno()
        for i in range(0, len(chunks), _IOV_MAX):
            group = chunks[i:i + _IOV_MAX]
            done, want = os.writev(fd, group), sum(map(len, group))
            if done < want:  # a short write: finish the group the plain way
                rest = memoryview(b"".join(group))[done:]
                while rest:
                    rest = rest[os.write(fd, rest):]
        self.size += size
        return True

    @property
    def sha256(self) -> str:
        return self._sha.hexdigest()

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()

    def discard(self) -> None:
        self.close()
        self.path.unlink(missing_ok=True)
