"""`seafuse launch SUITE.yaml`: start a suite of nodes (stand-in for `ros2 launch`, see docs/launch.md).

Process mode (default): one child process per node, parameters from ROS 2 params files plus
inline overrides, topic remaps, log lines prefixed with the node label, respawn per policy, and
an ordered shutdown on Ctrl-C / SIGTERM. `--single-process`: all nodes in one rclpy
MultiThreadedExecutor in this process.

Exit codes: 0 clean run, 1 a node failed, 2 invalid suite file or usage.
"""

from __future__ import annotations

import argparse
import faulthandler
import os
import signal
import sys

from seafuse_ros.launcher.command import (
    check_unique_names,
    default_node_name,
    describe_command,
    import_node_class,
    process_command,
    scoped_ros_arguments,
    shared_enclave,
)
from seafuse_ros.launcher.suite import Suite, SuiteError, load_suite

HELP = "start a suite of nodes from a YAML file"


def add_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("suite", help="suite YAML file (a bare name is looked up in ros_ws/config/)")
    parser.add_argument("--single-process", action="store_true", help="run all nodes in one MultiThreadedExecutor")
    parser.add_argument("--only", nargs="+", metavar="LABEL", default=None, help="start only these nodes")
    parser.add_argument("--dry-run", action="store_true", help="check the suite and print what would run")
    parser.add_argument("--log-dir", default=None, help="also write each node's output to DIR/<label>.log")
    parser.add_argument("--threads", type=int, default=0, help="single-process executor threads (0 = auto)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    try:
        suite = load_suite(args.suite)
        if args.only:
            suite = suite.select(args.only)
        if args.single_process:
            return _single_process(suite, dry_run=args.dry_run, threads=args.threads)
        return _processes(suite, dry_run=args.dry_run, log_dir=args.log_dir)
    except SuiteError as exc:
        print(f"seafuse launch: invalid suite: {exc}", file=sys.stderr)
        return 2


def _processes(suite: Suite, *, dry_run: bool, log_dir: str | None) -> int:
    if dry_run:
        for spec in suite.nodes:
            print(f"{spec.label}: {describe_command(process_command(spec))}")
        return 0
    from seafuse_ros.launcher.manager import Launcher

    # SIGUSR1 prints the launcher's own stacks (as for the nodes): a launcher that does not end
    # after Ctrl-C can be asked where it is stuck.
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    return Launcher(suite, log_dir=log_dir).run()


def single_process_arguments(suite: Suite) -> tuple[list[type], list[str]]:
    """Node classes and the node-scoped --ros-args rules that configure each of them."""
    classes, names, ros_args = [], [], []
    for spec in suite.nodes:
        if not spec.node_class:
            raise SuiteError(f"nodes.{spec.label}: --single-process needs `class: module:Class`")
        cls = import_node_class(spec.node_class, label=spec.label)
        original = default_node_name(spec, cls)
        classes.append(cls)
        names.append(spec.node_name or original)
        ros_args += scoped_ros_arguments(spec, original)
    check_unique_names(suite.nodes, names)
    return classes, ros_args + shared_enclave(suite.nodes)


def _single_process(suite: Suite, *, dry_run: bool, threads: int) -> int:
    classes, ros_args = single_process_arguments(suite)
    ignored = [s.label for s in suite.nodes if s.policy.respawn or s.env or s.arguments or s.nice]
    if dry_run:
        print(f"single process: {', '.join(f'{c.__module__}:{c.__name__}' for c in classes)}")
        print(f"--ros-args {describe_command(ros_args)}")
        return 0
    if ignored:
        print(
            f"[launch] single process: respawn, per-node env, arguments and nice do not apply (nodes {', '.join(ignored)})",
            file=sys.stderr,
        )
    os.environ.update(suite.env)
    from seafuse_ros.multi_node import run_classes

    print(f"[launch] suite {suite.name!r}: {len(classes)} node(s) in one process", flush=True)
    return run_classes(classes, ros_args=ros_args, threads=threads)
