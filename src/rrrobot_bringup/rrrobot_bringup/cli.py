"""rrrobot: the project command line for bring-up, offline runs, bags, teleop and figures.

Every command has ``--help``, exits with status 2 and a one-line reason on bad input, and
shows progress on long work.
"""

from __future__ import annotations

import argparse
import gc
import sys
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path

from rrrobot_msgs_py.names import GAIT_NAMES, MODEL_NAMES, ODOMETRY_METHODS

VIEW_HOST = "127.0.0.1"
VIEW_PORT = 8765
"""Where rrrobot view serves by default: the Foxglove app's default address, this machine only."""

PARAMETER_HELP = ("set a ROS parameter, e.g. -p kp:=3.0 or -p simulator.torque_limit:=0.5 "
                  "(repeatable; values are YAML)")


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--model", choices=MODEL_NAMES, help="dynamics model (parameter model)")
    parser.add_argument("--gait", metavar="NAME",
                        help=f"gait to run (parameter gait): {', '.join(GAIT_NAMES)} or a library "
                             "gait (rrrobot gaits list)")
    parser.add_argument("-p", dest="assignments", action="append", default=[], metavar="NAME:=VALUE",
                        help=PARAMETER_HELP)
    parser.add_argument("--params", dest="params_files", action="append", default=[], metavar="FILE",
                        help="ROS params file (node: {ros__parameters: ...}; /** for all nodes)")
    parser.add_argument("--goal", type=float, nargs=2, metavar=("X", "Y"),
                        help="drive to (X, Y) in odom (m) with the odometry in the loop, then hold "
                             "(parameter goal; the gait defaults to hold and the odometry to "
                             "method:=rolling, the steering picks the gaits)")
    parser.add_argument("--second-odometry", choices=ODOMETRY_METHODS, metavar="METHOD",
                        help="also run the odometry with this method (unicycle or rolling), on "
                             "odom_METHOD, so one bag holds both")


GOAL_TIME_LIMIT = 1800.0
"""Sim seconds a run to a ``--goal`` may take when no ``--duration`` is given (simulate)."""


def _config(args: argparse.Namespace, cycles: int | None = None):  # type: ignore[no-untyped-def]
    from rrrobot_bringup.config import RunConfig

    goal = getattr(args, "goal", None)
    # A run to a goal starts holding the legs: the steering picks every gait after that.
    gait = args.gait or ("hold" if goal else None)
    overrides = {"model": args.model, "gait": gait, "cycles": cycles, "goal": goal}
    # Steering needs the rolling estimator: eq. (5) never sees the rolling in pitch, so a goal
    # ahead would never come closer. -p method:=... still overrides it.
    base: dict[str, object] | None = {"odometry.method": "rolling"} if goal else None
    if getattr(args, "from_bag", None):
        from rrrobot_bags import BagReader

        base = RunConfig.metadata_parameters(BagReader(args.from_bag).info.run_parameters)
    config = RunConfig.from_cli(args.assignments, args.params_files, overrides, base=base,
                                namespace=getattr(args, "namespace", ""))
    from rrrobot_gaits import configure as gait_configure

    gait_configure.gait(config.gait)  # an unknown gait or a bad gait file: one line, exit 2
    return config


