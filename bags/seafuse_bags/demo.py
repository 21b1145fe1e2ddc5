"""`seafuse demo`: the suite's main job.

Current stage (foundation): a smoke run that starts every node executable as its own process,
waits until each reports on /diagnostics over DDS, prints a summary table and shuts them all
down with SIGINT. Later stages replay the shipped bags through the nodes and write a report.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

NODES = [
    ("seafuse_recon", "recon_trainer", "recon_trainer"),
    ("seafuse_fusion", "matcher_node", "cross_modal_matcher"),
    ("seafuse_fusion", "detector_node", "bev_detector"),
    ("seafuse_fusion", "icp_node", "icp_aligner"),
]


def add_parser(parser) -> None:
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for every node (default 60)")
    parser.set_defaults(func=run)


def _wait_for_diagnostics(names: list[str], timeout_s: float) -> dict[str, str]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray

    rclpy.init()
    node = rclpy.create_node("seafuse_demo_monitor")
    seen: dict[str, str] = {}

    def on_diag(msg):
        for status in msg.status:
            for name in names:
                if status.name.endswith("/" + name):
                    seen[name] = status.message

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    deadline = time.monotonic() + timeout_s
    try:
        while len(seen) < len(names) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return seen


def run(args) -> int:
    procs = []
    for package, exe, _ in NODES:
        path = shutil.which(exe)
        if path is None:
            print(f"seafuse demo: {exe} of {package} is not installed; run `make setup`", file=sys.stderr)
            return 2
        procs.append(subprocess.Popen([path], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    try:
        seen = _wait_for_diagnostics([n for _, _, n in NODES], args.timeout)
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
        codes = [proc.wait(timeout=30) for proc in procs]
    print(f"{'node':<22} {'package':<16} {'diagnostics':<14} exit")
    ok = True
    for (package, _, name), code in zip(NODES, codes):
        status = seen.get(name, "MISSING")
        ok &= name in seen and code == 0
        print(f"{name:<22} {package:<16} {status:<14} {code}")
    print("demo: all nodes up and shut down cleanly" if ok else "demo: FAILED")
    return 0 if ok else 1
