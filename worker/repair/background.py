"""A call run in a thread beside the pipeline, for work that releases the GIL (scipy's cKDTree
queries, manifold3d's ``ExecutionContext.from_mesh``): on a second core it costs no wall time."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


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