def _run_config(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    """The run's parameters; without --cycles, --duration or a cycles parameter, a gait runs
    its default number of cycles (the same for simulate and launch)."""
    from rrrobot_gaits.gaits import default_cycles

    config = _config(args, args.cycles)
    if args.cycles is None and config.gait["cycles"] == 0 and args.duration is None:
        config = _config(args, default_cycles(config.gait["gait"]))
    return config


def _second_odometry(args: argparse.Namespace, config) -> str | None:  # type: ignore[no-untyped-def]
    """The ``--second-odometry`` method, checked against the IMU like the first."""
    from rrrobot_msgs_py.parameters import check_odometry

    method: str | None = args.second_odometry
    if method is not None:
        if method == config.odometry["method"]:
            raise UsageError(f"--second-odometry {method} is the odometry's own method already")
        check_odometry(config.simulator, {**config.odometry, "method": method})
    return method


def cmd_simulate(args: argparse.Namespace) -> int:
    from rrrobot_bringup.offline import default_duration, format_summary, run_offline, summary
    from rrrobot_bringup.progress import ProgressBar

    if args.from_bag and args.duration is None:
        from rrrobot_bags import BagReader

        args.duration = BagReader(args.from_bag).info.end_ns / 1e9  # the same span as the bag
    config = _run_config(args)
    if args.duration is not None:
        if args.duration <= 0:
            raise UsageError(f"--duration must be > 0 s, got {args.duration}")
        duration = args.duration
    elif args.goal:
        duration = GOAL_TIME_LIMIT  # the run ends when the goal does
    else:
        duration = default_duration(config, args.settle)
    output = None if args.no_record else Path(args.output or _default_output(config))
    second = _second_odometry(args, config)
    bar = ProgressBar("simulate", enabled=not args.quiet)
    if output is not None:
        with _bag_writer(args, output, _run_metadata(config, "simulate")) as bag:
            result = run_offline(config, duration, bag=bag, progress=bar.update,
                                 second_odometry=second)
        output = bag.path
    else:
        result = run_offline(config, duration, progress=bar.update, second_odometry=second)
    bar.close()
    print(f"rrrobot simulate: {config.gait['gait']} on {config.simulator['model']}, "
          f"{float(result.time[-1]):.2f} s of sim time")
    print(format_summary(summary(result)))
    if result.friction_warnings:
        limit = config.simulator["friction_coefficient"]
        print(f"  warning                  rolling without slip needed a friction ratio up to "
              f"{result.peak_friction_ratio:.3f}, above friction_coefficient {limit:g} "
              f"({result.friction_warnings} episode(s)): a real floor would let the hull slip")
    if output is not None:
        print(f"  bag                      {output}")
    if args.plot:
        from rrrobot_bringup.plots import plot_run

        print(f"  plot                     {plot_run(result, Path(args.plot))}")
    if result.stopped:
        print(f"rrrobot simulate: stopped: {result.stopped}", file=sys.stderr)
        return 1
    return 0


def _default_output(config) -> str:  # type: ignore[no-untyped-def]
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    return f"runs/{config.simulator['model']}-{config.gait['gait']}-{stamp}.mcap"


def _run_metadata(config, command: str) -> dict[str, str]:  # type: ignore[no-untyped-def]
    from rrrobot_bringup import version_info

    return {"command": command, **version_info(), **config.flat()}


def _add_bag_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    parser.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                        help="split the bag into pieces of at most this many bytes, as ros2 bag "
                             "record does: a directory NAME/ with NAME_0.mcap, ... and "
                             "metadata.yaml (default 0: one file)")
    parser.add_argument("--max-bag-duration", type=float, default=0.0, metavar="SECONDS",
                        help="split the bag into pieces of at most this much sim time (default 0)")


def _bag_writer(args: argparse.Namespace, path: Path, run_metadata: dict[str, str]):  # type: ignore[no-untyped-def]
    from rrrobot_bags import BagWriter

    path.parent.mkdir(parents=True, exist_ok=True)
    return BagWriter(path, compression=args.compression, run_metadata=run_metadata,
                     max_bag_size=args.max_bag_size, max_bag_duration=args.max_bag_duration)


def cmd_launch(args: argparse.Namespace) -> int:
    from rrrobot_bringup.launch import launch
    from rrrobot_bringup.offline import default_duration, format_summary, summary
    from rrrobot_bringup.progress import ProgressBar

    config = _run_config(args)
    second = _second_odometry(args, config)
    if args.duration is not None and args.duration <= 0:
        raise UsageError(f"--duration must be > 0 s, got {args.duration}")
    if args.duration is None and config.gait["cycles"] > 0:
        args.duration = default_duration(config, args.settle)
    namespace = args.namespace.strip("/")
    namespace = f"/{namespace}" if namespace else ""
    bar = ProgressBar("launch", enabled=not args.quiet and args.duration is not None)
    mode = "realtime" if args.realtime else "lockstep"
    print(f"rrrobot launch: {config.gait['gait']} on {config.simulator['model']}, {mode}"
          + (f", {args.duration:g} s of sim time" if args.duration
             else ", until the goal ends (or Ctrl-C)" if args.goal else ", Ctrl-C to stop"), flush=True)
    log_dir = Path(args.log_dir) if args.log_dir else None
    if args.view is not None:
        if not 1 <= args.view <= 65535:
            raise UsageError(f"--view takes a port 1..65535, got {args.view}")
        print(f"  view                     ws://{VIEW_HOST}:{args.view} (layout {_layout_path()})",
              flush=True)
    if args.record:
        with _bag_writer(args, Path(args.record), _run_metadata(config, "launch")) as bag:
            outcome = launch(config, duration=args.duration, realtime=args.realtime,
                             namespace=namespace, progress=bar.update, log_dir=log_dir, bag=bag,
                             view_port=args.view, second_odometry=second, processes=args.processes)
        args.record = bag.path
    else:
        outcome = launch(config, duration=args.duration, realtime=args.realtime, namespace=namespace,
                         progress=bar.update, log_dir=log_dir, view_port=args.view,
                         second_odometry=second, processes=args.processes)
    bar.close()
    print(f"stopped: {outcome.reason}")
    if outcome.result is None:
        print("no state received from the simulator", file=sys.stderr)
        return 1
    values: dict[str, float | str] = dict(summary(outcome.result))
    for key in ("period_jitter_p99_ms", "period_jitter_max_ms", "watchdog_trips", "dropped_commands",
                "late_steps"):
        if key in outcome.loop:
            values[key] = float(outcome.loop[key])
    started = process_start_time()
    if outcome.first_state_time is not None and started is not None:
        values["bring_up_s"] = outcome.first_state_time - started
    print(format_summary(values))
    for name, message in outcome.warnings.items():
        print(f"  warning                  {name}: {message}")
    if args.record:
        print(f"  bag                      {args.record}")
    if args.plot:
        from rrrobot_bringup.plots import plot_run

        print(f"  plot                     {plot_run(outcome.result, Path(args.plot))}")
    failed = {n: c for n, c in outcome.exit_codes.items() if c not in (0, None)}
    if failed or outcome.reason not in ("finished", "interrupted"):
        print(f"nodes that failed: {failed or outcome.reason}", file=sys.stderr)
        return 1
    return 0


