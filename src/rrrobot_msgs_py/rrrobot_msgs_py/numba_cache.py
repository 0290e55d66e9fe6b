"""Keep numba's on-disk cache true to the sources it was compiled from.

numba (``njit(cache=True)``) checks only the file of the function it loads: a kernel that
calls functions of another module keeps that module's old code, compiled in, after the module
changed (a regenerated model, a new drive law, a ``git pull``). :func:`drop_stale` is called
by each module with compiled functions before it defines them, naming every source file they
are compiled from; when any of them differs from what the cache was made from, the caches of
those modules are removed, and numba compiles them afresh on first use.

Importing this module (each of those modules does, before its first compile or cache load)
also has numba import its array-math lowering without probing SciPy's BLAS
(:func:`skip_blas_probe`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from collections.abc import Sequence
from pathlib import Path

STAMP_SUFFIX = ".numba-sources"
BLAS_PROBE = "scipy.linalg.cython_blas"


def skip_blas_probe() -> None:
    """Import ``numba.np.arraymath`` with SciPy's BLAS out of reach.

    numba's CPU target imports that module with its lowering registries at the first compile
    or cache load, and the module imports scipy.linalg there and then to learn whether
    np.cov and np.corrcoef may call BLAS: about 0.3 s (SciPy's array-API layer imports
    numpy.f2py), a third of a cached kernel's first call, for a BLAS none of this project's
    kernels calls. With that one import failing, numba computes those two functions with its
    own loop; every other linear-algebra function still imports SciPy when it is compiled.
    Nothing changes once numba's target or scipy.linalg is loaded.
    """
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    sys.modules[BLAS_PROBE] = None  # type: ignore[assignment]  # None: the import raises ImportError
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules[BLAS_PROBE]


def _cache_files(source: Path) -> list[Path]:
    """numba's index and data files of ``source``'s functions, where numba puts them."""
    pattern = f"{source.stem}.*.nb[ic]"
    found = list((source.parent / "__pycache__").glob(pattern))
    custom = os.environ.get("NUMBA_CACHE_DIR")
    if custom and Path(custom).is_dir():
        found += [p for p in Path(custom).rglob(pattern) if source.parent.name in p.parts]
    return found


def drop_stale(module_file: str, sources: Sequence[str | Path]) -> None:
    """Remove the numba caches of ``module_file`` and ``sources`` unless the cache of
    ``module_file`` was made from these very sources (their contents' digest, kept beside
    the cache). Never fails: without a writable cache directory numba compiles in memory."""
    module = Path(module_file)
    files = [module, *(Path(s) for s in sources)]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    stamp = module.parent / "__pycache__" / f"{module.stem}{STAMP_SUFFIX}"
    try:
        if stamp.read_text() == digest.hexdigest():
            return
    except OSError:
        pass
    try:
        for cached in _cache_files(module):
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:
        return


skip_blas_probe()
