"""Start and end of a process that runs one repair from the command line (``printprep repair``).

Two costs of such a process are not the repair's (bench/README.md, "the support 3MF end to end"):

* scipy (1.17) clones numpy's namespace with ``from numpy import *``, which imports
  ``numpy.f2py`` (a Fortran wrapper generator) and ``numpy.testing`` (with ``unittest``): ≈ 0.1 s of
  CPU for modules a repair never uses. ``defer_unused_modules`` registers them as lazy modules
  (``importlib.util.LazyLoader``): the names exist, and a module runs on its first attribute
  access, as an import would have run it.
* scipy (1.17) rewrites ~280 docstrings as its modules are imported (``xp_capabilities`` and its
  other import-time decorators parse each docstring, numpydoc style, to append a note): ≈ 0.13 s of
  CPU of the ≈ 0.65 s that scipy.spatial, sparse.csgraph and optimize take to import.
  ``keep_scipy_docstrings`` gives those decorators a stand-in that leaves each docstring as written.
* The interpreter's teardown (every module's namespace cleared, scipy's and lib3mf's among them):
  ≈ 0.1–0.2 s of CPU once the result is on disk. ``exit_at_once`` ends the process without it.
"""

from __future__ import annotations

import copy
import importlib.util
import inspect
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


class _DocstringAsWritten:
    """The part of ``scipy._lib._docscrape.FunctionDoc`` that scipy's import-time decorators use (sections
    to read and append to, ``str``), without the parse: the sections start empty, and ``str`` gives back
    the function's docstring as written (after the signature line the decorators strip)."""

    def __init__(self, func: object, role: str = "func", doc: str | None = None, config: object = None) -> None:
        self._text = doc if doc is not None else (inspect.getdoc(func) or "")
        self._sections = copy.deepcopy(self.sections)

    sections: dict[str, object] = {}

    def __getitem__(self, key: str) -> object:
        return self._sections[key]

    def __setitem__(self, key: str, value: object) -> None:
        self._sections[key] = value

    def __str__(self) -> str:
        return "\n" + self._text


def keep_scipy_docstrings() -> bool:
    """Before scipy's modules are imported: their docstrings are kept as written, not parsed and
    rewritten (their text only; no function changes). False when done already, scipy is imported
    already or has no such parser."""
    if "scipy._lib._util" in sys.modules:
        return False
    try:
        from scipy._lib import _docscrape
    except ImportError:
        return False
    sections = getattr(getattr(_docscrape, "NumpyDocString", None), "sections", None)
    if not isinstance(sections, dict) or getattr(_docscrape, "FunctionDoc", _DocstringAsWritten) is _DocstringAsWritten:
        return False
    _DocstringAsWritten.sections = sections
    _docscrape.FunctionDoc = _DocstringAsWritten  # type: ignore[misc, assignment]
    return True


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
