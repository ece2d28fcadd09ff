"""The CLI's repair process starts as the service's repair processes do (worker/child.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.meshes import cube_missing_face_stl
from worker import cli
from worker.repair.io.stl import read_stl

REPO = Path(__file__).resolve().parents[2]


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
        cli.build_parser(one_shot_only=True).parse_args(["worker"])


def _tree() -> str:
    """The source tree these tests import ``worker`` from (so the child runs the same code)."""
    import worker

    return os.path.dirname(os.path.dirname(os.path.abspath(worker.__file__)))


def _run_python(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env, cwd=REPO,
                          timeout=120)


def test_defer_unused_modules_keeps_them_importable_but_not_run() -> None:
    code = (
        "import sys\n"
        "from worker.startup import defer_unused_modules\n"
        "print(defer_unused_modules())\n"
        "import scipy.spatial, scipy.sparse.csgraph\n"
        "print('numpy.f2py.crackfortran' in sys.modules, 'unittest' in sys.modules)\n"
        "import numpy.testing\n"
        "numpy.testing.assert_array_equal([1, 2], [1, 2])\n"
        "print('unittest' in sys.modules)\n"
    )
    run = _run_python(code)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[:3] == ["['numpy.f2py', 'numpy.testing']", "False False", "True"]


def test_repair_program_exits_with_its_status_and_output_written(tmp_path: Path) -> None:
    """As a program (argv from the process), the repair ends at once: its summary, report and mesh
    are all written, and the exit status is the repair's (2 for an unreadable input)."""
    src = tmp_path / "open.stl"
    src.write_bytes(cube_missing_face_stl())
    out, report = tmp_path / "out.stl", tmp_path / "r.json"
    code = "from worker.cli import main; main(); print('not reached')"
    run = _run_python(code, "repair", str(src), "-o", str(out), "--report", str(report))
    assert run.returncode == 0, run.stderr
    assert "not reached" not in run.stdout
    assert run.stderr.splitlines()[-1].startswith("repaired: ")
    assert json.loads(report.read_text())["verification"]["watertight"] is True
    assert read_stl(out.read_bytes()).faces.shape == (12, 3)
    (tmp_path / "bad.stl").write_bytes(b"solid x\nnot a facet\n")
    bad = _run_python(code, "repair", str(tmp_path / "bad.stl"), "-o", str(out))
    assert bad.returncode == 2 and "printprep: " in bad.stderr


def test_repair_program_under_a_profiler_exits_normally(tmp_path: Path) -> None:
    """A profiler writes its results at the interpreter's exit: with one watching, main() returns."""
    src = tmp_path / "open.stl"
    src.write_bytes(cube_missing_face_stl())
    code = ("import sys; from worker.cli import main; sys.setprofile(lambda *a: None); code = main(); "
            "sys.setprofile(None); print('returned', code)")
    run = _run_python(code, "repair", str(src), "-o", str(tmp_path / "out.stl"), "-q")
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "returned 0"


def test_one_shot_command_parses_without_the_service_modules() -> None:
    code = ("import sys; from worker.cli import build_parser; "
            "a = build_parser(one_shot_only=True).parse_args(['repair', 'in.stl', '-o', 'out.stl']); "
            "print(a.command, a.output, 'worker.service_cli' in sys.modules, 'worker.submit_cli' in sys.modules)")
    run = _run_python(code)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["repair", "out.stl", "False", "False"]
    assert {"serve", "worker", "submit"} <= set(cli.build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]


def test_keep_scipy_docstrings_leaves_them_as_written_and_scipy_working() -> None:
    # scipy's import-time decorators append notes to docstrings; kept as written, the functions are the same
    code = (
        "import inspect, numpy as np\n"
        "from worker.startup import keep_scipy_docstrings\n"
        "print(keep_scipy_docstrings(), keep_scipy_docstrings())\n"
        "import scipy.spatial, scipy.sparse.csgraph, scipy.optimize\n"
        "from scipy.optimize import rosen\n"
        "print('Array API Standard Support' in rosen.__doc__, rosen.__doc__ == inspect.getdoc(rosen.__wrapped__)\n"
        "      if hasattr(rosen, '__wrapped__') else rosen.__doc__.lstrip().startswith('The Rosenbrock'))\n"
        "fit = scipy.optimize.least_squares(lambda x: x - 3.0, np.zeros(1))\n"
        "print(round(float(fit.x[0]), 6), rosen(np.ones(3)))\n"
    )
    run = _run_python(code)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[:3] == ["True False", "False True", "3.0 0.0"]


def test_repair_of_a_closed_mesh_imports_no_scipy(tmp_path: Path) -> None:
    """The docstring stand-in waits for scipy's own first import: a closed mesh, whose repair needs no scipy,
    imports none (on main the start-up imported scipy's docstring parser, and scipy with it). The union
    stage (scipy.spatial) runs on meshes under its face limit: turned off here, as it is skipped at 1M."""
    from tests.meshes import uv_sphere
    from worker.repair.io.stl import write_stl

    src = tmp_path / "sphere.stl"
    write_stl(src, *uv_sphere())
    code = ("import sys; from worker import cli, startup; startup.exit_at_once = lambda code: None; "
            "code = cli.main(); print(code, sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))")
    run = _run_python(code, "repair", str(src), "-o", str(tmp_path / "out.stl"), "-q", "--no-remove-intersections")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["0", "[]"]
    assert len(read_stl((tmp_path / "out.stl").read_bytes()).faces) == len(uv_sphere()[1])


def test_repair_process_imports_no_package_metadata_for_pydantic_plugins(tmp_path) -> None:
    """With plugins turned off, pydantic's plugin loader is a stand-in without ``importlib.metadata``; the report
    models validate and serialise as before. With them on (the variable unset) pydantic's own loader runs."""
    code = (
        "import os, sys\n"
        "from worker.startup import skip_pydantic_plugin_scan\n"
        "first, again = skip_pydantic_plugin_scan(), skip_pydantic_plugin_scan()\n"
        "from worker.repair.report import CleanupReport\n"
        "r = CleanupReport.model_validate({'vertices_in': 3, 'vertices_welded': 0, 'unreferenced_vertices': 0,\n"
        "    'degenerate_repeated_index': 0, 'degenerate_zero_area': 0, 'duplicate_faces': 0, 'faces_out': 1,\n"
        "    'vertices_out': 3})\n"
        "print(first, again, 'importlib.metadata' in sys.modules, r.model_dump_json())\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYDANTIC_DISABLE_PLUGINS"}
    off = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120,
                         env={**env, "PYTHONPATH": str(REPO), "PYDANTIC_DISABLE_PLUGINS": "1"})
    on = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120,
                        env={**env, "PYTHONPATH": str(REPO)})
    assert off.returncode == 0 and on.returncode == 0, off.stderr + on.stderr
    first, again, metadata, dumped = off.stdout.split(" ", 3)
    assert (first, again, metadata) == ("True", "False", "False")
    assert json.loads(dumped)["vertices_in"] == 3
    assert on.stdout.split(" ", 3)[:3] == ["False", "False", "True"]
    assert on.stdout.split(" ", 3)[3] == dumped
