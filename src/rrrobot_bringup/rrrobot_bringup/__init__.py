"""The rrrobot command line: launch, simulate, record, play, info, teleop, figures, view,
analyze, evaluate, gaits, optimize, sweep."""

from __future__ import annotations

import platform


def version_info() -> dict[str, str]:
    """Software versions stored with every run."""
    from importlib import metadata  # 40 ms at start-up for every command otherwise

    info = {"python": platform.python_version()}
    for dist in ("rrrobot_bringup", "rrrobot_sim", "rrrobot_gaits", "rrrobot_estimator",
                 "rrrobot_msgs_py", "ros-jazzy-rclpy", "numpy", "scipy", "mcap"):
        try:
            info[f"version.{dist}"] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            info[f"version.{dist}"] = "not installed"
    return info
