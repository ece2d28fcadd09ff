"""Repair-process stand-ins for the executor's tests (module-level: the forkserver imports them)."""

from __future__ import annotations

import mmap
import os
import resource
import signal
import time
from typing import Any

from worker.child import ChildSpec, watch_peak


def _exhaust(spec: ChildSpec, peak: Any) -> None:
    """Map memory in 8 MiB steps under the job's RLIMIT_AS until the kernel refuses."""
    watch_peak(peak)
    resource.setrlimit(resource.RLIMIT_AS, (spec.memory_limit_bytes, spec.memory_limit_bytes))
    held = []
    try:
        while True:
            held.append(mmap.mmap(-1, 8 * 1024 * 1024))
            time.sleep(0.001)
    except OSError:
        time.sleep(0.05)  # what native code does next is die; let the sampler see the peak first


def exhaust_then_sigsegv(spec: ChildSpec, conn: Any, peak: Any = None) -> None:
    _exhaust(spec, peak)
    os.kill(os.getpid(), signal.SIGSEGV)


def exhaust_then_sigkill(spec: ChildSpec, conn: Any, peak: Any = None) -> None:
    _exhaust(spec, peak)
    os.kill(os.getpid(), signal.SIGKILL)


def crash_at_once(spec: ChildSpec, conn: Any, peak: Any = None) -> None:
    watch_peak(peak)
    time.sleep(0.05)
    os.kill(os.getpid(), signal.SIGSEGV)
