"""``rrrobot evaluate``: odometry against ground truth in a recorded run.

Every nav_msgs/Odometry topic of the bag but the truth is an estimate. An estimate's sample
is paired with the truth sample of the same header stamp (both come from the same lockstep
step); what evo's ``evo_ape`` computes with ``--pose_relation trans_part --project_to_plane
xy`` and no alignment on the same pairs is what this module reports (a test holds the two
together): the robot lives on the plane, and ``odom`` and ``world`` coincide at t = 0.

Figures (SI units): the absolute trajectory error (planar position error) as RMSE and
maximum, the final position error, the drift per metre of true path and per minute, and how
often the error lies inside the estimate's own 95 % ellipse.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rrrobot_bags import BagError, BagReader
from rrrobot_estimator.unicycle import UnicycleOdometry, roll_yaw_rates
from rrrobot_msgs_py import conversions, names
from rrrobot_msgs_py.messages import ImuMsg, OdometryMsg

Array = NDArray[np.float64]
CHI2_2DOF_95 = -2.0 * math.log(0.05)
"""95 % quantile of the chi-square distribution with 2 degrees of freedom (5.991)."""
EQ5_FROM_IMU = "eq. (5) from imu"


@dataclass(frozen=True)
class Track:
    """A planar trajectory: stamps (ns), positions (N, 2) in m, covariances (N, 2, 2) in m^2."""

    name: str
    stamp_ns: NDArray[np.int64]
    position: Array
    covariance: Array


@dataclass(frozen=True)
class Accuracy:
    """One estimate against the truth (SI units)."""

    name: str
    samples: int
    ate_rmse: float
    ate_max: float
    final_error: float
    path_length: float
    duration: float
    inside_95: float

    @property
    def drift_per_metre(self) -> float:
        """Final error per metre of true path, m/m."""
        return self.final_error / self.path_length if self.path_length > 0 else math.inf

    @property
    def drift_per_minute(self) -> float:
        """Final error per minute of run, m/min."""
        return self.final_error / self.duration * 60.0 if self.duration > 0 else math.inf


def read_tracks(path: str | Path, truth: str = names.GROUND_TRUTH) -> tuple[Track, list[Track]]:
    """The truth and every other odometry topic of a bag, plus eq. (5) recomputed from the
    bag's ``imu`` when no estimate in the bag is eq. (5) and the IMU gives its orientation.

    Raises
    ------
    BagError
        If the bag has no truth or no estimate.
    """
    reader = BagReader(path)
    topics = reader.info.topics
    truth_topic = names.resolve(truth)
    odometry = [t for t, i in topics.items() if i.type_name == OdometryMsg.TYPE]
    if truth_topic not in odometry:
        raise BagError(f"{path} has no {truth_topic} (nav_msgs/Odometry): record a run of a model "
                       "with ground truth (model rolling)")
    estimates = [t for t in odometry if t != truth_topic]
    if not estimates:
        raise BagError(f"{path} has no odometry besides {truth_topic}")
    tracks = {t: _odometry_track(reader, t) for t in odometry}
    result = [tracks[t] for t in sorted(estimates)]
    methods = _methods(reader)
    imu = names.resolve(names.IMU)
    if "unicycle" not in {methods.get(t) for t in estimates} and imu in topics:
        eq5 = _eq5_track(reader, imu, float(reader.info.run_parameters.get("odometry.radius", "0.2")))
        if eq5 is not None:
            result.append(eq5)
    return tracks[truth_topic], [_label(t, methods) for t in result]


def _methods(reader: BagReader) -> dict[str, str]:
    """Odometry topic -> estimator, from the run's parameters (``odometry.method``)."""
    params = reader.info.run_parameters
    methods = {names.resolve(topic): method for method, topic in names.SECOND_ODOM.items()}
    return {**methods, names.resolve(names.ODOM): params.get("odometry.method", "unicycle")}


def _label(track: Track, methods: dict[str, str]) -> Track:
    method = methods.get(track.name)
    if method is None:
        return track
    return Track(f"{track.name} ({method})", track.stamp_ns, track.position, track.covariance)


def _odometry_track(reader: BagReader, topic: str) -> Track:
    stamps, xy, cov = [], [], []
    for message in reader.messages([topic]):
        msg = OdometryMsg.decode(message.data)
        stamps.append(msg.stamp_ns)
        xy.append(msg.position[:2])
        c = msg.pose_covariance
        cov.append(((c[0], c[1]), (c[6], c[7])))
    return Track(topic, np.array(stamps, dtype=np.int64), np.array(xy, dtype=float).reshape(-1, 2),
                 np.array(cov, dtype=float).reshape(-1, 2, 2))


