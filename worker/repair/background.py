"""A call run in a thread beside the pipeline, for work that releases the GIL (scipy's cKDTree
queries, manifold3d's ``ExecutionContext.from_mesh``): on a second core it costs no wall time."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")

# None: threads beside the pipeline when ``core_to_spare`` finds a core for them; True / False: always / never.
THREADS: bool | None = None
# Half a core of the 1-minute load average over all but one CPU still counts as one idle: the average lags.
LOAD_SLACK = 0.5


def core_to_spare() -> bool:
    """Whether a thread beside the pipeline would have a core of its own: two CPUs or more for this process
    and a 1-minute load average under all but one of them (``LOAD_SLACK``). Without one the thread's work
    is the same CPU on the same core, plus the page faults and GIL hand-offs of two live threads (the clean
    1M trimesh torus at load 7 on 2 cores: 1.65 against 1.52 s of CPU, +90 MB peak RSS; bench/README.md).
    What a thread computes is the serial result either way."""
    if THREADS is not None:
        return THREADS
    try:
        cpus = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cpus = os.cpu_count() or 1
    if cpus < 2:
        return False
    try:
        load = os.getloadavg()[0]
    except OSError:  # no load average to read: as before, the threads
        return True
    return load <= cpus - 1 + LOAD_SLACK


class Background(Generic[T]):
    """``function()`` started in a thread now; ``result()`` waits for it and returns its value or
    raises its exception in the caller's thread (so a stage's error handling sees it)."""

    def __init__(self, function: Callable[[], T]) -> None:
        self._function = function
        self._value: T | None = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = threading.Thread(target=self._run, name="printprep-background")
        try:
            self._thread.start()
        except RuntimeError:  # no room for a thread (a job's address-space limit): run it here instead
            self._thread = None
            self._run()

    def _run(self) -> None:
        try:
            self._value = self._function()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller by result()
            self._error = exc

    def result(self) -> T:
        if self._thread is not None:
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._value  # type: ignore[return-value]
