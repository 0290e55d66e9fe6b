"""The committed rolling code is what tools/generate_rolling.py produces from the derivation now."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def test_generated_rolling_code_matches_generator() -> None:
    pytest.importorskip("sympy")
    spec = importlib.util.spec_from_file_location("generate_rolling", ROOT / "tools/generate_rolling.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["generate_rolling"] = module
    spec.loader.exec_module(module)
    code = module.generate()
    for key, path in module.OUTPUTS.items():
        assert path.read_text() == code[key], f"{path.name} is stale: run tools/generate_rolling.py --write"
