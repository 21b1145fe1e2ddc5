"""Suite files: schema checks with clear errors, argument building, the shipped platform suites."""

from __future__ import annotations

import pytest
import yaml

from seafuse_ros.launch import single_process_arguments
from seafuse_ros.launcher.command import format_param_value, process_command, ros_arguments
from seafuse_ros.launcher.suite import SuiteError, load_suite
from tests.helpers import PYTHON, ROOT, start_process

CONFIG = ROOT / "ros_ws" / "config"
SHIPPED = {
    "suite_usv.yaml": {"tf", "detector", "icp", "matcher", "recon"},
    "suite_uav.yaml": {"tf", "icp", "matcher", "recon"},
}
SHIPPED["suite_rov.yaml"] = {"tf", "recon"}
SHIPPED["suite_astyx.yaml"] = {"tf", "detector"}


def suite_file(tmp_path, text: str):
    path = tmp_path / "suite.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        ("nodes: [a, b]", "nodes must be a mapping"),
        ("nodes: {}", "the suite has no enabled node"),
        ("nodes: {a: {executable: icp_node, respwan: true}}", "unknown key(s) nodes.a.respwan"),
        ("nodes: {a: {executable: icp_node, respawn: yes please}}", "nodes.a.respawn: expected bool"),
        ("nodes: {a: {executable: icp_node, respawn_delay: -1}}", "respawn_delay must be >= 0"),
        ("nodes: {a: {executable: icp_node, max_respawns: 1.5}}", "nodes.a.max_respawns: expected int"),
        ("nodes: {a: {parameters: {x: 1}}}", "nodes.a: give an `executable` or a `class`"),
        ("nodes: {a: {class: not a class path}}", "nodes.a.class: expected 'package.module:Class'"),
        ("nodes: {a: {executable: icp_node, namespace: boat}}", "nodes.a.namespace must start with '/'"),
        ("nodes: {a: {executable: icp_node, parameters: {x: }}}", "nodes.a.parameters.x: empty value"),
        ("nodes: {a: {executable: icp_node, params_files: [missing.yaml]}}", "parameter file not found"),
        ("nodes: {a: {executable: icp_node, params_files: [flat.yaml]}}", "section 'rate' has no `ros__parameters`"),
        ("nodes: {a: {executable: icp_node, enclave: seafuse}}", "nodes.a.enclave must start with '/'"),
        ("nodes: {a: {executable: icp_node, nice: -5}}", "nodes.a.nice must be in 0..19, got -5"),
        ("dds_profile: nowhere.xml\nnodes: {a: {executable: icp_node}}", "dds_profile 'nowhere.xml': no such file"),
        ("dds_profile: [udp]\nnodes: {a: {executable: icp_node}}", "dds_profile must be auto, none or the path"),
        ("nodes: {a: {executable: icp_node, nice: low}}", "nodes.a.nice: expected int"),
        ("nodes: {a: {executable: icp_node}}\nshutdown_timeout_s: 0", "shutdown_timeout_s must be > 0"),
        ("nodes: {a: {executable: icp_node}}\nextra: 1", "unknown key(s) extra"),
        ("nodes: {a: {executable: icp_node}\n", "cannot read suite file"),
    ],
)
def test_invalid_suite_is_a_clear_error(tmp_path, text, message):
    (tmp_path / "flat.yaml").write_text("rate: 10\n")
    with pytest.raises(SuiteError) as info:
        load_suite(suite_file(tmp_path, text))
    assert message in str(info.value)


def test_cli_reports_an_invalid_suite_with_exit_2_and_no_traceback(tmp_path):
    path = suite_file(tmp_path, "nodes: {a: {executable: no_such_node_exe}}")
    proc = start_process([PYTHON, "-m", "seafuse_ros.cli", "launch", str(path)])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert "invalid suite: nodes.a: executable 'no_such_node_exe' not found on PATH" in out
    assert "Traceback" not in out
    proc = start_process([PYTHON, "-m", "seafuse_ros.cli", "launch", str(tmp_path / "nope.yaml")])
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2 and "suite file not found" in out, out


def test_params_files_overrides_and_remaps_become_ros_arguments(tmp_path):
    (tmp_path / "icp.yaml").write_text(yaml.safe_dump({"icp_aligner": {"ros__parameters": {"a": 1}}}))
    text = """
defaults: {parameters: {node: {diagnostics_period_s: 0.5}}, respawn: true}
nodes:
  icp:
    executable: icp_node
    node_name: odom
    namespace: /boat
    params_files: [icp.yaml, {path: later.yaml, optional: true}]
    parameters: {label: "true", gains: [1.0, 2.0], node.warn_throttle_s: 2}
    remappings: {/lidar/points: /os1/points}
    enclave: /seafuse/icp
  off: {executable: icp_node, enabled: false}
"""
    suite = load_suite(suite_file(tmp_path, text))
    [spec] = suite.nodes
    assert spec.policy.respawn and spec.parameters["node.diagnostics_period_s"] == 0.5
    assert ros_arguments(spec) == [
        "--ros-args",
        *("-r", "__node:=odom", "-r", "__ns:=/boat", "--params-file", str(tmp_path / "icp.yaml")),
        *("-p", "node.diagnostics_period_s:=0.5", "-p", "label:='true'", "-p", "gains:=[1.0, 2.0]"),
        *("-p", "node.warn_throttle_s:=2", "-r", "/lidar/points:=/os1/points", "--enclave", "/seafuse/icp"),
    ]
    assert process_command(spec)[0].endswith("/seafuse_fusion/lib/seafuse_fusion/icp_node")
    assert format_param_value(1.0) == "1.0" and format_param_value("x y") == "x y"


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_suites_load_and_resolve(name):
    suite = load_suite(name)  # a bare name is found in ros_ws/config/
    assert {n.label for n in suite.nodes} == SHIPPED[name]
    for spec in suite.nodes:
        assert process_command(spec)  # every executable is on PATH
    classes, ros_args = single_process_arguments(suite)  # every class imports, names are unique
    assert len(classes) == len(suite.nodes)
    assert all(":" in a for a in ros_args if not a.startswith("-") and not a.endswith(".yaml"))
    assert suite.source.startswith(str(CONFIG))


def test_single_process_nodes_must_share_one_enclave(tmp_path):
    text = """
nodes:
  icp: {class: "seafuse_fusion.nodes.icp_node:IcpNode", enclave: /seafuse/icp}
  recon: {class: "seafuse_recon.nodes.trainer_node:ReconTrainerNode", enclave: /seafuse/recon}
"""
    with pytest.raises(SuiteError, match="share one process and so one enclave"):
        single_process_arguments(load_suite(suite_file(tmp_path, text)))
    same = text.replace("/seafuse/recon", "/seafuse/icp")
    _, ros_args = single_process_arguments(load_suite(suite_file(tmp_path, same)))
    assert ros_args[-2:] == ["--enclave", "/seafuse/icp"]
