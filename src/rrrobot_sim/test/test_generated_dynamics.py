"""The committed generated dynamics are what tools/generate_dynamics.py produces now."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def test_generated_code_matches_generator() -> None:
    pytest.importorskip("sympy")
    spec = importlib.util.spec_from_file_location("generate_dynamics", ROOT / "tools/generate_dynamics.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["generate_dynamics"] = module
    spec.loader.exec_module(module)
    code = module.generate()
    for key, path in module.OUTPUTS.items():
        assert path.read_text() == code[key], f"{path.name} is stale: run tools/generate_dynamics.py --write"