def process_start_time() -> float | None:
    """Wall time (``time.time()``) this process was started by its parent, to 10 ms (Linux;
    None elsewhere): the moment a user's command began, interpreter start-up included."""
    import os
    import time

    try:
        fields = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
        uptime = float(Path("/proc/uptime").read_text().split()[0])
    except (OSError, IndexError, ValueError):
        return None
    started_after_boot = int(fields[19]) / os.sysconf("SC_CLK_TCK")
    return time.time() - (uptime - started_after_boot)


def _layout_path() -> Path:
    from rrrobot_bringup.view import LAYOUT

    return LAYOUT


def cmd_record(args: argparse.Namespace) -> int:
    from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    from rclpy.validate_namespace import validate_namespace

    from rrrobot_bringup import version_info
    from rrrobot_bringup.recorder import record
    from rrrobot_msgs_py import names

    namespace = f"/{args.namespace.strip('/')}" if args.namespace.strip("/") else ""
    try:
        if namespace:
            validate_namespace(namespace)
        for topic in args.topics:
            validate_full_topic_name(names.resolve(topic, namespace))
    except (InvalidTopicNameException, InvalidNamespaceException) as exc:
        raise UsageError(str(exc).splitlines()[0]) from exc
    with _bag_writer(args, Path(args.output), {"command": "record", **version_info()}) as bag:
        counts = record(bag, args.topics, namespace=namespace, duration=args.duration)
    print(f"rrrobot record: {sum(counts.values())} messages written to {bag.path}")
    for topic, count in sorted(counts.items()):
        print(f"  {topic:<24} {count}")
    return 0


def cmd_play(args: argparse.Namespace) -> int:
    from rrrobot_bringup.player import play
    from rrrobot_bringup.progress import ProgressBar

    bar = ProgressBar("play", enabled=not args.quiet)
    sent = play(args.bag, rate=args.rate, loop=args.loop, topics=args.topics,
                start_offset=args.start_offset, allow_truncated=args.allow_truncated,
                wait_for_subscribers=args.wait, progress=bar.update)
    bar.close()
    print(f"rrrobot play: {sum(sent.values())} messages published")
    return 0


def cmd_teleop(args: argparse.Namespace) -> int:
    from rrrobot_gaits.teleop import main as teleop_main

    ros_args = ["--ros-args", "-r", f"__ns:=/{args.namespace.strip('/')}"] if args.namespace else None
    return teleop_main(ros_args)


def cmd_gaits(args: argparse.Namespace) -> int:
    from rrrobot_gaits import library

    if args.action == "list":
        lib = library.GaitLibrary.default(args.gait_path)
        print("built-in: " + ", ".join(GAIT_NAMES))
        print("library (" + ", ".join(str(d) for d in lib.directories) + "):")
        for gait_file in lib.files():
            p = gait_file.performance
            measured = "" if p is None else (
                f"  v = ({p.velocity[0] * 1e3:+.3f}, {p.velocity[1] * 1e3:+.3f}) mm/s, "
                f"yaw rate {p.yaw_rate * 1e3:+.2f} mrad/s")
            print(f"  {gait_file.name:<20} period {gait_file.gait.period:.3f} s{measured}"
                  f"  {gait_file.description}")
        return 0
    if args.action == "check":
        if not args.names:
            raise UsageError("gaits check needs one or more gait files")
        for path in args.names:
            gait_file = library.load_library_file(path)
            print(f"{path}: gait {gait_file.name}, period {gait_file.gait.period:g} s: valid")
        return 0
    names = args.names or [n for n in GAIT_NAMES if n not in ("hold", "manual")]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        gait_file = library.export_gait_file(name)
        path = out / f"{gait_file.name}{library.SUFFIX}"
        path.write_text(library.dump_gait_file(gait_file))
        print(f"{name} -> {path}")
    return 0


