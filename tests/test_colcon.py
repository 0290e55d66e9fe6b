"""The real-ROS path: colcon (from PyPI) builds the workspace; every executable lands in
install/<pkg>/lib/<pkg>/ and starts from the sourced install space."""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NODE_RUN_SECONDS = 4.0
EXECUTABLES = {
    "rrrobot_msgs_py": {},
    "rrrobot_bags": {},
    "rrrobot_sim": {"simulator": "[simulator]"},
    "rrrobot_gaits": {"gait_controller": "[gait_controller]", "teleop_keyboard": "needs a terminal"},
    "rrrobot_estimator": {"odometry": "[odometry]"},
    "rrrobot_bringup": {"rrrobot": "usage: rrrobot", "robot_markers": "[robot_markers]"},
}


@pytest.mark.slow
def test_colcon_build_and_run(tmp_path: Path, ros_env: dict[str, str]) -> None:
    colcon = Path(sys.executable).parent / "colcon"
    if not colcon.exists():
        pytest.skip("colcon is not installed in this environment")
    workspace = tmp_path / "ws"
    shutil.copytree(ROOT / "src", workspace / "src",
                    ignore=shutil.ignore_patterns("*.egg-info", "__pycache__", "test"))
    build = subprocess.run([str(colcon), "build", "--event-handlers", "console_direct-"], cwd=workspace,
                           env=ros_env, capture_output=True, text=True, timeout=300, check=False)
    assert build.returncode == 0, build.stdout + build.stderr
    install = workspace / "install"
    for package, executables in EXECUTABLES.items():
        assert (install / package / "share" / package / "package.xml").is_file()
        marker = install / package / "share" / "ament_index" / "resource_index" / "packages" / package
        assert marker.is_file()
        for name, expected in executables.items():
            exe = install / package / "lib" / package / name
            assert exe.is_file(), f"{exe} missing"
            is_node = name in ("simulator", "gait_controller", "odometry", "robot_markers")
            script = f"source install/setup.bash && exec {exe}" + (" --help" if name == "rrrobot" else "")
            process = subprocess.Popen(["bash", "-c", script], cwd=workspace, env=ros_env,
                                       stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                       stderr=subprocess.STDOUT, text=True)
            if is_node:
                time.sleep(NODE_RUN_SECONDS)  # long enough to come up and log its first line
                process.send_signal(signal.SIGINT)
            output, _ = process.communicate(timeout=30)
            assert expected in output, f"{package}/{name} did not start:\n{output}"
            assert "Traceback" not in output
            if is_node:
                assert process.returncode == 0, f"{name} did not exit cleanly on SIGINT:\n{output}"
    # The gait library is installed into the package's share directory and found there through
    # the ament index (the source tree is not on the installed package's path).
    library = install / "rrrobot_gaits" / "share" / "rrrobot_gaits" / "gaits"
    assert {p.name for p in library.glob("*.yaml")} >= {"roll_forward.yaml", "turn_left.yaml"}
    found = subprocess.run(
        ["bash", "-c", f"source install/setup.bash && cd / && {sys.executable} -c 'from "
         "rrrobot_gaits.library import installed_directory; print(installed_directory())'"],
        cwd=workspace, env=ros_env, capture_output=True, text=True, timeout=60, check=False)
    assert found.stdout.strip() == str(library), found.stdout + found.stderr
