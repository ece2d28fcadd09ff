"""Blob layout: only our names reach the filesystem; stale staging files are cleaned."""

from __future__ import annotations

import mmap
import os
import sys
import time
import uuid

import pytest

from app.core.blobs import BlobStore, StagedFile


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



def _resident_pages(path) -> int:
    """Pages of the file in the page cache: mincore(2) on a mapping of it (Linux)."""
    import ctypes
    import mmap

    libc = ctypes.CDLL(None, use_errno=True)
    libc.mmap.restype = ctypes.c_void_p
    libc.mmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_long]
    libc.mincore.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    libc.munmap.argtypes = [ctypes.c_void_p, ctypes.c_size_t]
    size = path.stat().st_size
    vec = (ctypes.c_ubyte * -(-size // mmap.PAGESIZE))()
    with open(path, "rb") as fh:
        address = libc.mmap(None, size, mmap.PROT_READ, mmap.MAP_SHARED, fh.fileno(), 0)
        assert address not in (None, ctypes.c_void_p(-1).value)
        try:
            assert libc.mincore(address, size, vec) == 0, ctypes.get_errno()
        finally:
            libc.munmap(address, size)
    return sum(b & 1 for b in vec)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="posix_fadvise and mincore are Linux's here")
def test_staged_file_written_through_leaves_the_page_cache(tmp_path):
    blocks = [os.urandom(1 << 20) for _ in range(4)]
    cached = StagedFile(tmp_path / "cached.part", limit=1 << 30)
    through = StagedFile(tmp_path / "through.part", limit=1 << 30, write_through=True)
    for block in blocks:
        assert cached.write(block) and through.write(block)
    cached.close()
    through.close()
    assert _resident_pages(tmp_path / "cached.part") == 4 * (1 << 20) // mmap.PAGESIZE
    assert _resident_pages(tmp_path / "through.part") == 0
    assert (tmp_path / "through.part").read_bytes() == b"".join(blocks) == (tmp_path / "cached.part").read_bytes()


def test_staged_file_without_hashing_counts_but_has_no_digest(tmp_path):
    staged = StagedFile(tmp_path / "c.part", limit=100, hashing=False)
    assert staged.write(b"abc", b"de")
    staged.close()
    assert (staged.size, staged.sha256, staged.head) == (5, None, b"abcde")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="posix_fadvise and mincore are Linux's here")
def test_file_sha256_can_leave_the_page_cache_as_it_reads(tmp_path):
    import hashlib

    from app.core.blobs import file_sha256

    data = os.urandom(3 << 20)
    path = tmp_path / "input.stl"
    with open(path, "wb") as fh:  # on disk, as an accepted upload is: its cached pages are clean
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()
    assert _resident_pages(path) == len(data) // mmap.PAGESIZE  # just read: cached
    assert file_sha256(path, block=1 << 20, drop_cache=True) == hashlib.sha256(data).hexdigest()
    assert _resident_pages(path) == 0
