"""numba's cache is dropped when a source a compiled module depends on changes."""

from __future__ import annotations

from pathlib import Path

import pytest

from rrrobot_msgs_py.numba_cache import drop_stale


def test_a_changed_dependency_drops_the_dependents_cache(tmp_path: Path) -> None:
    module, dependency = tmp_path / "kernels.py", tmp_path / "model.py"
    module.write_text("# calls model\n")
    dependency.write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()

    def compiled() -> list[str]:  # what numba would have written for kernels.py
        for name in ("kernels.step-3.py311.nbi", "kernels.step-3.py311.1.nbc"):
            (cache / name).write_text("code")
        return sorted(p.name for p in cache.glob("kernels.*.nb?"))

    drop_stale(str(module), [dependency])  # first use: nothing to trust yet
    kept = compiled()
    drop_stale(str(module), [dependency])
    assert sorted(p.name for p in cache.glob("kernels.*.nb?")) == kept  # unchanged sources: kept
    dependency.write_text("x = 2\n")
    drop_stale(str(module), [dependency])
    assert not list(cache.glob("kernels.*.nb?"))  # changed: dropped
    compiled()
    drop_stale(str(module), [dependency])
    assert len(list(cache.glob("kernels.*.nb?"))) == 2


def test_the_stamp_lives_where_numba_caches(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With NUMBA_CACHE_DIR numba caches there, under a subdirectory of the source's full path:
    the stamp goes there too, and another checkout's caches of a same-named module stay."""
    from numba.core import config

    sources = tmp_path / "src"
    sources.mkdir()
    module = sources / "kernels.py"
    module.write_text("# kernels\n")
    custom = tmp_path / "numba-cache"
    monkeypatch.setattr(config, "CACHE_DIR", str(custom))
    drop_stale(str(module), [])
    stamps = list(custom.rglob("kernels.numba-sources"))
    assert len(stamps) == 1 and not (sources / "__pycache__").exists()
    ours = stamps[0].parent / "kernels.step-3.py311.nbi"
    ours.write_text("code")
    elsewhere = custom / "src_0123" / "kernels.step-3.py311.nbi"  # another checkout's
    elsewhere.parent.mkdir()
    elsewhere.write_text("code")
    drop_stale(str(module), [])
    assert ours.exists()  # same sources: kept
    module.write_text("# kernels, changed\n")
    drop_stale(str(module), [])
    assert not ours.exists() and elsewhere.exists()
