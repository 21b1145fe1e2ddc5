"""matcher_node as a subprocess over real DDS: bad input rejected + counted + acked, a valid
camera/ambient pair gives a Homography; replay of tidal_flat data gives status OK with PCK vs GT."""

from __future__ import annotations

import contextlib
import shutil

import numpy as np
import pytest
from sensor_msgs.msg import Image

from seafuse_fusion.matcher.precision import precision_name, resolve_precision
from seafuse_ros.convert import array_to_image, make_header, time_to_ns
from tests.helpers import ROOT, start_process
from tests.node_harness import NodeHarness

TIDAL_BAG = ROOT / "bags" / "data" / "tidal_flat"
# Mean PCK@5% the shipped networks must reach on the first tidal_flat bag frames: 100 on all 30 pairs of the bag
# (docs/matcher.md, correspondence accuracy); identity and SIFT+MAGSAC score 0 here.
REPLAY_MIN_PCK5 = 80.0


@contextlib.contextmanager
def matcher_harness(node, executor):
    """A matcher_node subprocess (diagnostics every 0.2 s) and a harness on its inputs and homography."""
    from seafuse_msgs.msg import Homography

    harness = NodeHarness(
        node, executor, node_name="cross_modal_matcher",
        inputs={"/camera/image_raw": Image, "/lidar/ambient": Image}, outputs={"/matcher/homography": Homography},
    )  # fmt: skip
    proc = start_process([shutil.which("matcher_node"), "--ros-args", "-p", "node.diagnostics_period_s:=0.2"])
    try:
        harness.wait_ready(90.0)
        yield harness
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "Traceback" not in out, out


@pytest.fixture
def matcher(ros_node):
    with matcher_harness(*ros_node) as harness:
        yield harness


def _pck5(H_pred, H_gt, size0, size1):
    from seafuse_fusion.matcher.geometry import pck

    return pck(H_pred, H_gt, size0=size0, size1=size1)["pck5"]


def _sim_pair():
    from seafuse_fusion.matcher.sim_pairs import tidal_flat_pairs

    return tidal_flat_pairs(1, seed=7, gaps_deg=(0.0,))[0]


def test_bad_input_rejected_counted_and_valid_pair_matched(matcher):
    h, hom_out = matcher, matcher.received["/matcher/homography"]
    t = 1_000_000_000
    wrong_enc = array_to_image(np.zeros((8, 8), np.float32) + 1, encoding="32FC1", header=make_header(t + 1, "lidar"))
    saturated = array_to_image(
        np.full((64, 64), 65535, np.uint16), encoding="mono16", header=make_header(t + 2, "lidar")
    )
    empty = array_to_image(np.zeros((64, 64), np.uint16), encoding="mono16", header=make_header(t + 3, "lidar"))
    short = array_to_image(np.ones((64, 64), np.uint16), encoding="mono16", header=make_header(t + 4, "lidar"))
    short.data = bytes(short.data)[:-10]  # size mismatch: height * step != len(data)
    for msg in (wrong_enc, saturated, empty, short):
        assert h.send("/lidar/ambient", msg).accepted is False
    assert not hom_out
    for reason in ("wrong_encoding", "saturated", "empty", "size_mismatch"):
        assert h.counter(f"in /lidar/ambient rejected.{reason}", "1"), h.diag

    pair = _sim_pair()
    stamp = t + 1_000_000_000
    cam_msg = array_to_image(pair.image0, encoding="rgb8", header=make_header(stamp, "camera_optical"))
    amb_msg = array_to_image(pair.image1, encoding="mono16", header=make_header(stamp + 2_000_000, "lidar"))
    assert h.send("/camera/image_raw", cam_msg).accepted
    assert h.send("/lidar/ambient", amb_msg, timeout_s=120.0).accepted
    hom = h.output_at("/matcher/homography", time_to_ns(cam_msg.header.stamp), timeout_s=10.0)
    assert (hom.header.stamp.sec, hom.header.stamp.nanosec) == (cam_msg.header.stamp.sec, cam_msg.header.stamp.nanosec)
    assert hom.status in (hom.STATUS_OK, hom.STATUS_TOO_FEW_MATCHES, hom.STATUS_DEGENERATE)
    assert hom.num_inliers <= hom.num_matches
    if hom.num_matches == 0:  # a dense-search fit: no point matches, so no reprojection error
        assert hom.status == hom.STATUS_OK and np.isnan(hom.reprojection_rmse_px)
    else:
        assert np.isfinite(hom.reprojection_rmse_px)
    assert np.all(np.isfinite(hom.h))


def _bag_pairs(limit: int):
    """(camera Image, ambient Image, GT H) triples from the shipped tidal_flat bag."""
    from seafuse_bags.bagio import BagReader
    from seafuse_bags.ros.messages import deserialize

    cams, ambs, gts = {}, {}, {}
    with BagReader(TIDAL_BAG) as bag:
        for m in bag.messages(["/camera/image_raw", "/lidar/ambient", "/gt/homography"]):
            msg = deserialize(m.data, m.msgtype)
            key = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            {"/camera/image_raw": cams, "/lidar/ambient": ambs, "/gt/homography": gts}[m.topic][key] = msg
    stamps = sorted(set(cams) & set(gts))
    out = []
    for s in stamps[:limit]:
        amb = min(ambs, key=lambda a: abs(a - s), default=None)
        if amb is not None and abs(amb - s) < 50_000_000:
            out.append((cams[s], ambs[amb], np.array(gts[s].h).reshape(3, 3)))
    return out


