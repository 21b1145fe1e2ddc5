"""Replay regression: the shipped bags through the whole suite in lockstep.

Thresholds on every node's end-to-end output metric (recorded outputs vs the bag's ground truth,
the same evaluation as `seafuse demo`), and two replays of the same bag must produce identical
output messages (content hashes of the decoded messages).
"""

from __future__ import annotations

import pytest

from seafuse_bags.rig import configure_for_rig
from seafuse_bags.ros.replay import replay_through_suite
from seafuse_fusion.suite.demo import LOCKSTEP_LABELS, NODE_NAMES, OUTPUT_REGEX
from seafuse_fusion.suite.fingerprint import bag_fingerprint
from seafuse_fusion.suite.report import evaluate_scene
from seafuse_ros.launcher import load_suite
from tests.helpers import ROOT

BAGS = ROOT / "bags" / "data"
# Periodic (wall-clock timed) outputs cannot be compared message by message.
NONDETERMINISTIC = ("/recon/",)


def replay(scene, tmp_path, name, labels):
    suite = load_suite(ROOT / "ros_ws" / "config" / "suite_demo.yaml").select(labels)
    configure_for_rig(suite, BAGS / scene)  # survey area and LiDAR extrinsic, as the demo does
    result = replay_through_suite(
        BAGS / scene,
        suite,
        tmp_path / name,
        record_regex=OUTPUT_REGEX,
        lockstep=True,
        lockstep_nodes=tuple(NODE_NAMES[label] for label in labels if label in LOCKSTEP_LABELS),
        settle_s=20.0 if "recon" in labels else 2.0,
        log_dir=tmp_path / f"{name}_logs",
    )
    assert result.launcher_exit == 0, result.log[-8000:]
    assert result.play.acks_missing == 0, result.play.missing
    return result


@pytest.fixture(scope="module")
def harbor_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("harbor")
    labels = ["tf", "detector", "icp", "matcher"]
    return tmp, [replay("harbor", tmp, f"run{i}", labels) for i in range(2)]


def test_harbor_replay_is_deterministic(harbor_runs):
    _, (first, second) = harbor_runs
    a = bag_fingerprint(first.output_bag, exclude_prefixes=NONDETERMINISTIC)
    b = bag_fingerprint(second.output_bag, exclude_prefixes=NONDETERMINISTIC)
    assert {"/detector/boxes", "/icp/odom", "/matcher/homography"} <= set(a)
    assert a == b, _differences(a, b)


def test_harbor_replay_speaks_tf_and_vision_msgs(harbor_runs):
    """/tf_static from the sensor tf node alone (the bag's sensors.yaml), /tf from the ICP node alone
    (map -> odom -> base_link), Detection3DArray beside the boxes; read back by the mcap library's own
    ROS 2 decoder from the schemas in the recording, not by our typestore."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from seafuse_common.sensors import sensor_frames

    _, (first, _) = harbor_runs
    assert first.publishers["/tf_static"] == ["/sensor_tf"] and first.publishers["/tf"] == ["/icp_aligner"]
    decoded: dict[str, list] = {}
    for path in sorted(first.output_bag.glob("*.mcap")):
        with path.open("rb") as f:
            for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/tf", "/tf_static", "/detector/detections", "/detector/boxes"]
            ):
                decoded.setdefault(channel.topic, []).append(msg)
    static = {t.child_frame_id: t for t in decoded["/tf_static"][0].transforms}
    assert sorted(static) == sorted(sensor_frames(BAGS / "harbor" / "sensors.yaml"))
    assert {t.header.frame_id for t in static.values()} == {"base_link"}
    pairs = {(t.header.frame_id, t.child_frame_id) for m in decoded["/tf"] for t in m.transforms}
    assert pairs == {("map", "odom"), ("odom", "base_link")}
    assert len(decoded["/detector/detections"]) == len(decoded["/detector/boxes"])
    for suite in ("usv", "astyx"):
        assert_view_names_exist(suite, BAGS / "harbor", first.output_bag, nodes_not_run=("recon",))
    for dets, boxes in zip(decoded["/detector/detections"], decoded["/detector/boxes"]):
        assert [d.results[0].hypothesis.class_id for d in dets.detections] == [b.label for b in boxes.boxes]
        assert all(abs(d.bbox.center.position.x - b.center.x) < 1e-6 for d, b in zip(dets.detections, boxes.boxes))


def view_names(suite: str) -> tuple[set[str], set[str]]:
    """(topics, frames) named by the suite's RViz config and Foxglove layout in ros_ws/config/views/."""
    import json

    import yaml

    views = ROOT / "ros_ws" / "config" / "views"
    rviz = yaml.safe_load((views / f"suite_{suite}.rviz").read_text())["Visualization Manager"]
    topics = {d["Topic"]["Value"] for d in rviz["Displays"] if "Topic" in d}
    frames = {rviz["Global Options"]["Fixed Frame"], rviz["Views"]["Current"]["Target Frame"]}
    for panel in json.loads((views / f"suite_{suite}.foxglove.json").read_text())["configById"].values():
        topics |= set(panel.get("topics", {})) | {panel[k] for k in ("topicPath",) if k in panel}
        topics |= {panel["imageMode"]["imageTopic"]} if "imageMode" in panel else set()
        frames |= {panel[k] for k in ("followTf",) if k in panel}
        frames |= {layer["frameId"] for layer in panel.get("layers", {}).values() if "frameId" in layer}
        frames |= {key.removeprefix("frame:") for key in panel.get("transforms", {})}
    return topics, frames


