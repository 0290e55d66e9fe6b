"""The repository stands alone: generated docs are current, and nothing a user reads points
outside the repository."""

from __future__ import annotations

import importlib.util
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
READ_BY_USERS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
                 *sorted((ROOT / "bags").glob("*.md"))]
LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _tool(name: str):  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_parameter_reference_is_current() -> None:
    docs = _tool("generate_docs")
    assert docs.OUTPUT.read_text() == docs.generate(), (
        "docs/parameters.md is stale: run tools/generate_docs.py --write")


@pytest.mark.parametrize("path", READ_BY_USERS, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_stay_inside_the_repository(path: Path) -> None:
    text = path.read_text()
    assert "../shared" not in text
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://", target):
            continue
        resolved = (path.parent / target).resolve()
        assert resolved.is_relative_to(ROOT), f"{path.name} links outside the repository: {target}"
        assert resolved.exists(), f"{path.name} links to a missing file: {target}"


def test_source_comments_name_files_that_exist() -> None:
    """A pointer to a design document or test in the code names a file of this repository."""
    mentioned = re.compile(r"\b((?:docs|tests|tools|benchmarks|src)/[\w./-]+\.(?:md|py|sh))\b")
    missing = []
    for source in [*ROOT.glob("src/*/*/*.py"), *ROOT.glob("tools/*.py"), *ROOT.glob("tests/*.py")]:
        text = source.read_text()
        assert "DESIGN" + ".md" not in text, f"{source.relative_to(ROOT)} points at a document users lack"
        missing += [f"{source.relative_to(ROOT)}: {m}" for m in mentioned.findall(text)
                    if not (ROOT / m).exists()]
    assert not missing
