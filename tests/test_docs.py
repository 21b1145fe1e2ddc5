"""docs/parameters.md is generated from the nodes' config dataclasses and must be current."""

import subprocess
import sys


def test_parameter_docs_are_current():
    res = subprocess.run(
        [sys.executable, "-m", "seafuse_ros.docgen", "--check"], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0, res.stderr


def test_parameter_docs_cover_every_node():
    from seafuse_ros.docgen import nodes, render

    text = render()
    assert set(nodes()) == {"recon_trainer", "cross_modal_matcher", "bev_detector", "icp_aligner", "sensor_tf"}
    for node_name in nodes():
        assert f"## `{node_name}`" in text
    assert "`node.stamp_guard`" in text
