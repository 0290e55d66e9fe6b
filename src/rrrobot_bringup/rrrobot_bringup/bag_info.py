"""``rrrobot info``: what ``ros2 bag info`` shows, plus the run's parameters."""

from __future__ import annotations

from datetime import UTC, datetime

from rrrobot_bags import BagInfo

SUMMARY_PARAMETERS = ("simulator.model", "gait_controller.gait", "gait_controller.cycles",
                      "gait_controller.kp", "gait_controller.kd", "simulator.publish_rate",
                      "simulator.physics_rate", "simulator.roll_damping", "simulator.yaw_damping")


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024  # type: ignore[assignment]
    return f"{n} B"


def _stamp(ns: int) -> str:
    when = datetime.fromtimestamp(ns / 1e9, tz=UTC).strftime("%Y-%m-%d %H:%M:%S.%f")
    return f"{when} UTC ({ns / 1e9:.9f})"


def format_info(info: BagInfo, *, verbose: bool = False) -> str:
    files = [str(info.path)] if info.files == [info.path] else [str(f) for f in info.files]
    lines = [
        f"Files:             {files[0]}",
        *(f"                   {f}" for f in files[1:]),
        f"Bag size:          {_size(info.size_bytes)}",
        "Storage id:        mcap",
        f"Duration:          {info.duration_ns / 1e9:.9f}s",
        f"Start:             {_stamp(info.start_ns)}",
        f"End:               {_stamp(info.end_ns)}",
        f"Messages:          {info.message_count}",
        f"Chunk compression: {', '.join(sorted(info.compression)) or 'none'}",
    ]
    if info.truncated:
        damage = (f"; {_size(info.recovered_bytes)} of {_size(info.damaged_bytes)} of the damaged "
                  "file(s) read") if info.damaged_bytes else ""
        lines.append(f"Recovered:         bag is truncated ({info.problem}); "
                     f"{info.message_count} messages in complete chunks recovered{damage}")
    lines.append("Topic information:")
    width = max((len(t) for t in info.topics), default=0)
    for topic in sorted(info.topics):
        t = info.topics[topic]
        lines.append(f"  Topic: {topic:<{width}} | Type: {t.type_name} | Count: {t.count} | "
                     "Serialization Format: cdr")
    params = info.run_parameters
    if params:
        lines.append("Run parameters:")
        keys = sorted(params) if verbose else [k for k in SUMMARY_PARAMETERS if k in params]
        for key in keys:
            lines.append(f"  {key} = {params[key]}")
        if not verbose:
            lines.append(f"  ({len(params)} entries; --verbose lists all)")
    return "\n".join(lines)
