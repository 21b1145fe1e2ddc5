"""`seafuse bag record|play|info|import`: MCAP bag tooling without `ros2 bag`.

    seafuse bag record -o out/run1 /lidar/points /camera/image_raw --zstd --max-size-mb 100
    seafuse bag record -o out/run2 --regex '^/(camera|lidar)/' --max-duration-s 30
    seafuse bag play bags/harbor --rate 2 --loop --exclude /gt/depth --clock
    seafuse bag play other_robot_bag --remap /ouster/points:=/lidar/points /zed/left/image_raw:=/camera/image_raw
    seafuse bag play bags/harbor --lockstep --lockstep-nodes /icp_aligner,/bev_detector
    seafuse bag info bags/harbor [--json] [--recover]
    seafuse bag import ../shared/data/real/ouster_os1_128/OS-1-128_v2.3.0_1024x10_lb_n3.osf -o out/ouster
    seafuse bag import astyx ../shared/data/real/astyx_hires2019 -o out/astyx_val --frames 240-299

Exit codes: 0 ok, 1 playback finished with missing acks, 2 bad arguments or unreadable bag,
3 (`EXIT_DISK_FULL`) the recording stopped on a full disk (the bag is closed and readable).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time

from seafuse_common.paths import cli_output_path
from seafuse_ros.launcher.dds import apply_to_this_process

HELP = "record, play, inspect and import MCAP bags"

EXIT_DISK_FULL = 3
"""`seafuse bag record`'s exit code when the disk filled up (the bag is closed and readable)."""