def _start_gait(name: str | None):  # type: ignore[no-untyped-def]
    """The Fourier gait a search starts from: a library gait's, or a built-in's export."""
    from rrrobot_gaits.library import GaitLibrary, export_gait_file
    from rrrobot_gaits.periodic import FourierGait

    if name is None:
        return None
    library = GaitLibrary.default()
    gait = library.get(name).gait if name in library else export_gait_file(name).gait
    if not isinstance(gait, FourierGait):
        raise UsageError(f"--start {name}: a search starts from a Fourier gait, {name} is keyframes")
    return gait


def cmd_optimize(args: argparse.Namespace) -> int:
    from rrrobot_bringup.gait_eval import Window, base_config
    from rrrobot_bringup.optimize import (
        MATCH_TOLERANCE,
        FourierSpace,
        Limits,
        Objective,
        Settings,
        optimize,
        report,
        verify,
    )
    from rrrobot_bringup.progress import ProgressBar
    from rrrobot_gaits.library import NAME_PATTERN, GaitFile

    if not NAME_PATTERN.fullmatch(args.name) or args.name in GAIT_NAMES:
        raise UsageError(f"--name {args.name!r}: lower case letters, digits and _, not a built-in's")
    config = base_config(args.assignments)
    if config.simulator["model"] != "rolling":
        raise UsageError("rrrobot optimize measures gaits on the rolling model (-p model:=rolling)")
    objective = Objective(kind=args.objective,
                          direction=None if args.any_direction else tuple(args.direction),
                          sense=args.sense, weights=tuple(args.weights),
                          cross_weight=args.cross_weight)
    sim = config.simulator
    limits = Limits(max_leg_speed=args.max_leg_speed or sim["max_leg_speed"],
                    clearance=args.clearance, friction_coefficient=sim["friction_coefficient"],
                    tracking_error=args.tracking_error, leg_length=sim["leg_length"])
    space = FourierSpace(harmonics=args.harmonics, period_range=tuple(args.period_range),
                         step=config.step_ns / 1e9)
    settings = Settings(name=args.name, objective=objective, space=space, limits=limits,
                        window=Window(settle=args.settle, measure=args.measure),
                        population=args.population, generations=args.generations,
                        sigma=args.sigma, seed=args.seed, start=_start_gait(args.start),
                        winding=not args.no_winding, robustness=args.robustness)
    bar = ProgressBar("optimize", unit="runs", enabled=not args.quiet)
    outcome = optimize(settings, config, workers=args.workers, ray_address=args.ray,
                       progress=bar.update)
    bar.close()
    best = outcome.best
    description = args.description or (
        f"rrrobot optimize --objective {objective.describe()}, {args.harmonics} harmonics, seed "
        f"{args.seed}, population {args.population} x {args.generations} generations")
    gait_file = GaitFile(args.name, best.gait, description)
    verified = verify(gait_file, best.metrics, config, objective.describe(), window=settings.window,
                      robustness=settings.robustness, workers=args.workers, ray_address=args.ray)
    paths = report(verified, args.out, outcome.history)
    m = verified.check
    print(f"rrrobot optimize: {args.name}: {outcome.evaluations} runs, score "
          f"{best.score * 1e3:.4f} mm/s ({'feasible' if best.feasible else 'INFEASIBLE'})")
    print(f"  velocity (base_link)     {m.velocity[0] * 1e3:+.4f} {m.velocity[1] * 1e3:+.4f} mm/s "
          f"(speed {m.speed * 1e3:.4f} mm/s)")
    print(f"  yaw rate                 {m.yaw_rate * 1e3:+.3f} mrad/s")
    print(f"  rollouts vs single run   {verified.mismatch:.2e} (same window), "
          f"{verified.settling:.2%} against the long window")
    for path in paths:
        print(f"  wrote                    {path}")
    if not best.feasible:
        print("rrrobot optimize: no candidate met every constraint", file=sys.stderr)
        return 1
    if verified.mismatch > MATCH_TOLERANCE:
        print(f"rrrobot optimize: the single-run simulator differs from the search by "
              f"{verified.mismatch:.2e}", file=sys.stderr)
        return 1
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from rrrobot_bringup.gait_eval import BODY_PARAMETERS, Window, base_config
    from rrrobot_bringup.progress import ProgressBar
    from rrrobot_bringup.sweep import plot_sweep, sweep, write_csv
    from rrrobot_gaits.library import GaitLibrary, export_gait_file

    library = GaitLibrary.default()
    names = args.gaits or ["gait3", *(f.name for f in library.with_performance())]
    # A built-in gait runs as its export (gait3 as gait3_exported: the same reference).
    files = [export_gait_file(n) if n in GAIT_NAMES else library.get(n) for n in names]
    bar = ProgressBar("sweep", unit="runs", enabled=not args.quiet)
    rows = sweep(files, base_config(args.assignments), parameters=args.parameters or BODY_PARAMETERS,
                 factors=args.factors, window=Window(settle=args.settle, measure=args.measure),
                 reoptimize=args.reoptimize, budget=(args.population, args.generations),
                 workers=args.workers, ray_address=args.ray, progress=bar.update)
    bar.close()
    out = Path(args.out)
    print(f"rrrobot sweep: {len(rows)} rows")
    for path in (write_csv(rows, out / "sweep.csv"), *plot_sweep(rows, out)):
        print(f"  wrote {path}")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    from rrrobot_bringup.figures import make_figures
    from rrrobot_bringup.progress import ProgressBar

    bar = ProgressBar("figures", unit="runs", enabled=not args.quiet)
    written = make_figures(Path(args.out), progress=bar.update)
    bar.close()
    for path in written:
        print(path)
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    from rrrobot_sim.analysis.report import analyze

    print(analyze(args.model, args.at, depth=args.depth))  # None: the report's default depth
    if args.figure:
        from rrrobot_bringup.analysis_figures import analysis_figures

        for path in analysis_figures(Path(args.figure), args.model):
            print(path)
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from rrrobot_bringup.evaluate import evaluate, format_table, plot, read_tracks

    truth, estimates = read_tracks(args.bag, args.truth)
    print(f"{args.bag}: odometry against {truth.name} (planar, no alignment)")
    print(format_table(evaluate(truth, e) for e in estimates))
    if args.plot:
        print(f"  plot {plot(truth, estimates, Path(args.plot))}")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from rrrobot_bags import BagReader
    from rrrobot_bringup.bag_info import format_info

    reader = BagReader(args.bag)
    print(format_info(reader.info, verbose=args.verbose))
    return 1 if reader.info.truncated and args.strict else 0


