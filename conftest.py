"""Test tiers for the whole repository (markers in pyproject.toml).

- ``core``: no DDS, no processes; seconds. Every test not marked ``ros`` is ``core``.
- ``ros``: node processes over DDS (each test on its own ROS_DOMAIN_ID, localhost discovery).
- ``slow``: long runs (either tier); ``-m "not slow"`` leaves them out.
"""

from __future__ import annotations

import pytest


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.get_closest_marker("ros") is None:
            item.add_marker(pytest.mark.core)
