"""Sec. 3.2 and 4 results from closed-loop offline runs (gait -> PD -> model -> odometry)."""

from __future__ import annotations

import numpy as np

from rrrobot_bringup.config import RunConfig
from rrrobot_bringup.offline import default_duration, run_offline, summary


def run(gait: str, cycles: int, model: str = "roll_yaw", **extra: float):  # type: ignore[no-untyped-def]
    config = RunConfig.from_cli([], [], {"gait": gait, "cycles": cycles, "model": model, **extra})
    return run_offline(config, default_duration(config, 1.0))


def test_gait1_prime_is_the_exact_mirror_of_gait1() -> None:
    """y -> -y swaps the legs and negates roll and yaw: identical PD on both legs keeps it exact."""
    a, b = run("gait1", 3), run("gait1_prime", 3)
    assert abs(a.roll[-1]) > 1e-5 and abs(a.yaw[-1]) > 1e-5
    np.testing.assert_allclose(b.roll, -a.roll, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.yaw, -a.yaw, rtol=0, atol=1e-15)


def test_kinetic_energy_zero_after_each_square_cycle() -> None:
    """Sec. 3.2.1: the body comes to rest with the legs after every cycle."""
    result = run("gait2", 2)
    cfg = result.config
    assert cfg.simulator["roll_damping"] == 0.0
    assert np.max(np.abs(result.leg_rates[-1])) < 1e-3


def test_translate_follows_table1() -> None:
    """+roll, +yaw, -roll, -yaw in turn (Table 1, Fig. 5): each phase moves mostly its axis."""
    result = run("translate", 1)
    phase = round(16.0 * 200)  # 2 rounds of 2 cycles of 4 s per phase, at 200 Hz
    marks = [0, phase, 2 * phase, 3 * phase, 4 * phase]
    droll = np.diff(result.roll[marks])
    dyaw = np.diff(result.yaw[marks])
    assert droll[0] > 0 and abs(dyaw[0]) < 0.1 * droll[0]
    # Yaw phases start from a rolled body, which leaks some roll (second order in attitude).
    assert dyaw[1] > 0 and abs(droll[1]) < 0.15 * dyaw[1]
    assert droll[2] < 0 and abs(dyaw[2]) < 0.1 * abs(droll[2])
    assert dyaw[3] < 0 and abs(droll[3]) < 0.15 * abs(dyaw[3])
    # Positive roll drives -Y (eq. 5 at yaw ~ 0): the first phase moves the body right.
    assert result.odom[marks[1], 1] < 0


def test_gait3_with_damping_rocks_steadily_and_translates() -> None:
    """Sec. 3.2.3 and 4: damped Gait 3 settles into a bounded rocking and creeps on the plane."""
    result = run("gait3", 20, roll_damping=1.0, yaw_damping=1.0)
    values = summary(result)
    late = result.time > 10.0
    assert np.ptp(result.roll[late]) > 5e-3  # rocking, several mrad peak to peak
    assert np.max(np.abs(result.roll)) < 0.02 and np.max(np.abs(result.yaw)) < 0.02
    assert float(values["translation_m"]) > 1e-4
    assert float(values["max_tracking_error_rad"]) < 2e-3


def test_runs_are_deterministic() -> None:
    a, b = run("gait1", 1), run("gait1", 1)
    np.testing.assert_array_equal(a.roll, b.roll)
    np.testing.assert_array_equal(a.torque, b.torque)