def assert_view_names_exist(suite: str, input_bag, output_bag, *, nodes_not_run: tuple[str, ...] = ()) -> None:
    """Every topic a view shows is in the replay's input or recorded output bag, and every frame it
    names is in the recorded tf tree (/tf_static and /tf); topics of nodes_not_run (e.g. 'recon') are
    left to the replay that runs them."""
    from seafuse_bags.bagio import BagReader
    from seafuse_fusion.suite.outputs import read_topics

    topics, frames = view_names(suite)
    topics = {t for t in topics if not t.startswith(tuple(f"/{n}/" for n in nodes_not_run))}
    present = {"/diagnostics"}  # every node publishes it; the recording leaves it out
    for bag in (input_bag, output_bag):
        with BagReader(bag) as reader:
            present |= set(reader.topics)
    tf = read_topics(output_bag, ["/tf", "/tf_static"])
    tree = {
        name
        for msgs in tf.values()
        for m in msgs
        for t in m.transforms
        for name in (t.header.frame_id, t.child_frame_id)
    }
    assert topics <= present, (suite, sorted(topics - present))
    assert frames <= tree, (suite, sorted(frames - tree))


def _differences(a: dict[str, list[str]], b: dict[str, list[str]]) -> dict[str, str]:
    """Per differing topic: message counts and the first index whose hashes differ."""
    out = {}
    for topic in sorted(set(a) | set(b)):
        x, y = a.get(topic, []), b.get(topic, [])
        if x != y:
            first = next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), min(len(x), len(y)))
            out[topic] = f"{len(x)} vs {len(y)} messages, first difference at {first}"
    return out


def test_harbor_outputs_meet_thresholds(harbor_runs):
    tmp, (first, _) = harbor_runs
    results = evaluate_scene("harbor", BAGS / "harbor", first.output_bag, tmp / "figs")
    det, icp, match = (results[k]["metrics"] for k in ("detector", "icp", "matcher"))
    assert det["frames"] >= 30
    # Measured on this replay (lockstep: the same every run): detector mAP_BEV@0.5 32.6 % from the node's
    # published boxes, ICP ATE 1.14 m and drift 4.1 % of the 19.6 m path; asserted ~20 % off. The matcher's
    # correspondences (the camera projected at the LiDAR scan's range): 100 % of the 8184 scorable ones within 1 px,
    # 204.6 correct a pair (worst 155) over the 40 pairs.
    assert det["map_bev50"] >= 27.0, det
    assert match["scored_pairs"] >= 30 and match["precision3"] >= 98.0, match
    assert match["correct_per_pair"] >= 160.0, match
    assert icp["frames"] >= 30
    assert icp["ate_rmse_m"] < 1.4 and icp["drift_pct"] < 5.0, icp


def test_tidal_flat_replay_all_nodes(tmp_path):
    result = replay("tidal_flat", tmp_path, "run", ["tf", "icp", "matcher", "recon"])
    for suite in ("uav", "rov", "usv"):
        assert_view_names_exist(suite, BAGS / "tidal_flat", result.output_bag, nodes_not_run=("detector",))
    results = evaluate_scene("tidal_flat", BAGS / "tidal_flat", result.output_bag, tmp_path / "figs")
    match, recon, icp = (results[k]["metrics"] for k in ("matcher", "recon", "icp"))
    # Measured on this replay: matcher PCK@1 / @5 83.6 / 100 % on 30 pairs; ICP ATE 0.93 m (45 m without the
    # rig extrinsic), drift 0.94 %; the trainer, timed by the wall clock, 34 reports and 15.3 dB held out
    # on a loaded machine (an untrained field renders about 12 dB).
    assert match["pairs"] >= 20
    assert match["pck1"] >= 70.0 and match["pck5"] >= 95.0, match
    assert recon["reports"] >= 20 and recon["heldout_psnr"] >= 13.0, recon
    assert icp["frames"] >= 20
    assert icp["ate_rmse_m"] < 1.15 and icp["drift_pct"] < 1.2, icp