def cmd_view(args: argparse.Namespace) -> int:
    from rrrobot_bringup.view import serve_bag, serve_live

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port must be 0..65535, got {args.port}")
    namespace = f"/{args.namespace.strip('/')}" if args.namespace.strip("/") else ""
    if args.bag:
        serve_bag(args.bag, host=args.host, port=args.port, autoplay=args.play)
    else:
        serve_live(host=args.host, port=args.port, namespace=namespace)
    return 0


def _add_measurement_options(parser: argparse.ArgumentParser, out: str) -> None:
    """What rrrobot optimize and sweep share: the measuring window, the cores, the output
    directory, the parameters of the rolling model."""
    from rrrobot_bringup import search_defaults

    parser.add_argument("--settle", type=float, default=search_defaults.SETTLE,
                        help=f"seconds after the envelope before measuring ({search_defaults.SETTLE:g})")
    parser.add_argument("--measure", type=float, default=search_defaults.MEASURE,
                        help=f"seconds of whole cycles measured ({search_defaults.MEASURE:g})")
    parser.add_argument("--workers", type=int, help="processes (default: every core)")
    parser.add_argument("--ray", metavar="ADDRESS",
                        help="run the rollouts on the Ray cluster at ADDRESS ('local' starts one "
                             "here; needs the ray package)")
    parser.add_argument("--out", default=out, help=f"output directory ({out}/)")
    parser.add_argument("-p", dest="assignments", action="append", default=[], metavar="NAME:=VALUE",
                        help=PARAMETER_HELP)
    parser.add_argument("--quiet", "-q", action="store_true")

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rrrobot", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = sub.add_parser("simulate", help="run the closed loop offline (no DDS) and record it",
                         description="Offline closed loop: gait -> PD -> model -> odometry, "
                                     "one MCAP bag per run, then a summary.")
    _add_run_options(sim)
    sim.add_argument("--cycles", type=int, help="gait cycles, then hold the start pose "
                     "(default: 10, 80 for gait3, 1 for translate; hold and manual need --duration)")
    sim.add_argument("--settle", type=float, default=1.0, help="seconds held after the cycles (1)")
    sim.add_argument("--duration", type=float, help="sim seconds to run (overrides --cycles' end)")
    sim.add_argument("--output", "-o", help="MCAP file (default runs/MODEL-GAIT-TIME.mcap)")
    sim.add_argument("--no-record", action="store_true", help="do not write a bag")
    _add_bag_options(sim)
    sim.add_argument("--plot", metavar="PNG", help="also write a plot of the run")
    sim.add_argument("--from-bag", metavar="MCAP",
                     help="re-simulate the run recorded in a bag: its parameters and duration")
    sim.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    sim.set_defaults(func=cmd_simulate)

    lau = sub.add_parser("launch", help="start simulator, gait controller and odometry over ROS 2",
                         description="The whole stack on DDS, its nodes composed in this process "
                                     "(or with --processes, one process each); stops after "
                                     "--duration sim seconds or on Ctrl-C, then a summary.")
    _add_run_options(lau)
    lau.add_argument("--cycles", type=int, help="gait cycles, then hold the start pose (default: as "
                     "simulate; 0 = until Ctrl-C)")
    lau.add_argument("--duration", type=float,
                     help="sim seconds to run (default: the cycles plus --settle, else until Ctrl-C)")
    lau.add_argument("--settle", type=float, default=1.0, help="seconds held after the cycles (1)")
    lau.add_argument("--realtime", action="store_true",
                     help="pace by the wall clock with the command watchdog (default: lockstep)")
    lau.add_argument("--processes", action="store_true",
                     help="run each node as its own process (as ros2 run starts it) instead of "
                          "composing them in this one")
    lau.add_argument("--namespace", default="", help="namespace of every node and topic")
    lau.add_argument("--log-dir", help="keep the nodes' log in DIR/nodes.log (with --processes, "
                                       "each node's output in DIR/NODE.log)")
    lau.add_argument("--record", metavar="MCAP", help="record every topic of the stack to this bag")
    _add_bag_options(lau)
    lau.add_argument("--plot", metavar="PNG", help="also write a plot of the run")
    lau.add_argument("--view", type=int, nargs="?", const=VIEW_PORT, metavar="PORT",
                     help=f"also serve the stack to the Foxglove app on ws://{VIEW_HOST}:PORT "
                          f"({VIEW_PORT}); with --realtime to watch it at the pace of the wall clock")
    lau.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
    lau.set_defaults(func=cmd_launch)

    rec = sub.add_parser("record", help="record topics to a rosbag2-compatible MCAP file",
                         description="Records the given topics (default: every topic of the stack) "
                                     "until Ctrl-C or SIGTERM, which finalize the file.")
    rec.add_argument("topics", nargs="*", help="topics to record (default: the stack's)")
    rec.add_argument("--output", "-o", required=True, help="MCAP file to write")
    rec.add_argument("--namespace", default="", help="namespace of relative topic names")
    _add_bag_options(rec)
    rec.add_argument("--duration", type=float, help="stop after this much sim time, s")
    rec.set_defaults(func=cmd_record)

    ply = sub.add_parser("play", help="publish a bag's topics with their QoS and /clock",
                         description="Plays a bag onto its topics, paced by log time.")
    ply.add_argument("bag", help="MCAP file or split bag directory")
    ply.add_argument("--rate", type=float, default=1.0, help="speed factor (1.0)")
    ply.add_argument("--loop", action="store_true", help="start again at the end")
    ply.add_argument("--topics", nargs="+", help="only these topics")
    ply.add_argument("--start-offset", type=float, default=0.0, help="skip this many seconds")
    ply.add_argument("--allow-truncated", action="store_true",
                     help="play what a truncated bag's complete chunks hold")
    ply.add_argument("--wait", type=float, default=2.0, metavar="SECONDS",
                     help="wait up to SECONDS (2) for a subscriber on every played topic, so "
                          "nodes that are just discovering the player miss nothing; 0: start at once")
    ply.add_argument("--quiet", "-q", action="store_true")
    ply.set_defaults(func=cmd_play)

    tel = sub.add_parser("teleop", help="drive the robot from the keyboard (needs a terminal)",
                         description="Keys select gaits, nudge legs in manual mode, scale Gait 3; "
                                     "? lists them. Start it beside a running rrrobot launch.")
    tel.add_argument("--namespace", default="", help="namespace of the stack to drive")
    tel.set_defaults(func=cmd_teleop)

    gts = sub.add_parser("gaits", help="list the gait library, check gait files, export built-in gaits",
                         description="list: built-in and library gaits with their measured "
                                     "performance; check FILE...: validate gait files; export "
                                     "[NAME...]: write built-in gaits as gait files "
                                     "(docs/gait-files.md).")
    gts.add_argument("action", choices=("list", "check", "export"))
    gts.add_argument("names", nargs="*", metavar="NAME_OR_FILE",
                     help="export: built-in gaits (default: every cyclic one); check: files")
    gts.add_argument("--out", default="gaits", help="export: output directory (gaits/)")
    gts.add_argument("--gait-path", default="", metavar="DIRS",
                     help="list: user gait directories before the installed library (':'-separated)")
    gts.set_defaults(func=cmd_gaits)

    from rrrobot_bringup import search_defaults

    opt = sub.add_parser("optimize", help="find a gait by CMA-ES on the rolling model",
                         description="CMA-ES over Fourier gaits on the rolling model (damping 1 on "
                                     "roll, pitch, yaw; kp 20, kd 0.4 unless -p says otherwise), "
                                     "on every core; writes NAME.yaml (a gait file with its "
                                     "measured performance), NAME.png and NAME.md.")
    opt.add_argument("--name", required=True, help="the gait's name (and file name)")
    opt.add_argument("--objective", choices=("translate", "turn", "mix"), default="translate")
    opt.add_argument("--direction", type=float, nargs=2, default=[1.0, 0.0], metavar=("DX", "DY"),
                     help="translate: direction in base_link (1 0: forward, 0 1: left)")
    opt.add_argument("--any-direction", action="store_true", help="translate: fastest in any direction")
    opt.add_argument("--sense", type=float, default=1.0, help="turn: +1 counter-clockwise, -1 clockwise")
    opt.add_argument("--weights", type=float, nargs=3, default=[0.0, 0.0, 0.0],
                     metavar=("WX", "WY", "WYAW"), help="mix: score = WX vx + WY vy + WYAW yaw_rate")
    opt.add_argument("--cross-weight", type=float, default=1.0,
                     help="translate/turn: weight of the unwanted motion (default 1)")
    opt.add_argument("--harmonics", type=int, default=search_defaults.HARMONICS,
                     help="Fourier harmonics per leg (%(default)s)")
    opt.add_argument("--period-range", type=float, nargs=2, default=list(search_defaults.PERIOD_RANGE),
                     metavar=("LOW", "HIGH"), help="period search range, s ({:g} {:g})".format(
                         *search_defaults.PERIOD_RANGE))
    opt.add_argument("--population", type=int, default=search_defaults.POPULATION,
                     help="CMA-ES population (%(default)s)")
    opt.add_argument("--generations", type=int, default=search_defaults.GENERATIONS,
                     help="CMA-ES generations (%(default)s)")
    opt.add_argument("--sigma", type=float, default=search_defaults.SIGMA,
                     help="initial step in the [0, 1] code (%(default)s)")
    opt.add_argument("--seed", type=int, default=search_defaults.SEED, help="CMA-ES seed (%(default)s)")
    opt.add_argument("--start", metavar="GAIT",
                     help="start from this Fourier gait (library or gait3; default: the best of a "
                          "scan of Gait 3's family and of winding gaits)")
    opt.add_argument("--no-winding", action="store_true",
                     help="no gaits whose legs turn on (for leg joints that cannot turn without limit)")
    opt.add_argument("--max-leg-speed", type=float, default=0.0,
                     help="leg speed limit, rad/s (0: the motor's, -p max_leg_speed)")
    opt.add_argument("--clearance", type=float, default=search_defaults.CLEARANCE,
                     help="least leg height above the floor, m (%(default)s)")
    opt.add_argument("--tracking-error", type=float, default=search_defaults.TRACKING_ERROR,
                     help="largest leg tracking error, rad (%(default)s)")
    opt.add_argument("--robustness", type=float, default=search_defaults.ROBUSTNESS,
                     help="relative change of each body parameter in the robustness check (%(default)s)")
    opt.add_argument("--description", default="", help="the gait file's description")
    _add_measurement_options(opt, "gaits")
    opt.set_defaults(func=cmd_optimize)

    swp = sub.add_parser("sweep", help="body parameters against gaits on the rolling model",
                         description="Scale each body parameter alone by each factor and run every "
                                     "gait on every body (all cores); --reoptimize re-optimises "
                                     "the named gaits per body. Writes sweep.csv and figures of "
                                     "speed, turning rate and friction needed.")
    swp.add_argument("--gaits", nargs="+", metavar="GAIT",
                     help="gaits to sweep (default: gait3 and every library gait with performance)")
    swp.add_argument("--parameters", nargs="+", metavar="NAME",
                     help="body parameters (default: hull_radius hull_mass hull_com_depth leg_mass "
                          "leg_length hip_offset body_mass)")
    swp.add_argument("--factors", nargs="+", type=float, default=list(search_defaults.SWEEP_FACTORS),
                     help="factors each body parameter is scaled by (%(default)s)")
    swp.add_argument("--reoptimize", nargs="+", default=[], metavar="GAIT",
                     help="re-optimise these gaits on every body (short CMA-ES from the gait)")
    population, generations = search_defaults.REOPTIMIZE_BUDGET
    swp.add_argument("--population", type=int, default=population,
                     help="re-optimisation population (%(default)s)")
    swp.add_argument("--generations", type=int, default=generations,
                     help="re-optimisation generations (%(default)s)")
    _add_measurement_options(swp, "sweep")
    swp.set_defaults(func=cmd_sweep)

    fig = sub.add_parser("figures", help="regenerate the paper's figures and result table",
                         description="Figs. 10, 12, 13-17 of the paper and a table of net roll, "
                                     "yaw and translation per gait, from runs of this code.")
    fig.add_argument("--out", default="figures", help="output directory (figures/)")
    fig.add_argument("--quiet", "-q", action="store_true")
    fig.set_defaults(func=cmd_figures)

    view = sub.add_parser("view", help="serve the live stack or a bag to the Foxglove app",
                          description="A Foxglove WebSocket server (ros2msg schemas, CDR): the live "
                                      "stack, or BAG with play, pause and seek. Open it in the "
                                      "Foxglove app with the layout it prints.")
    view.add_argument("bag", nargs="?", help="MCAP file to serve (default: bridge the live stack)")
    view.add_argument("--host", default=VIEW_HOST, help=f"address to bind ({VIEW_HOST}; 0.0.0.0 for all)")
    view.add_argument("--port", type=int, default=VIEW_PORT, help=f"port ({VIEW_PORT}; 0 picks a free one)")
    view.add_argument("--namespace", default="", help="namespace of the stack to bridge (live)")
    view.add_argument("--play", action="store_true", help="start playing the bag at once")
    view.set_defaults(func=cmd_view)

    ana = sub.add_parser("analyze", help="controllability analysis of a model (paper Sec. 2.2)",
                         description="Lie brackets and the filtration G1, G2, ... of x_dot = f + g1 tau1 "
                                     "+ g2 tau2: ranks and singular values at a state and at rest, the "
                                     "conserved quantities, the paper's claims, the shape-space curvature.")
    ana.add_argument("model", help="model to analyse (yaw, roll_yaw, rolling)")
    ana.add_argument("--at", metavar="STATE",
                     help="state: 'rest', NAME=VALUE,... (others 0, e.g. phi1=0.5,yaw_rate=0.1) or every "
                          "value in order (positions, then rates); default: a generic state")
    ana.add_argument("--depth", type=int, help="deepest level G_i computed (default 4)")
    ana.add_argument("--figure", metavar="DIR", help="also write Fig. 9 and the curvature map into DIR")
    ana.set_defaults(func=cmd_analyze)

    ev = sub.add_parser("evaluate", help="odometry against ground truth in a bag: ATE, drift, plot",
                        description="Every nav_msgs/Odometry topic against the truth at the same "
                                    "stamps: ATE RMSE and max, final error, drift per metre and "
                                    "per minute, share inside the reported 95 %% ellipse (the "
                                    "numbers of evo_ape -r trans_part --project_to_plane xy).")
    ev.add_argument("bag", help="MCAP file with ground_truth and odometry")
    ev.add_argument("--truth", default="ground_truth", help="truth topic (ground_truth)")
    ev.add_argument("--plot", metavar="PNG", help="also plot paths, 95 %% ellipses and errors")
    ev.set_defaults(func=cmd_evaluate)

    info = sub.add_parser("info", help="summarize a bag, like ros2 bag info")
    info.add_argument("bag", help="MCAP file or split bag directory")
    info.add_argument("--verbose", "-v", action="store_true", help="also list all run parameters")
    info.add_argument("--strict", action="store_true", help="exit 1 if the bag is truncated")
    info.set_defaults(func=cmd_info)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except KeyboardInterrupt:
        print(f"rrrobot {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (`rrrobot info | head`): nothing left to say
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no error at exit's flush
        return 141  # 128 + SIGPIPE, as a shell tool killed by it
    except Exception as exc:
        from rrrobot_sim.rolling import AssumptionError

        if isinstance(exc, AssumptionError):  # the run is over: the model no longer holds
            print(f"rrrobot {args.command}: stopped: {exc}", file=sys.stderr)
            return 1
        if not _is_user_error(exc):
            raise
        print(f"rrrobot {args.command}: error: {exc}", file=sys.stderr)
        return 2


def _is_user_error(exc: Exception) -> bool:
    from rrrobot_bags import BagError
    from rrrobot_bringup.launch import LaunchError
    from rrrobot_bringup.view import ViewError
    from rrrobot_gaits.gaits import GaitError
    from rrrobot_msgs_py.parameters import ParameterValueError
    from rrrobot_sim.parameters import ParameterError

    return isinstance(exc, UsageError | GaitError | BagError | ParameterValueError | ParameterError
                      | LaunchError | ViewError | OSError)


def run() -> None:
    """The ``rrrobot`` executable: :func:`main`, then exit with its status, sparing what the
    interpreter's shutdown would do after the work is done.

    The shutdown collects every object left, and numba's type registries are hundreds of
    thousands of objects in cycles: 0.3-0.5 s after ``rrrobot simulate``, longer than the run.
    Every file is closed by then, so :func:`gc.freeze` leaves them out. After ``rrrobot
    launch`` the process ends without the teardown at all: the bag and every log are closed
    and rclpy is shut down, and what is left is Fast DDS's participant factory, whose
    destructor sleeps 100 ms at exit (a tenth of the bring-up budget).
    """
    status = main()
    gc.freeze()
    if sys.argv[1:2] == ["launch"]:
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


if __name__ == "__main__":
    run()
