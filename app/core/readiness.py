"""Which of the service's dependencies answer: ``/readyz`` and ``printprep check`` ask the same."""

from __future__ import annotations

import logging
from collections.abc import Callable

log = logging.getLogger(__name__)


def probe_dependencies(probes: dict[str, Callable[[], object]]) -> dict[str, str]:
    """Run each probe: ``"ok"`` or ``"unavailable"`` (any failure means not ready). How it failed
    (exception text, paths, addresses) goes to the log only, never into a response."""
    checks: dict[str, str] = {}
    for name, probe in probes.items():
        try:
            probe()
            checks[name] = "ok"
        except Exception as exc:
            log.warning("readiness: %s unavailable: %s: %s", name, type(exc).__name__, exc)
            checks[name] = "unavailable"
    return checks
