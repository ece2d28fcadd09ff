"""Blob layout: only our names reach the filesystem; stale staging files are cleaned."""

from __future__ import annotations

import os
import time
import uuid

import pytest

from app.blobs import BlobStore, StagedFile


def test_job_paths_accept_only_uuids(tmp_path):
    blobs = BlobStore(tmp_path)
    job_id = str(uuid.uuid4())
    assert blobs.result_path(job_id, "stl") == tmp_path.resolve() / "jobs" / job_id / "result.stl"
    for bad in ("../../etc", "x/../../y", "", "0" * 36):
        with pytest.raises(ValueError):
            blobs.job_dir(bad)


def test_staged_file_counts_hashes_and_stops_at_limit(tmp_path):
    import hashlib

    staged = StagedFile(tmp_path / "a.part", limit=10)
    assert staged.write(b"hello") and staged.write(b"world")
    assert not staged.write(b"!")  # 11 > 10: refused, nothing written
    staged.close()
    assert (staged.size, staged.sha256, staged.head) == (10, hashlib.sha256(b"helloworld").hexdigest(), b"helloworld")
    assert (tmp_path / "a.part").read_bytes() == b"helloworld"
    staged.discard()
    assert not (tmp_path / "a.part").exists()


def test_clean_staging_removes_only_stale_parts(tmp_path):
    blobs = BlobStore(tmp_path)
    blobs.ensure()
    old, fresh = blobs.new_staging_file(), blobs.new_staging_file()
    old.write_bytes(b"x")
    fresh.write_bytes(b"y")
    an_hour_ago = time.time() - 3700
    os.utime(old, (an_hour_ago, an_hour_ago))
    assert blobs.clean_staging(older_than_s=3600) == 1
    assert not old.exists() and fresh.exists()


def test_staged_file_takes_more_chunks_than_one_writev_can(tmp_path):
    chunks = [bytes([i % 251]) * 7 for i in range(5000)]
    staged = StagedFile(tmp_path / "b.part", limit=10**6)
    assert staged.write(*chunks)
    staged.close()
    assert (tmp_path / "b.part").read_bytes() == b"".join(chunks) and staged.size == 35000
