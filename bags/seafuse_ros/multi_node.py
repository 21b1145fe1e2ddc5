"""Single-process mode: several node classes in one rclpy context and MultiThreadedExecutor.

rclpy has no component containers, so "composition" here means importing the node classes
(`package.module:Class`) and adding their instances to one executor. Every node keeps its own
default callback group, so callbacks of different nodes run in parallel threads, while each
node's own callbacks stay mutually exclusive (as when it runs alone).

Command line (used by `seafuse launch` for a node given only as a class)::

    python -m seafuse_ros.multi_node pkg.mod:ClassA [pkg.mod:ClassB ...] [--threads N] --ros-args ...
"""

from __future__ import annotations

import argparse
import sys

import rclpy

from seafuse_ros.launcher.command import import_node_class
from seafuse_ros.launcher.suite import SuiteError
from seafuse_ros.node import GracefulSigint, spin_nodes


def run_classes(classes: list[type], *, ros_args: list[str], threads: int = 0) -> int:
    """Instantiate each class in one context, spin them together until SIGINT/SIGTERM.

    ros_args: rules after `--ros-args`; use node-scoped ones (`-r node:from:=to`,
    `-p node:name:=value`) so each applies only to its node. threads: executor threads
    (0 = one per node, at least 2). Returns 0 on a clean shutdown, 2 on invalid parameters.
    """
    GracefulSigint.install()  # as in run_node: spin() ends between callbacks, not inside one
    rclpy.init(args=["seafuse_multi_node", "--ros-args", *ros_args])
    return spin_nodes(classes, threads=threads or max(2, len(classes)))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ros_args: list[str] = []
    if "--ros-args" in argv:
        cut = argv.index("--ros-args")
        argv, ros_args = argv[:cut], argv[cut + 1 :]
    parser = argparse.ArgumentParser(prog="seafuse_multi_node", description=__doc__.split("\n")[0])
    parser.add_argument("classes", nargs="+", metavar="MODULE:CLASS")
    parser.add_argument("--threads", type=int, default=0, help="executor threads (0 = one per node, >= 2)")
    args = parser.parse_args(argv)
    try:
        classes = [import_node_class(path) for path in args.classes]
    except SuiteError as exc:
        print(f"seafuse_multi_node: {exc}", file=sys.stderr)
        return 2
    return run_classes(classes, ros_args=ros_args, threads=args.threads)


if __name__ == "__main__":
    sys.exit(main())