def add_parser(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", metavar="ACTION")
    _add_record(sub.add_parser("record", help="record live topics into a rosbag2/MCAP bag"))
    _add_play(sub.add_parser("play", help="publish a bag on live topics (timed or lockstep)"))
    _add_info(sub.add_parser("info", help="summarise a bag: duration, topics, types, counts, rates, sizes"))
    _add_import(sub.add_parser("import", help="convert a real recording (Ouster OSF, Astyx HiRes2019) into a bag"))
    parser.set_defaults(func=lambda _args: parser.print_help() or 2)


def _csv(text: str) -> list[str]:
    return [t for t in text.split(",") if t]


# -- record -------------------------------------------------------------------------------------
def _add_record(p: argparse.ArgumentParser) -> None:
    p.add_argument("topics", nargs="*", help="topic names to record")
    p.add_argument(
        "-o", "--output", type=cli_output_path, help="bag directory to create (default rosbag2_<date>-<time>)"
    )
    p.add_argument("--regex", "-e", help="also record topics matching this regular expression (re.search)")
    p.add_argument("--all", "-a", action="store_true", help="record every topic (except /rosout, /parameter_events)")
    p.add_argument("--exclude-regex", "-x", help="do not record topics matching this expression")
    p.add_argument("--zstd", action="store_true", help="zstd chunk compression inside the MCAP files")
    p.add_argument("--max-size-mb", type=float, help="split: start a new file after this many MB of messages")
    p.add_argument("--max-duration-s", type=float, help="split: start a new file after this many seconds")
    p.add_argument("--duration", type=float, help="stop after this many seconds (default: until Ctrl-C)")
    p.add_argument("--node-name", default="seafuse_bag_recorder", help="the recorder's ROS node name")
    p.set_defaults(func=_record)


def _record(args) -> int:
    import rclpy

    from seafuse_bags.bagio import BagError
    from seafuse_bags.ros.recorder import BagRecorder

    if not (args.topics or args.regex or args.all):
        print("seafuse bag record: give topics, --regex or --all", file=sys.stderr)
        return 2
    output = args.output or cli_output_path(time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    apply_to_this_process()  # UDP with big socket buffers, as for the launched nodes
    rclpy.init()
    try:
        recorder = BagRecorder(
            output,
            topics=args.topics,
            regex=args.regex,
            all_topics=args.all,
            exclude_regex=args.exclude_regex,
            compression=args.zstd,
            max_size_bytes=int(args.max_size_mb * 1e6) if args.max_size_mb else None,
            max_duration_ns=int(args.max_duration_s * 1e9) if args.max_duration_s else None,
            node_name=args.node_name,
        )
        signal.signal(signal.SIGTERM, lambda *_: recorder.stop())
        signal.signal(signal.SIGINT, lambda *_: recorder.stop())
        stats = recorder.run(duration_s=args.duration)
    except (BagError, OSError) as exc:  # OSError: the output directory cannot be created
        print(f"seafuse bag record: {exc}", file=sys.stderr)
        return 2
    finally:
        rclpy.try_shutdown()
    print(f"recorded {stats.messages} messages ({stats.bytes / 1e6:.2f} MB) into {output}")
    for topic, count in sorted(stats.per_topic.items()):
        print(f"  {topic}: {count}")
    for topic, reason in sorted(stats.skipped_topics.items()):
        print(f"  skipped {topic}: {reason}")
    if stats.disk_full:
        print(
            f"seafuse bag record: {stats.disk_full}; the bag is closed and holds the {stats.messages} messages "
            f"written before; {stats.dropped} later message(s) dropped",
            file=sys.stderr,
        )
        return EXIT_DISK_FULL
    return 0


# -- play ---------------------------------------------------------------------------------------
def _add_play(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="bag directory (or .mcap file)")
    p.add_argument("--rate", "-r", type=float, default=1.0, help="playback speed factor (timed mode)")
    p.add_argument("--loop", "-l", action="store_true", help="play the bag again and again")
    p.add_argument("--topics", nargs="+", help="play only these topics")
    p.add_argument("--exclude", nargs="+", help="do not play these topics")
    p.add_argument("--remap", "-m", action="extend", nargs="+", default=[], metavar="FROM:=TO", type=remap_rule,
                   help="publish bag topic FROM as TO (repeatable), e.g. /ouster/points:=/lidar/points")  # fmt: skip
    p.add_argument("--start-offset", type=float, default=0.0, help="skip the first S seconds of the bag")
    p.add_argument("--clock", action="store_true", help="publish rosgraph_msgs/Clock on /clock (use_sim_time)")
    p.add_argument("--lockstep", action="store_true", help="wait for each node's ack before the next message")
    p.add_argument("--lockstep-nodes", type=_csv, default=[], help="comma-separated node names (default: auto)")
    p.add_argument("--ack-timeout", type=float, default=10.0, help="seconds to wait for an ack (lockstep)")
    p.add_argument("--discovery-timeout", type=float, default=10.0, help="seconds to wait for lockstep nodes")
    p.add_argument("--wait-for-subscribers", action="store_true", help="wait until every topic has a subscriber")
    p.add_argument("--recover", action="store_true", help="play the readable part of a damaged bag")
    p.set_defaults(func=_play)


def remap_rule(text: str) -> tuple[str, str]:
    """'FROM:=TO' -> (FROM, TO); argparse type of --remap."""
    source, sep, target = text.partition(":=")
    if not sep or not source or not target:
        raise argparse.ArgumentTypeError(f"expected FROM:=TO, got {text!r}")
    return source, target


def _play(args) -> int:
    import rclpy

    from seafuse_bags.bagio import BagError
    from seafuse_bags.ros.player import BagPlayer

    try:
        player = BagPlayer(
            args.bag,
            rate=args.rate,
            lockstep=args.lockstep or bool(args.lockstep_nodes),
            lockstep_nodes=tuple(args.lockstep_nodes),
            topics=args.topics,
            exclude=args.exclude,
            remap=dict(args.remap),
            loop=args.loop,
            start_offset_s=args.start_offset,
            publish_clock=args.clock,
            ack_timeout_s=args.ack_timeout,
            discovery_timeout_s=args.discovery_timeout,
            wait_for_subscribers=args.wait_for_subscribers,
            recover=args.recover,
        )
    except (BagError, ValueError) as exc:
        print(f"seafuse bag play: {exc}", file=sys.stderr)
        return 2
    apply_to_this_process()
    rclpy.init()
    try:
        signal.signal(signal.SIGTERM, lambda *_: player.stop())
        signal.signal(signal.SIGINT, lambda *_: player.stop())
        stats = player.run()
    finally:
        rclpy.try_shutdown()
    print(
        f"sent {stats.sent} messages in {stats.wall_s:.2f} s ({stats.loops} loop(s), {stats.skipped} skipped)"
        + (
            f"; lockstep {stats.lockstep_nodes}: {stats.acks_received} acks, {stats.acks_missing} missing"
            if args.lockstep
            else ""
        )
    )
    for line in stats.missing:
        print(f"  missing ack: {line}")
    return 1 if stats.acks_missing else 0


# -- info ---------------------------------------------------------------------------------------
def _add_info(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="bag directory (or .mcap file)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--recover", action="store_true", help="summarise the readable part of a damaged bag")
    p.set_defaults(func=_info)


def _info(args) -> int:
    from seafuse_bags.bag_info import bag_summary, format_summary
    from seafuse_bags.bagio import BagError

    try:
        summary = bag_summary(args.bag, recover=args.recover)
    except BagError as exc:
        print(f"seafuse bag info: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


# -- import -------------------------------------------------------------------------------------
def _add_import(p: argparse.ArgumentParser) -> None:
    p.add_argument("source", nargs="+", metavar="[FORMAT] SOURCE",
                   help="recording to convert, optionally after its format (ouster: an .osf file; astyx: an Astyx "
                   "HiRes2019 folder); without FORMAT it is read from SOURCE")  # fmt: skip
    p.add_argument("-o", "--output", type=cli_output_path, required=True, help="bag directory to create")
    p.add_argument("--zstd", action="store_true", help="zstd chunk compression")
    p.add_argument("--max-scans", type=int, help="ouster: convert at most this many scans")
    p.add_argument("--no-reflectivity", action="store_true", help="ouster: leave out /lidar/reflectivity")
    p.add_argument("--frames", help="astyx: frame numbers to import, e.g. 240-299 (default: every frame)")
    p.add_argument("--rate-hz", type=float, default=5.0, help="astyx: stamp the frames at this steady rate")
    p.set_defaults(func=_import)


IMPORT_FORMATS = ("ouster", "astyx")


def import_format(source: list[str]) -> tuple[str, str]:
    """[FORMAT] SOURCE -> (format, source); without FORMAT: astyx for a folder with radar_6455/, else ouster.

    Raises:
        ValueError: an unknown format or more than two words.
    """
    if len(source) == 2:
        if source[0] not in IMPORT_FORMATS:
            raise ValueError(f"unknown format {source[0]!r} (one of {', '.join(IMPORT_FORMATS)})")
        return source[0], source[1]
    if len(source) != 1:
        raise ValueError("expected [FORMAT] SOURCE")
    from pathlib import Path

    return ("astyx" if (Path(source[0]) / "radar_6455").is_dir() else "ouster"), source[0]


def _import(args) -> int:
    from seafuse_bags.bagio import BagError

    try:
        fmt, source = import_format(args.source)
        if fmt == "astyx":
            return _import_astyx(source, args)
        from seafuse_bags.ros.ouster_import import import_osf

        result = import_osf(source, args.output, compression=args.zstd, max_scans=args.max_scans,
                            reflectivity=not args.no_reflectivity)  # fmt: skip
    except (BagError, OSError, ValueError) as exc:
        print(f"seafuse bag import: {exc}", file=sys.stderr)
        return 2
    print(f"imported {result.scans} scans ({result.points} points) into {args.output}")
    return 0


def _import_astyx(source: str, args) -> int:
    from seafuse_bags.astyx import parse_frames
    from seafuse_bags.ros.astyx_import import import_astyx

    frames = parse_frames(args.frames) if args.frames else None
    result = import_astyx(source, args.output, frames=frames, rate_hz=args.rate_hz, compression=args.zstd,
                          log=lambda line: print(line, file=sys.stderr))  # fmt: skip
    print(f"imported {result.frames} Astyx frames into {args.output} ({len(result.skipped)} skipped)")
    return 0
