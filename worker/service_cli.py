"""``printprep serve | api | worker``: the service commands (owned by the service work)."""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Register the service subcommands on the ``printprep`` parser."""
