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
    parser.add_argument("--gait", choices=GAIT_NAMES, help="gait to run (parameter gait)")
    parser.add_argument("-p", dest="assignments", action="append", default=[], metavar="NAME:=VALUE",
                        help=PARAMETER_HELP)
    parser.add_argument("--params", dest="params_files", action="append", default=[], metavar="FILE",
                        help="ROS params file (node: {ros__parameters: ...}; /** for all nodes)")
    parser.add_argument("--second-odometry", choices=ODOMETRY_METHODS, metavar="METHOD",
                        help="also run the odometry with this method (unicycle or rolling), on "
                             "odom_METHOD, so one bag holds both")


def _config(args: argparse.Namespace, cycles: int | None = None):  # type: ignore[no-untyped-def]
    from rrrobot_bringup.config import RunConfig

    overrides = {"model": args.model, "gait": args.gait, "cycles": cycles}
    base = None
    if getattr(args, "from_bag", None):
        from rrrobot_bags import BagReader

        base = RunConfig.metadata_parameters(BagReader(args.from_bag).info.run_parameters)
    return RunConfig.from_cli(args.assignments, args.params_files, overrides, base=base,
                              namespace=getattr(args, "namespace", ""))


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
          f"{duration:.2f} s of sim time")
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
          + (f", {args.duration:g} s of sim time" if args.duration else ", Ctrl-C to stop"), flush=True)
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
                             view_port=args.view, second_odometry=second)
        args.record = bag.path
    else:
        outcome = launch(config, duration=args.duration, realtime=args.realtime, namespace=namespace,
                         progress=bar.update, log_dir=log_dir, view_port=args.view,
                         second_odometry=second)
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
                         description="The whole stack as separate node processes on DDS; stops "
                                     "after --duration sim seconds or on Ctrl-C, then a summary.")
    _add_run_options(lau)
    lau.add_argument("--cycles", type=int, help="gait cycles, then hold the start pose (default: as "
                     "simulate; 0 = until Ctrl-C)")
    lau.add_argument("--duration", type=float,
                     help="sim seconds to run (default: the cycles plus --settle, else until Ctrl-C)")
    lau.add_argument("--settle", type=float, default=1.0, help="seconds held after the cycles (1)")
    lau.add_argument("--realtime", action="store_true",
                     help="pace by the wall clock with the command watchdog (default: lockstep)")
    lau.add_argument("--namespace", default="", help="namespace of every node and topic")
    lau.add_argument("--log-dir", help="keep each node's output in DIR/NODE.log")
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
    except Exception as exc:
        from rrrobot_sim.rolling import AssumptionError

        if isinstance(exc, AssumptionError):  # the run is over: the model no longer holds
            print(f"rrrobot {args.command}: stopped: {exc}", file=sys.stderr)
            return 1
        if not _is_user_error(exc):
            raise
        print(f"rrrobot {args.command}: error: {exc}", file=sys.stderr)
        return 2


def run() -> int:
    """The ``rrrobot`` program: :func:`main`, then an exit that skips the garbage collector.

    The interpreter's shutdown collects every object left, and numba's type registries are
    hundreds of thousands of objects in cycles: 0.3-0.5 s after ``rrrobot simulate`` is done,
    longer than the run. Every file is closed by then, so the collection would free only
    memory the process returns on exit anyway; :func:`gc.freeze` leaves it out.
    """
    status = main()
    gc.freeze()
    return status


def _is_user_error(exc: Exception) -> bool:
    from rrrobot_bags import BagError
    from rrrobot_bringup.launch import LaunchError
    from rrrobot_bringup.view import ViewError
    from rrrobot_gaits.gaits import GaitError
    from rrrobot_msgs_py.parameters import ParameterValueError
    from rrrobot_sim.parameters import ParameterError

    return isinstance(exc, UsageError | GaitError | BagError | ParameterValueError | ParameterError
                      | LaunchError | ViewError | OSError)


if __name__ == "__main__":
    sys.exit(run())
