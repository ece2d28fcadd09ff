"""Which of the service's dependencies answer: ``/readyz`` and ``printprep check`` ask the same."""

from __future__ import annotations

from collections.abc import Callable


def probe_dependencies(probes: dict[str, Callable[[], object]]) -> dict[str, str]:
    """Run each probe: ``"ok"``, or the exception's type and message (any failure means not ready)."""
    checks: dict[str, str] = {}
    for name, probe in probes.items():
        try:
            probe()
            checks[name] = "ok"
        except Exception as exc:
            checks[name] = f"{type(exc).__name__}: {exc}"
    return checks
