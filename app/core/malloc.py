"""glibc ``mallopt`` for this process, shared by the API's and the repair's heap tuning
(app/api/allocator.py, worker/allocator.py)."""

from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD = -1  # <malloc.h>
M_MMAP_THRESHOLD = -3
M_MMAP_MAX = -4
M_ARENA_MAX = -8


def set_mallopt(options: dict[int, int], env_names: tuple[str, ...]) -> bool:
    """Apply each ``mallopt(param, value)`` in order, stopping at the first refused; True when all took effect.

    False (and nothing changed) off Linux, on a libc whose ``mallopt`` refuses them (musl's is
    a stub), or when the environment already sets any of ``env_names`` (``MALLOC_*_`` win).
    """
    if not sys.platform.startswith("linux"):
        return False
    if any(name in os.environ for name in env_names):
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
    mallopt.restype = ctypes.c_int
    for param, value in options.items():
        if not mallopt(param, value):
            return False
    return True
