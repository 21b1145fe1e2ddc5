"""Bad-input fuzz suite (issue 9): every node gets malformed messages on every input topic.

For each node: start it as its own process, prime every input topic with one valid message taken
from a shipped bag (re-stamped to now), then send the malformed messages of tests/fuzz_messages.py
one at a time. Each must be answered by a rejecting /seafuse/ack, the node must stay alive,
publish nothing derived from them, count them in /diagnostics and name the reason in a warning.
"""

from __future__ import annotations

import signal
import time
from dataclasses import dataclass

import pytest

from seafuse_bags.bagio import BagReader
from seafuse_bags.ros.messages import deserialize, message_class
from seafuse_ros.convert import ns_to_time
from tests import fuzz_messages as fm
from tests.helpers import ROOT, spin_until, start_process
from tests.node_harness import NodeHarness

BAGS = ROOT / "bags" / "data"


@dataclass
class NodeCase:
    executable: str
    node_name: str
    bag: str
    inputs: dict[str, str]
    """input topic -> kind (image, image16, cloud, radar, camera_info, pose, odom)"""
    derived_outputs: dict[str, str]
    """output topics that may only carry results of valid inputs -> message type"""
    params: tuple[str, ...] = ()
    valid_from: dict[str, str] | None = None
    """input topic -> bag topic whose first message serves as its valid message"""


CASES = [
    NodeCase(
        "icp_node",
        "icp_aligner",
        "harbor",
        {"/lidar/points": "cloud", "/nav/odom": "odom", "/icp/cloud_in": "cloud"},
        {"/icp/odom": "nav_msgs/msg/Odometry", "/icp/registration": "seafuse_msgs/msg/Registration"},
        valid_from={"/icp/cloud_in": "/lidar/points"},
    ),
    NodeCase(
        "matcher_node",
        "cross_modal_matcher",
        "tidal_flat",
        {"/camera/image_raw": "image", "/lidar/ambient": "image16", "/lidar/points": "cloud"},
        {"/matcher/homography": "seafuse_msgs/msg/Homography"},
    ),
    NodeCase(
        "detector_node",
        "bev_detector",
        "harbor",
        {"/camera/image_raw": "image", "/radar/points": "radar"},
        {"/detector/boxes": "seafuse_msgs/msg/BevBoxArray"},
    ),
    NodeCase(
        "recon_trainer",
        "recon_trainer",
        "tidal_flat",
        {
            "/camera/image_raw": "image",
            "/camera/camera_info": "camera_info",
            "/camera/pose": "pose",
        },
        {"/recon/cloud": "sensor_msgs/msg/PointCloud2", "/recon/mesh": "visualization_msgs/msg/Marker"},
        params=("-p", "resume:=false"),  # never continue from a checkpoint another run left in output_dir
    ),
]


def first_messages(bag: str, topics) -> dict[str, object]:
    """First message of each topic in a shipped bag, deserialized."""
    out = {}
    with BagReader(BAGS / bag) as reader:
        for m in reader.messages(list(topics)):
            if m.topic not in out:
                out[m.topic] = deserialize(m.data, m.msgtype)
            if len(out) == len(topics):
                break
    return out


def bad_messages(kind: str, base_ns: int, frame: str):
    if kind in ("image", "image16"):
        return fm.bad_images(base_ns, frame=frame, encoding="mono16" if kind == "image16" else "rgb8")
    if kind in ("cloud", "radar"):
        fields = ("x", "y", "z", "doppler", "rcs") if kind == "radar" else ("x", "y", "z", "intensity")
        cases = fm.bad_clouds(base_ns, frame=frame, fields=fields)
        # An empty radar frame is legitimate (open water): the detector degrades to camera-only.
        return [c for c in cases if not (kind == "radar" and c[0] == "empty")]
    if kind == "camera_info":
        return fm.bad_camera_infos(base_ns, frame=frame)
    return fm.bad_poses(base_ns, frame=frame, kind=kind)


def fuzz_harness(node, executor, case: NodeCase) -> tuple[NodeHarness, dict]:
    """The harness for `case` and one valid message per input topic (from the case's bag)."""
    sources = {t: (case.valid_from or {}).get(t, t) for t in case.inputs}
    from_bag = first_messages(case.bag, set(sources.values()))
    valid = {t: from_bag[src] for t, src in sources.items()}
    outputs = {topic: message_class(msgtype) for topic, msgtype in case.derived_outputs.items()}
    inputs = {topic: type(msg) for topic, msg in valid.items()}
    return NodeHarness(node, executor, node_name=case.node_name, inputs=inputs, outputs=outputs), valid


def output_counts(harness: NodeHarness) -> dict[str, int]:
    return {topic: len(msgs) for topic, msgs in harness.received.items()}


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.executable)
def test_node_survives_and_counts_malformed_input(ros_node, case):
    node, executor = ros_node
    harness, valid = fuzz_harness(node, executor, case)
    proc = start_process([case.executable, "--ros-args", "-p", "node.diagnostics_period_s:=0.3", *case.params])
    try:
        assert spin_until(executor, harness.matched, 90.0), "node did not subscribe to its inputs"
        base_ns = time.time_ns() - 5 * fm.NS
        frames = {}
        for topic, msg in valid.items():
            msg.header.stamp = ns_to_time(base_ns)
            frames[topic] = msg.header.frame_id
            # Best-effort readers may miss the very first sample right after matching: resend until
            # handled (a duplicate that arrives too is rejected by the stamp guard, also an ack).
            assert any(harness.send_expecting(topic, msg, reject=False, timeout_s=5.0) for _ in range(12)), (
                f"valid {topic} not acked"
            )
        time.sleep(1.0)
        spin_until(executor, lambda: False, 1.0)
        outputs_before = output_counts(harness)
        sent, unanswered = 0, []
        for topic, kind in case.inputs.items():
            for reason, msg in bad_messages(kind, base_ns, frames[topic]):
                sent += 1
                if not harness.send_expecting(topic, msg, reject=True):
                    unanswered.append(f"{topic}:{reason}")
        huge = fm.huge_image(base_ns, frame=frames.get("/camera/image_raw", "camera_optical"))
        if "/camera/image_raw" in case.inputs:
            harness.pubs["/camera/image_raw"].publish(huge)
        spin_until(executor, lambda: False, 3.0)
        assert proc.poll() is None, "node died on malformed input"
        assert not unanswered, f"{len(unanswered)}/{sent} malformed messages not rejected: {unanswered}"
        assert output_counts(harness) == outputs_before, "node published outputs derived from malformed input"
        total = lambda: sum(int(v) for k, v in harness.diag.items() if k.endswith(" rejected"))  # noqa: E731
        assert spin_until(executor, lambda: total() >= sent, 10.0), harness.diag
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out[-3000:]
    assert "rejected message on" in out
