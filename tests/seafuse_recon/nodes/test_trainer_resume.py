"""Fault test: the trainer started by `seafuse launch` (respawn on) trains on the first part of the
shipped tidal_flat bag (lockstep), writes periodic checkpoints, is SIGKILLed, respawned by the
launcher, resumes from its last checkpoint (no step lost: lockstep training is idle at the kill)
and keeps training on the rest of the bag."""

from __future__ import annotations

import os
import re
import signal
import threading
import time

import pytest
import torch
import yaml
from diagnostic_msgs.msg import DiagnosticArray

from seafuse_msgs.msg import ProcessedAck, ReconStatus
from seafuse_ros.node import ACK_QOS
from tests.helpers import spin_until
from tests.seafuse_recon.nodes.test_trainer_node import BAG, SMALL, scene_aabb
from tests.seafuse_ros.test_launch import LaunchProcess, process_gone

TOPICS = ["/camera/image_raw", "/camera/camera_info", "/gt/camera/pose"]
FIRST_PART_IMAGES = 14  # of 30: the kill comes mid-bag, the rest is played after the respawn


# A node name and output frame of its own: another session's trainer that happens to share the
# ROS domain on this machine cannot be mistaken for this one.
NAME = f"recon_resume_{os.getpid()}"


def diag_values(msg: DiagnosticArray) -> list[dict[str, str]]:
    return [{kv.key: kv.value for kv in s.values} for s in msg.status if s.hardware_id == NAME]


def play(context, *, start_offset_s: float = 0.0):
    """Lockstep replay of BAG into the trainer in a thread; returns (player, thread, result)."""
    from seafuse_bags.ros.player import BagPlayer

    player = BagPlayer(BAG, lockstep=True, lockstep_nodes=(f"/{NAME}",), topics=TOPICS, context=context,
                       start_offset_s=start_offset_s, discovery_timeout_s=60.0, ack_timeout_s=60.0)  # fmt: skip
    result: dict = {}
    thread = threading.Thread(target=lambda: result.setdefault("stats", player.run()), daemon=True)
    thread.start()
    return player, thread, result


def checkpoint_step(path) -> int | None:
    return int(torch.load(path, weights_only=True)["step"]) if path.is_file() else None


def wait_settled(executor, status: list, ckpt, *, quiet_s: float = 2.0, timeout_s: float = 60.0) -> int:
    """The step count once it has not changed for `quiet_s` and the checkpoint file holds it."""
    deadline = time.monotonic() + timeout_s
    last, since = None, time.monotonic()
    while time.monotonic() < deadline:
        spin_until(executor, lambda: False, 0.2)
        now = status[-1].iteration if status else None
        if now != last:
            last, since = now, time.monotonic()
        elif now and time.monotonic() - since >= quiet_s and checkpoint_step(ckpt) == now:
            return now
    raise AssertionError(f"training did not settle: status {last}, checkpoint {checkpoint_step(ckpt)}")


@pytest.mark.skipif(not (BAG / "metadata.yaml").is_file(), reason="shipped tidal_flat bag missing")
def test_sigkilled_trainer_is_respawned_and_resumes_from_its_checkpoint(ros_node, tmp_path):
    import rclpy

    node, executor = ros_node
    status: list[ReconStatus] = []
    diags: list[dict[str, str]] = []
    image_acks: list[int] = []
    node.create_subscription(
        ReconStatus, "/recon/status", lambda m: status.append(m) if m.header.frame_id == NAME else None, 50
    )
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda m: diags.extend(diag_values(m)), 50)
    node.create_subscription(
        ProcessedAck,
        "/seafuse/ack",
        lambda a: (
            image_acks.append(a.header.stamp.sec * 10**9 + a.header.stamp.nanosec)
            if a.topic == "/camera/image_raw" and a.node == f"/{NAME}"
            else None
        ),
        ACK_QOS,
    )
    out_dir = tmp_path / "recon_out"
    params = {**SMALL, "steps_per_keyframe": 3, "pose_topic": "/gt/camera/pose", "aabb": yaml.safe_load(scene_aabb()),
              "checkpoint_period_s": 1.0, "resume": True, "output_dir": str(out_dir), "status_period_s": 0.5,
              "preview_period_s": 60.0, "export_period_s": 60.0, "node.diagnostics_period_s": 0.5,
              "frame_id": NAME}  # fmt: skip
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"suite": "resume", "shutdown_timeout_s": 10.0, "nodes": {
        "recon": {"executable": "recon_trainer", "node_name": NAME, "parameters": params, "respawn": True,
                  "respawn_delay": 0.5}}}))  # fmt: skip
    ckpt = out_dir / "checkpoint.pt"
    launch = LaunchProcess(str(suite))
    new_pid = None
    try:
        assert spin_until(executor, lambda: bool(status), 90.0), launch.output
        first_pid = launch.pid_of("recon")
        # Part 1: the first FIRST_PART_IMAGES camera frames, training 3 steps per keyframe.
        player, thread, _ = play(node.context)
        assert spin_until(executor, lambda: len(image_acks) >= FIRST_PART_IMAGES, 120.0), launch.output
        player.stop()
        assert spin_until(executor, lambda: not thread.is_alive(), 60.0)
        last_image_ns = max(image_acks)
        # Lockstep training stops with the player (the last pose may still have completed a keyframe):
        # wait until the step count has settled and the periodic checkpoint holds that step.
        trained = wait_settled(executor, status, ckpt)
        assert trained > 0, launch.output[-3000:]
        assert not (out_dir / "checkpoint.pt.refused").exists()

        os.kill(first_pid, signal.SIGKILL)
        new_pid = launch.pid_of("recon", nth=2)
        assert new_pid != first_pid and "recon ended unexpectedly (killed by SIGKILL); respawn 1/" in launch.output
        resumed = lambda: any("resumed_from_step" in d for d in diags)  # noqa: E731
        assert spin_until(executor, resumed, 90.0), launch.output[-3000:]
        step = int(next(d for d in diags if "resumed_from_step" in d)["resumed_from_step"])
        assert step == trained, (step, trained)  # nothing trained after the last checkpoint was lost
        launch.wait_for(rf"resumed from .*checkpoint\.pt: step {trained}\b", 30.0)

        # Part 2: the rest of the bag, from a fresh participant (the test's one still knows the dead process).
        n_status = len(status)
        context = rclpy.Context()
        rclpy.init(context=context)
        try:
            _, thread2, result2 = play(context, start_offset_s=last_image_ns / 1e9 + 0.01)
            assert spin_until(executor, lambda: not thread2.is_alive(), 180.0), launch.output[-3000:]
        finally:
            rclpy.try_shutdown(context=context)
        assert result2["stats"].acks_missing == 0 and result2["stats"].sent > 0, result2["stats"]
        later = lambda: any(s.iteration > trained for s in status[n_status:])  # noqa: E731
        assert spin_until(executor, later, 30.0), ([s.iteration for s in status[n_status:]], launch.output[-3000:])
        after = status[n_status:]
        assert all(s.iteration >= trained for s in after), ([s.iteration for s in after], launch.output[-6000:])
        assert spin_until(executor, lambda: checkpoint_step(ckpt) > trained, 30.0)
    finally:
        code = launch.stop(signal.SIGINT)
    out = launch.output
    assert code == 0, out[-3000:]
    assert re.search(r"recon +ok +respawns=1 stopped, exit code 0", out), out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    assert new_pid is not None and process_gone(new_pid)
    assert not [p.name for p in out_dir.iterdir() if p.name.endswith(".tmp")]
