"""Names and constants of the rosbag2 layout: a bag is one MCAP file or a directory of pieces."""

from __future__ import annotations

from pathlib import Path

MCAP_MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
ROS_DISTRO = "jazzy"
BAG_METADATA_VERSION = 9
DIRECTORY_METADATA = "metadata.yaml"


def bag_directory(path: Path) -> Path:
    """The directory of a split bag named ``path`` (``runs/g2.mcap`` -> ``runs/g2``)."""
    return path.with_suffix("") if path.suffix == ".mcap" else path


def piece_name(directory: Path, index: int) -> str:
    """rosbag2's name of the ``index``-th piece: ``NAME_0.mcap``, ``NAME_1.mcap``, ..."""
    return f"{directory.name}_{index}.mcap"
