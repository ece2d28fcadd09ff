"""Start and end of a process that runs one repair from the command line (``printprep repair``).

Two costs of such a process are not the repair's (bench/README.md, "the support 3MF end to end"):

* scipy (1.17) clones numpy's namespace with ``from numpy import *``, which imports
  ``numpy.f2py`` (a Fortran wrapper generator) and ``numpy.testing`` (with ``unittest``): ≈ 0.1 s of
  CPU for modules a repair never uses. ``defer_unused_modules`` registers them as lazy modules
  (``importlib.util.LazyLoader``): the names exist, and a module runs on its first attribute
  access, as an import would have run it.
* The interpreter's teardown (every module's namespace cleared, scipy's and lib3mf's among them):
  ≈ 0.1–0.2 s of CPU once the result is on disk. ``exit_at_once`` ends the process without it.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import sys

UNUSED_MODULES = ("numpy.f2py", "numpy.testing")


def defer_unused_modules(names: tuple[str, ...] = UNUSED_MODULES) -> list[str]:
    """Register each module not imported yet as a lazy module; the names registered.

    Its parent package is imported (numpy) and gets the module as an attribute, as an import
    would set it. A name that cannot be found is left alone."""
    done = []
    for name in names:
        if name in sys.modules:
            continue
        parent, _, child = name.rpartition(".")
        package = importlib.import_module(parent)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        setattr(package, child, module)
        done.append(name)
    return done


def exit_at_once(code: int) -> None:
    """Flush what Python buffers (stdout, stderr, logging handlers) and end the process with ``code``,
    skipping the interpreter's teardown. Only for a process whose work is done and written.

    Returns instead (the normal exit follows) under a profiler or tracer (pyinstrument, cProfile,
    coverage, a debugger): they write what they gathered at the interpreter's exit."""
    if sys.getprofile() is not None or sys.gettrace() is not None:
        return
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed or gone: nothing left to flush
            pass
    os._exit(code)
