"""Keep numba's on-disk cache true to the sources it was compiled from.

numba (``njit(cache=True)``) checks only the file of the function it loads: a kernel that
calls functions of another module keeps that module's old code, compiled in, after the module
changed (a regenerated model, a new drive law, a ``git pull``). :func:`drop_stale` is called
by each module with compiled functions before it defines them, naming every source file they
are compiled from; when any of them differs from what the cache was made from, the caches of
those modules are removed, and numba compiles them afresh on first use.

Those modules take numba's ``njit`` from here: importing this module loads numba without
the optional imports a cached kernel's start need not pay for (:func:`_load_numba`).
"""

from __future__ import annotations

import hashlib
import importlib.abc
import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from importlib.machinery import ModuleSpec
from pathlib import Path
from types import ModuleType
from typing import cast

STAMP_SUFFIX = ".numba-sources"


class _Refuse(importlib.abc.MetaPathFinder):
    """Fails the imports of ``names`` made by the thread that installed it; other threads (a
    launcher loading the kernels in the background, say) import them as usual."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.thread = threading.get_ident()

    def find_spec(self, fullname: str, path: Sequence[str] | None,
                  target: ModuleType | None = None) -> ModuleSpec | None:
        if fullname in self.names and threading.get_ident() == self.thread:
            raise ModuleNotFoundError(f"{fullname} is left out while numba loads", name=fullname)
        return None


@contextmanager
def _unimportable(*names: str) -> Iterator[None]:
    """Within: in this thread, ``import name`` raises ImportError for each of ``names`` not
    imported already."""
    refuse = _Refuse(names)
    sys.meta_path.insert(0, refuse)
    try:
        yield
    finally:
        sys.meta_path.remove(refuse)


def _load_numba() -> ModuleType:
    """Import numba and its CPU target's array-math lowering without three optional imports
    that cost a third of a cached kernel's start and that no kernel here uses.

    - ``coverage`` (0.05 s), which numba imports to report compiled lines to a coverage run
      in progress; a run in progress has imported it already, and then it is used.
    - ``scipy`` (0.02 s), which numba imports to check that it is 1.0 or newer;
      requirements.txt pins a newer one.
    - SciPy's BLAS: ``numba.np.arraymath``, imported with the target's registries at the
      first compile or cache load, imports scipy.linalg there and then to learn whether
      np.cov and np.corrcoef may call BLAS: 0.25 s (SciPy's array-API layer imports
      numpy.f2py). With that one import failing numba computes those two with its own
      loop; every other linear-algebra function still imports SciPy when it is compiled,
      and nothing changes when scipy.linalg is imported already.
    """
    with _unimportable("coverage", "scipy", "scipy.linalg", "scipy.linalg.cython_blas"):
        import numba
        from numba.np import arraymath  # noqa: F401
    return cast(ModuleType, numba)  # numba has no type information


njit = _load_numba().njit
"""numba's ``njit``: the modules with compiled functions import it from here, so that numba
is loaded as :func:`_load_numba` says."""


def _cache_directory(source: Path) -> Path | None:
    """Where numba keeps the caches of ``source``'s functions: found by numba's own locators,
    in numba's order (NUMBA_CACHE_DIR, a writable ``__pycache__`` beside the source, the
    user-wide cache directory), so the stamp lives beside the very files it vouches for and a
    directory numba cannot write is never touched; None if numba has nowhere to cache."""
    from numba.core import caching

    for locator_class in (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                          caching.UserWideCacheLocator):
        locator = locator_class.from_function(_cache_directory, str(source))
        if locator is not None:
            return Path(locator.get_cache_path())
    return None


def drop_stale(module_file: str, sources: Sequence[str | Path]) -> None:
    """Remove the numba caches of ``module_file`` unless they were made from these very
    sources (``module_file`` and ``sources``: their contents' digest, kept beside the cache).
    Never fails: without a writable cache directory numba compiles in memory."""
    module = Path(module_file).resolve()
    digest = hashlib.sha256()
    for path in [module, *(Path(s) for s in sources)]:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    directory = _cache_directory(module)
    if directory is None:
        return
    stamp = directory / f"{module.stem}{STAMP_SUFFIX}"
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    try:
        for cached in directory.glob(f"{module.stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return
