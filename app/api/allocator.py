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

from app.core.malloc import M_MMAP_THRESHOLD, M_TRIM_THRESHOLD, set_mallopt

MiB = 1024 * 1024
MMAP_THRESHOLD = 4 * MiB  # above every body chunk, flush block and framing-scan buffer
TRIM_THRESHOLD = 64 * MiB


def keep_freed_memory(mmap_threshold: int = MMAP_THRESHOLD, trim_threshold: int = TRIM_THRESHOLD) -> bool:
    """Set glibc's mmap and trim thresholds for this process; True when both took effect.

    False (and nothing changed) off Linux, on a libc without ``mallopt`` that accepts them
    (musl's is a stub), or when the environment already sets ``MALLOC_MMAP_THRESHOLD_`` or
    ``MALLOC_TRIM_THRESHOLD_``.
    """
    return set_mallopt({M_MMAP_THRESHOLD: mmap_threshold, M_TRIM_THRESHOLD: trim_threshold},
                       ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_"))
