"""Keep numba's on-disk cache true to the sources it was compiled from.

numba (``njit(cache=True)``) checks only the file of the function it loads: a kernel that
calls functions of another module keeps that module's old code, compiled in, after the module
changed (a regenerated model, a new drive law, a ``git pull``). :func:`drop_stale` is called
by each module with compiled functions before it defines them, naming every source file they
are compiled from; when any of them differs from what the cache was made from, the caches of
those modules are removed, and numba compiles them afresh on first use.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

STAMP_SUFFIX = ".numba-sources"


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
