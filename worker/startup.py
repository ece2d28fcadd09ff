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
  ``keep_scipy_docstrings`` gives those decorators a stand-in that leaves each docstring as written,
  installed when scipy's parser is first imported (not at start: a clean mesh imports no scipy).
* pydantic (2.x) imports its plugin loader when it builds the first model, and that loader imports
  ``importlib.metadata`` (with ``email``, ``zipfile``, ``csv``: ≈ 0.02–0.03 s of CPU) only to scan the
  installed packages, which ``PYDANTIC_DISABLE_PLUGINS`` (set by the CLI) turns off anyway.
  ``skip_pydantic_plugin_scan`` registers the loader as a module whose ``get_plugins`` gives no plugins,
  what pydantic's own returns under that setting.
* The interpreter's teardown (every module's namespace cleared, scipy's and lib3mf's among them):
  ≈ 0.1–0.2 s of CPU once the result is on disk. ``exit_at_once`` ends the process without it.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import logging
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # importlib.abc imports importlib.resources (≈ 10 ms): the finder and loader below are duck-typed
    import importlib.abc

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
    to read and append to, ``str``), without the parse: every section starts empty, and ``str`` gives back
    the function's docstring as written (after the signature line the decorators strip)."""

    def __init__(self, func: object, role: str = "func", doc: str | None = None, config: object = None) -> None:
        self._text = doc if doc is not None else (getattr(func, "__doc__", None) or "")
        self._sections: dict[str, object] = {}

    def __getitem__(self, key: str) -> object:
        return self._sections.setdefault(key, [])

    def __setitem__(self, key: str, value: object) -> None:
        self._sections[key] = value

    def __str__(self) -> str:
        return "\n" + self._text


DOCSTRING_PARSER = "scipy._lib._docscrape"


def keep_scipy_docstrings() -> bool:
    """scipy's docstrings kept as written, not parsed and rewritten (their text only; no function changes),
    from scipy's first import on: the stand-in replaces the parser as soon as its module has run, before
    any scipy module takes it (a repair that never imports scipy, as of a clean mesh, pays nothing).
    False when done already or scipy is imported already."""
    if "scipy._lib._util" in sys.modules or any(isinstance(f, _AfterImport) for f in sys.meta_path):
        return False
    parser = sys.modules.get(DOCSTRING_PARSER)
    if parser is not None:
        return _use_stand_in(parser)
    sys.meta_path.insert(0, _AfterImport(DOCSTRING_PARSER, _use_stand_in))
    return True


def _use_stand_in(docscrape: ModuleType) -> bool:
    """The stand-in for the parser's ``FunctionDoc``; False when it has none or has the stand-in already."""
    if getattr(docscrape, "FunctionDoc", _DocstringAsWritten) is _DocstringAsWritten:
        return False
    docscrape.FunctionDoc = _DocstringAsWritten  # type: ignore[attr-defined]
    return True


class _AfterImport:
    """Finds nothing itself: runs ``then(module)`` once the module ``name`` has run, before the import that
    asked for it returns, then leaves ``sys.meta_path``."""

    def __init__(self, name: str, then: Callable[[ModuleType], object]) -> None:
        self.name, self.then = name, then

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        if fullname != self.name:
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _ThenLoader(spec.loader, self.then)  # type: ignore[assignment]  # a Loader by its methods
        return spec


class _ThenLoader:
    """``loader``, with ``then(module)`` after it ran the module; anything else asked of it, ``loader``'s."""

    def __init__(self, loader: importlib.abc.Loader, then: Callable[[ModuleType], object]) -> None:
        self._loader, self._then = loader, then

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        self._then(module)

    def __getattr__(self, name: str) -> object:
        return getattr(self._loader, name)


PLUGIN_LOADER = "pydantic.plugin._loader"
_PLUGINS_OFF = ("__all__", "1", "true")  # the values of PYDANTIC_DISABLE_PLUGINS that turn every plugin off


def skip_pydantic_plugin_scan() -> bool:
    """pydantic's plugin loader as a module whose ``get_plugins`` returns no plugins, when
    ``PYDANTIC_DISABLE_PLUGINS`` turns them all off (then pydantic's own returns that too, after importing
    ``importlib.metadata``); True when registered. False when plugins are on, or the loader ran already."""
    if os.environ.get("PYDANTIC_DISABLE_PLUGINS") not in _PLUGINS_OFF or PLUGIN_LOADER in sys.modules:
        return False
    loader = ModuleType(PLUGIN_LOADER, "pydantic's plugin loader with every plugin turned off (worker.startup)")
    loader.get_plugins = _no_plugins  # type: ignore[attr-defined]
    sys.modules[PLUGIN_LOADER] = loader
    return True


def _no_plugins() -> Iterable[object]:
    return ()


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
