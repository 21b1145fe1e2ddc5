"""`seafuse launch --single-process`: several node classes in one MultiThreadedExecutor."""

from __future__ import annotations

import signal

from diagnostic_msgs.msg import DiagnosticArray

from tests.helpers import spin_until
from tests.seafuse_ros.test_launch import LaunchProcess, write_suite


def test_single_process_runs_nodes_in_one_executor_with_scoped_parameters(ros_node, tmp_path):
    node, executor = ros_node
    statuses = {}

    def on_diag(msg):
        for status in msg.status:
            statuses[status.name] = {kv.key: kv.value for kv in status.values}

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 10)
    node.create_subscription(DiagnosticArray, "/boat/diag", on_diag, 10)
    suite = write_suite(
        tmp_path,
        {
            "icp": {
                "class": "seafuse_fusion.nodes.icp_node:IcpNode",
                "node_name": "odometry",
                "namespace": "/boat",
                "parameters": {"node.diagnostics_period_s": 0.2},
                "remappings": {"/diagnostics": "/boat/diag"},
            },
            "recon": {
                "class": "seafuse_recon.nodes.trainer_node:ReconTrainerNode",
                "parameters": {"node.diagnostics_period_s": 0.3, "resume": False},
            },
        },
    )
    launch = LaunchProcess(str(suite), "--single-process")
    try:
        want = {"seafuse: /boat/odometry", "seafuse: /recon_trainer"}
        assert spin_until(executor, lambda: want <= set(statuses), 90.0), (statuses, launch.output)
        # Both nodes live in the launcher's own process: no child was started.
        assert "started, pid" not in launch.output
        # The graph (node names, publishers) is discovered separately from the data and can lag
        # behind it on a loaded machine (CI once saw the statuses but no names yet): wait for it.
        want_names = {("/boat", "odometry"), ("/", "recon_trainer")}

        def names():
            return {(ns, n) for n, ns in node.get_node_names_and_namespaces()}

        assert spin_until(executor, lambda: want_names <= names(), 30.0), names()
        # Node-scoped rules: the remap moved only icp's diagnostics, the parameters stayed per node.

        def publishers():
            return {i.node_name for i in node.get_publishers_info_by_topic("/diagnostics")}

        assert spin_until(executor, lambda: "recon_trainer" in publishers(), 30.0), publishers()
        assert "odometry" not in publishers()
    finally:
        code = launch.stop(signal.SIGINT)
    assert code == 0, launch.output
    assert "Traceback" not in launch.output


def test_single_process_invalid_parameters_exit_2(tmp_path):
    nodes = {
        "icp": {"class": "seafuse_fusion.nodes.icp_node:IcpNode"},
        "bad": {
            "class": "seafuse_recon.nodes.trainer_node:ReconTrainerNode",
            "parameters": {"node.diagnostics_period_s": 0.0},
        },
    }
    launch = LaunchProcess(str(write_suite(tmp_path, nodes)), "--single-process")
    code = launch.stop(None, timeout_s=60.0)
    assert code == 2, launch.output
    assert "[recon_trainer] invalid parameters: node.diagnostics_period_s must be > 0" in launch.output
    assert "Traceback" not in launch.output


def test_single_process_needs_classes(tmp_path):
    launch = LaunchProcess(str(write_suite(tmp_path, {"icp": {"executable": "icp_node"}})), "--single-process")
    assert launch.stop(None, timeout_s=60.0) == 2
    assert "--single-process needs `class: module:Class`" in launch.output