def _eq5_track(reader: BagReader, topic: str, radius: float) -> Track | None:
    """The paper's eq. (5) run on the bag's IMU (None if the IMU gives no orientation)."""
    odometry = UnicycleOdometry(radius=radius)
    stamps, xy, cov = [], [], []
    for message in reader.messages([topic]):
        msg = ImuMsg.decode(message.data)
        if msg.orientation_covariance[0] < 0.0:
            return None
        roll, yaw = conversions.roll_yaw_from_quaternion(msg.orientation)
        roll_rate, yaw_rate = roll_yaw_rates(roll, msg.angular_velocity)
        s = odometry.update(msg.stamp_ns / 1e9, roll, yaw, roll_rate, yaw_rate)
        stamps.append(msg.stamp_ns)
        xy.append((s.x, s.y))
        cov.append(np.eye(2) * s.position_variance)
    return Track(EQ5_FROM_IMU, np.array(stamps, dtype=np.int64), np.array(xy, dtype=float).reshape(-1, 2),
                 np.array(cov, dtype=float).reshape(-1, 2, 2))


def paired(truth: Track, estimate: Track) -> tuple[Array, Array, Array, Array]:
    """(time s, true xy, estimated xy, estimated covariance) at the stamps both have."""
    common, i, j = np.intersect1d(truth.stamp_ns, estimate.stamp_ns, return_indices=True)
    return common / 1e9, truth.position[i], estimate.position[j], estimate.covariance[j]


def evaluate(truth: Track, estimate: Track) -> Accuracy:
    """Accuracy of ``estimate`` at the stamps it shares with ``truth``.

    Raises
    ------
    BagError
        If the two share no stamp.
    """
    t, true_xy, est_xy, cov = paired(truth, estimate)
    if len(t) == 0:
        raise BagError(f"{estimate.name} and {truth.name} share no stamp")
    error = est_xy - true_xy
    distance = np.linalg.norm(error, axis=1)
    nees = np.einsum("ni,ni->n", error, np.linalg.solve(cov, error[:, :, None])[:, :, 0])
    return Accuracy(
        name=estimate.name, samples=len(t),
        ate_rmse=float(np.sqrt(np.mean(distance ** 2))), ate_max=float(distance.max()),
        final_error=float(distance[-1]),
        path_length=float(np.linalg.norm(np.diff(true_xy, axis=0), axis=1).sum()),
        duration=float(t[-1] - t[0]), inside_95=float(np.mean(nees <= CHI2_2DOF_95)),
    )


def format_table(results: Iterable[Accuracy]) -> str:
    header = (f"  {'estimate':<26} {'samples':>7} {'ATE RMSE':>11} {'ATE max':>11} {'final':>11} "
              f"{'per metre':>10} {'per minute':>12} {'in 95%':>7}")
    rows = [header]
    for a in results:
        rows.append(f"  {a.name:<26} {a.samples:>7d} {a.ate_rmse:>9.3e} m {a.ate_max:>9.3e} m "
                    f"{a.final_error:>9.3e} m {a.drift_per_metre * 100:>8.3g} % "
                    f"{a.drift_per_minute:>8.3e} m/min {a.inside_95 * 100:>5.1f}%")
    return "\n".join(rows)


def plot(truth: Track, estimates: list[Track], path: Path, ellipses: int = 12) -> Path:
    """True and estimated paths with each estimate's 95 % ellipses, and the errors over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rrrobot_bringup.plots import save_figure

    fig, (ax, ax_err) = plt.subplots(1, 2, figsize=(12, 5.5))
    ax.plot(truth.position[:, 0] * 1e3, truth.position[:, 1] * 1e3, "k-", lw=1.5, label="true")
    scale = math.sqrt(CHI2_2DOF_95)
    circle = np.stack([np.cos(np.linspace(0, 2 * math.pi, 60)), np.sin(np.linspace(0, 2 * math.pi, 60))])
    for track in estimates:
        t, true_xy, est_xy, cov = paired(truth, track)
        (line,) = ax.plot(est_xy[:, 0] * 1e3, est_xy[:, 1] * 1e3, lw=1.0, label=track.name)
        for k in np.linspace(0, len(t) - 1, ellipses).astype(int)[1:]:
            w, v = np.linalg.eigh(cov[k])
            outline = (v * np.sqrt(np.maximum(w, 0.0)) * scale) @ circle
            ax.plot((est_xy[k, 0] + outline[0]) * 1e3, (est_xy[k, 1] + outline[1]) * 1e3,
                    color=line.get_color(), lw=0.6)
        ax_err.semilogy(t, np.linalg.norm(est_xy - true_xy, axis=1) + 1e-15, color=line.get_color(),
                        label=track.name)
    ax.set(xlabel="x [mm]", ylabel="y [mm]", title="Paths in odom (95 % ellipses)", aspect="equal")
    ax.legend(fontsize=8)
    ax_err.set(xlabel="time [s]", ylabel="position error [m]", title="Absolute trajectory error")
    ax_err.legend(fontsize=8)
    return save_figure(fig, path)
