"""glibc malloc tuning for the API process: keep freed request-body buffers for reuse.

An upload reaches the app as chunks of up to 256 KiB, and uvloop, httptools and uvicorn
each copy a chunk into a new buffer before our code sees it. With glibc's default
(dynamic) thresholds those buffers either come from ``mmap`` or are trimmed off the heap top
as soon as they are freed, so nearly every chunk is written into fresh pages (page faults
and CPU measured in bench/README.md, "Service benchmark"). Keeping up to ``trim_threshold``
bytes of freed heap costs that much resident memory at most, once, after a burst of
concurrent uploads.

Only the API process does this (``printprep serve`` / ``printprep api``); the service's repair
processes keep glibc's defaults (``printprep repair`` on the command line tunes its own heap:
``worker/allocator.py``). ``MALLOC_*_`` environment variables, when set, win: then nothing is
changed.
"""

from __future__ import annotations

import ctypes
import os
import sys

MiB = 1024 * 1024
M_TRIM_THRESHOLD = -1  # <malloc.h>
M_MMAP_THRESHOLD = -3

MMAP_THRESHOLD = 4 * MiB  # above every body chunk, flush block and framing-scan buffer
TRIM_THRESHOLD = 64 * MiB


def keep_freed_memory(mmap_threshold: int = MMAP_THRESHOLD, trim_threshold: int = TRIM_THRESHOLD) -> bool:
    """Set glibc's mmap and trim thresholds for this process; True when both took effect.

    False (and nothing changed) off Linux, on a libc without ``mallopt`` that accepts them
    (musl's is a stub), or when the environment already sets ``MALLOC_MMAP_THRESHOLD_`` or
    ``MALLOC_TRIM_THRESHOLD_``.
    """
    if not sys.platform.startswith("linux"):
        return False
    if any(name in os.environ for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    return bool(mallopt(M_MMAP_THRESHOLD, mmap_threshold)) and bool(mallopt(M_TRIM_THRESHOLD, trim_threshold))
