"""The CLI's repair process starts as the service's repair processes do (worker/child.py)."""

from __future__ import annotations

import os

import pytest

from worker import cli


def test_one_repair_process_sets_single_threaded_numerics(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "PYDANTIC_DISABLE_PLUGINS"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "4")  # the environment wins
    cli._one_repair_process()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1" and os.environ["OMP_NUM_THREADS"] == "1"
    assert os.environ["PYDANTIC_DISABLE_PLUGINS"] == "1"
    assert os.environ["MKL_NUM_THREADS"] == "4"


def test_repair_command_does_not_import_the_service(tmp_path) -> None:
    # a repair builds the parser without the service and submit commands: their modules are not imported
    import subprocess
    import sys

    import numpy as np

    from worker.repair.io.stl import write_stl

    tetra = np.array([[0.0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]])
    write_stl(tmp_path / "t.stl", tetra, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    code = ("import sys; from worker import cli; rc = cli.main(sys.argv[1:]); "
            "print(rc, sorted(m for m in ('worker.service_cli', 'worker.submit_cli') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, "repair", str(tmp_path / "t.stl"), "-o", str(tmp_path / "o.stl"),
                          "-q"], capture_output=True, text=True, check=True, env={**os.environ, "PYTHONPATH": _tree()})
    assert out.stdout.split("\n")[0] == "0 []"
    assert (tmp_path / "o.stl").stat().st_size == 84 + 4 * 50


def test_full_parser_keeps_the_service_commands() -> None:
    assert cli.build_parser().parse_args(["worker", "--workers", "2"]).workers == 2
    with pytest.raises(SystemExit):
        cli.build_parser(service=False).parse_args(["worker"])


def _tree() -> str:
    """The source tree these tests import ``worker`` from (so the child runs the same code)."""
    import worker

    return os.path.dirname(os.path.dirname(os.path.abspath(worker.__file__)))
