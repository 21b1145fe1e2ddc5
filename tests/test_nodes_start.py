"""Each node executable starts, declares parameters, publishes /diagnostics and exits cleanly on
SIGINT and SIGTERM; invalid parameters make it exit with code 2 and a clear message."""

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray

from tests.helpers import spin_until, start_process

NODES = [
    ("seafuse_recon", "recon_trainer", "recon_trainer"),
    ("seafuse_fusion", "matcher_node", "cross_modal_matcher"),
    ("seafuse_fusion", "detector_node", "bev_detector"),
    ("seafuse_fusion", "icp_node", "icp_aligner"),
]


def executable(package, name):
    path = shutil.which(name)
    assert path and f"/{package}/lib/{package}/" in path, f"{name} not installed under lib/{package} (got {path})"
    return path


@pytest.mark.parametrize("package, exe, node_name", NODES)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_node_starts_publishes_diagnostics_and_stops(ros_node, package, exe, node_name, sig):
    node, executor = ros_node
    seen = []

    def on_diag(msg):
        seen.extend(s for s in msg.status if node_name in s.name)

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    # The trainer must not resume from a checkpoint another run left in its default output_dir.
    extra = ["-p", "resume:=false"] if exe == "recon_trainer" else []
    proc = start_process([executable(package, exe), "--ros-args", "-p", "node.diagnostics_period_s:=0.2", *extra])
    try:
        assert spin_until(executor, lambda: bool(seen), timeout_s=90.0), "no /diagnostics from the node"
        keys = {kv.key for kv in seen[0].values}
        assert "uptime_s" in keys
    finally:
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out


@pytest.mark.parametrize("package, exe, node_name", NODES[:1] + NODES[3:])
def test_invalid_parameter_is_a_clear_error(package, exe, node_name):
    proc = start_process([executable(package, exe), "--ros-args", "-p", "node.diagnostics_period_s:=-1.0"])
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 2, out
    assert "node.diagnostics_period_s must be > 0" in out
    assert "Traceback" not in out


@pytest.mark.parametrize(
    "exe, args, message",
    [
        # a params file from before the profile: the algorithm field is refused, not silently ignored
        ("matcher_node", ["-p", "matching.max_side:=192"], "matching.max_side (a profile field)"),
        ("recon_trainer", ["-p", "profile:=PROFILE"], "profile 'PROFILE': unknown key(s) batch_ray"),
        ("icp_node", ["-p", "registration.refine.max_iterations:=40"], "registration.refine.max_iterations (a profile"),
        ("icp_node", ["-p", "profile:=PROFILE"], "profile 'PROFILE': unknown key(s) batch_ray"),
    ],
    ids=["undeclared_parameter", "unknown_profile_key", "icp_undeclared_parameter", "icp_unknown_profile_key"],
)
def test_a_profile_field_as_parameter_or_an_unknown_profile_key_is_a_clear_error(tmp_path, exe, args, message):
    profile = tmp_path / "typo.yaml"
    profile.write_text("batch_ray: 256\n")
    args = [a.replace("PROFILE", str(profile)) for a in args]
    package = "seafuse_recon" if exe == "recon_trainer" else "seafuse_fusion"
    proc = start_process([executable(package, exe), "--ros-args", *args])
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 2, out
    assert message.replace("PROFILE", str(profile)) in out, out
    assert "Traceback" not in out


def test_wrong_parameter_type_is_a_clear_error():
    proc = start_process([executable("seafuse_fusion", "icp_node"), "--ros-args", "-p", "node.warn_throttle_s:=fast"])
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 2, out
    assert "node.warn_throttle_s" in out
    assert os.environ.get("ROS_DOMAIN_ID")


def test_ros_init_failure_is_one_line_not_a_traceback(tmp_path):
    env = {
        "ROS_SECURITY_ENABLE": "true",
        "ROS_SECURITY_STRATEGY": "Enforce",
        "ROS_SECURITY_KEYSTORE": str(tmp_path / "none"),
    }
    proc = subprocess.run(
        [executable("seafuse_fusion", "icp_node")],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        timeout=60,
    )
    assert proc.returncode == 1, proc.stderr
    assert "cannot initialise ROS" in proc.stderr and "Traceback" not in proc.stderr


HUNG_TEARDOWN = """
import re, sys, time
from seafuse_ros import multi_node
from seafuse_ros import node as base

class HungTeardown(base.SeaFuseNode):
    def __init__(self):
        super().__init__("hung_teardown")
        self.create_timer(0.1, lambda: print("spinning", flush=True))

    def destroy_node(self):
        # Stands in for a middleware teardown that never returns. {hang}
        {statement}

base.TEARDOWN_TIMEOUT_S = multi_node.TEARDOWN_TIMEOUT_S = 1.0
sys.exit({run})
"""
RUNNERS = {
    "run_node": "base.run_node(HungTeardown)",
    "single_process": "multi_node.run_classes([HungTeardown], ros_args=[])",
}
HANGS = {
    "releases_gil": ("time.sleep releases the GIL", "time.sleep(60)"),
    # Catastrophic backtracking runs for hours inside the C regex engine without releasing the
    # GIL, as a hang inside rclpy's destroy_node does: no Python thread could end it.
    "holds_gil": ("The regex engine holds the GIL", 're.match("(a+)+$", "a" * 64 + "b")'),
}


@pytest.mark.parametrize("runner", sorted(RUNNERS))
@pytest.mark.parametrize("hang", sorted(HANGS))
def test_hung_teardown_is_bounded_and_reports_where_it_hung(hang, runner):
    comment, statement = HANGS[hang]
    script = HUNG_TEARDOWN.format(hang=comment, statement=statement, run=RUNNERS[runner])
    proc = start_process([sys.executable, "-c", script])
    assert proc.stdout.readline().strip() == "spinning"
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    out, _ = proc.communicate(timeout=30)
    assert time.monotonic() - t0 < 20.0, out  # not the 60 s (or hours) of the hang
    # The run itself was clean (SIGINT): the deadline keeps its exit code, with the stacks.
    assert proc.returncode == 0, out
    assert "Timeout (0:00:01)!" in out and "in destroy_node" in out, out


BUSY_CALLBACK = """
import sys, time
from seafuse_ros import node as base

class BusyCallback(base.SeaFuseNode):
    def __init__(self):
        super().__init__("busy_callback")
        self.create_timer(0.2, self.work)

    def work(self):
        print("busy", flush=True)
        time.sleep(1.5)
        print("done", flush=True)

sys.exit(base.run_node(BusyCallback))
"""


def test_sigint_ends_the_node_between_callbacks_not_inside_one():
    # Python's default SIGINT handler would raise KeyboardInterrupt inside work(): "done" never
    # printed (or, inside an executor lock, a deadlocked teardown). rclpy's handler ends spin()
    # once the callback has returned.
    proc = start_process([sys.executable, "-c", BUSY_CALLBACK])
    assert proc.stdout.readline().strip() == "busy"
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "done" in out.splitlines() and "Traceback" not in out, out