@pytest.mark.skipif(not TIDAL_BAG.exists(), reason="shipped tidal_flat bag not present")
def test_tidal_flat_bag_replay_gives_ok_homography(matcher):
    h = matcher
    triples = _bag_pairs(3)
    assert triples, "no camera/ambient/GT triples in the bag"
    scores = []
    for cam_msg, amb_msg, H_gt in triples:
        h.send("/camera/image_raw", cam_msg)
        h.send("/lidar/ambient", amb_msg, timeout_s=120.0)
        hom = h.output_at("/matcher/homography", time_to_ns(cam_msg.header.stamp), timeout_s=10.0)
        assert hom.status == hom.STATUS_OK
        size0, size1 = (cam_msg.width, cam_msg.height), (amb_msg.width, amb_msg.height)
        scores.append(_pck5(np.array(hom.h).reshape(3, 3), H_gt, size0, size1))
    assert np.mean(scores) > REPLAY_MIN_PCK5, scores
    # the first pair is searched (the polished dense peak, with guided matches), the next two start from its fits;
    # waiting for these counters also waits for a /diagnostics message published after the third pair (the
    # tracked pairs can all be done between two diagnostics periods)
    assert h.counter("pairs_searched", "1") and h.counter("pairs_tracked", "2"), h.diag
    # the node default searches every 10 deg densely, then polishes the angle; the tidal_flat camera and
    # ambient views are upright (measured 2 deg)
    assert abs((float(h.diag["last_rotation_deg"]) + 180.0) % 360.0 - 180.0) <= 10.0, h.diag
    assert h.diag["last_source"] == "tracked", h.diag
    stages = dict(part.rsplit(" ", 1) for part in h.diag["last_stage_ms"].split(", "))  # a tracked pair's stages
    assert set(stages) == {"prepare", "polish", "guided"} and all(float(v) >= 0 for v in stages.values()), h.diag
    assert -1.0 <= float(h.diag["last_verify_score"]) <= 1.0, h.diag  # the dense score that chose the fit
    # the 8-DOF stage ran on the searched pair only (full_homography.tracked off): one outcome per pair
    outcomes = {k: int(v) for k, v in h.diag.items() if k.startswith("homography_")}
    assert sum(outcomes.values()) == 3 and outcomes["homography_off"] == 2, outcomes
    projective = abs(hom.h[6]) + abs(hom.h[7]) > 0
    assert h.diag["last_model"] == ("homography" if projective else "similarity"), (h.diag, hom.h)
    # the node process runs on this machine, so `dense.precision: auto` resolves there as it does here
    assert h.diag["dense_precision"] == precision_name(resolve_precision("auto")), h.diag


def test_shipped_parameter_files_give_the_default_and_the_budget_profile():
    """matcher.yaml holds the node default; matcher_budget.yaml layered over it selects the budget profile,
    and a ROS parameter the user sets wins over the profile's value."""
    import yaml

    from seafuse_common.profiles import node_config
    from seafuse_fusion.matcher.matching_config import load_profile
    from seafuse_fusion.nodes.matcher_node import MatcherNodeConfig

    config_dir = ROOT / "ros_ws" / "config"

    def params(name: str) -> dict:
        values = yaml.safe_load((config_dir / name).read_text())["cross_modal_matcher"]["ros__parameters"]
        return {k: v for k, v in values.items() if not k.startswith("node.")}  # the base node's own section

    default = params("matcher.yaml")
    assert set(default) == set(MatcherNodeConfig.USER_PARAMETERS.declared())  # every ROS parameter, nothing else
    assert node_config(MatcherNodeConfig, default) == MatcherNodeConfig()
    budget = node_config(MatcherNodeConfig, {**default, **params("matcher_budget.yaml")})
    assert budget.matching == load_profile("budget") != MatcherNodeConfig().matching
    assert budget.tracking == MatcherNodeConfig().tracking
    mine = node_config(MatcherNodeConfig, {**default, "profile": "budget", "matching.threads": 1})
    assert mine.matching == load_profile("budget", threads=1)


def test_node_profile_parameter_sets_the_profile_and_a_set_parameter_wins():
    """`-p profile:=budget`: the node runs the budget profile and declares no algorithm parameter, a ROS parameter
    the user sets wins over the profile; the pipeline holds the local head only."""
    import rclpy
    from rclpy.parameter import Parameter

    from seafuse_fusion.matcher.matching_config import load_profile
    from seafuse_fusion.nodes.matcher_node import MatcherNode, MatcherNodeConfig
    from seafuse_ros.node import NodeCommonConfig

    context = rclpy.Context()
    rclpy.init(context=context)
    overrides = [Parameter("profile", value="budget"), Parameter("matching.threads", value=1)]
    node = MatcherNode(context=context, parameter_overrides=overrides)
    try:
        assert node.config.matching == load_profile("budget", threads=1)
        assert node.config.matching.max_side == 192 and not node.has_parameter("matching.max_side")
        assert node.get_parameter("matching.threads").value == 1
        assert node.get_parameter("profile").value == "budget"
        rclpy_own = {"use_sim_time", "start_type_description_service"}
        own = {n for n in node._parameters if not n.startswith("node.")} - rclpy_own
        assert own == set(MatcherNodeConfig.USER_PARAMETERS.declared()) and len(own) == 15
        assert len([n for n in node._parameters if n.startswith("node.")]) == len(vars(NodeCommonConfig()))
        assert node.pipeline.net is None and node.pipeline.nets == []
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_panorama_status_is_the_messages():
    from seafuse_fusion.matcher.geometry import FitStatus
    from seafuse_fusion.matcher.publish import PANORAMA_STATUS
    from seafuse_msgs.msg import Homography

    assert PANORAMA_STATUS == Homography.STATUS_PANORAMA
    assert [int(s) for s in FitStatus] == [Homography.STATUS_OK, Homography.STATUS_TOO_FEW_MATCHES,
                                           Homography.STATUS_DEGENERATE, Homography.STATUS_FAILED]  # fmt: skip
