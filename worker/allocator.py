"""glibc malloc tuning for a repair process: big arrays from the heap, freed memory kept for reuse.

A repair allocates and frees arrays of tens of MB stage after stage. With glibc's defaults
each one above the mmap threshold is a fresh ``mmap`` whose pages are faulted in (and zeroed)
again; from the heap, with no trimming, the next array reuses pages already touched. On a
clean 1M-triangle torus: 122k → 80k page faults, 0.45 → 0.30 s of system time, peak RSS
+3 MB (bench/README.md, "clean 1M inputs"). The process is short-lived, so keeping its
peak until exit costs nothing. ``MALLOC_*_`` environment variables, when set, win.
"""

from __future__ import annotations

from app.core.malloc import M_ARENA_MAX, M_MMAP_MAX, M_TRIM_THRESHOLD, set_mallopt

TRIM_THRESHOLD = 2**31 - 1  # mallopt takes an int: never trim below 2 GiB of free heap top


def keep_heap_for_reuse() -> bool:
    """No ``mmap`` for big blocks and no trimming, for this process; True when both took effect.

    False (and nothing changed) off Linux, on a libc whose ``mallopt`` refuses them (musl's is
    a stub), or when the environment already sets ``MALLOC_MMAP_MAX_`` or ``MALLOC_TRIM_THRESHOLD_``.
    Threads share the one heap too (``MALLOC_ARENA_MAX`` unset): the thread that runs manifold3d's
    ingest on a clean mesh (``finish.manifold_ahead``) then reuses pages the stages before it
    freed instead of growing an arena of its own (noisy 1.31M icosphere: peak RSS 1,031 -> 899-954 MiB).
    """
    set_mallopt({M_ARENA_MAX: 1}, ("MALLOC_ARENA_MAX",))
    return set_mallopt({M_MMAP_MAX: 0, M_TRIM_THRESHOLD: TRIM_THRESHOLD},
                       ("MALLOC_MMAP_MAX_", "MALLOC_TRIM_THRESHOLD_"))
