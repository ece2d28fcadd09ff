"""Which file a CSG job's ``GET /v1/jobs/{id}/result`` serves: one operation, in one format."""

from __future__ import annotations

from app.core.jobs import JobRecord
from app.core.views import csg_operations
from worker.repair.params import OutputFormat

from .errors import FormatNotRequested, InvalidOption


def csg_result(rec: JobRecord, op: str | None, fmt: OutputFormat | None) -> tuple[str, OutputFormat]:
    """(operation, format) of a CSG job's download: 422 without ``op`` after ``all``, or with an
    operation the job did not compute (the message names the choices); 409 for a format it was
    not asked for."""
    ops = csg_operations(rec)
    if op is None:
        if len(ops) > 1:
            raise InvalidOption(f"this job computed {', '.join(ops)}: choose one with ?op= ({' | '.join(ops)})")
        op = ops[0]
    elif op not in ops:
        raise InvalidOption(f"this job computed {', '.join(ops)}, not {op}: choose ?op= ({' | '.join(ops)})")
    chosen = fmt or rec.formats[0]
    if chosen not in rec.formats:
        raise FormatNotRequested(f"the job was asked for {', '.join(rec.formats)}, not {chosen}")
    return op, chosen
