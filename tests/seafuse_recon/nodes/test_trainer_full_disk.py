"""Full disk (issue 39) on a running trainer: output_dir on a small tmpfs, a checkpoint written, the
disk filled. /recon/save_checkpoint and /recon/export then fail, checkpoint.pt stays byte-identical
and loadable, /recon/status.faults and a WARN on /diagnostics name the failures, and the worker keeps
training; once the space is freed the next save and export clear both. Needs root (or
CAP_SYS_ADMIN) to mount the tmpfs; skips with the reason otherwise."""

from __future__ import annotations

import os
import threading

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from std_srvs.srv import Trigger

from seafuse_msgs.msg import ProcessedAck, ReconStatus
from seafuse_recon.checkpoint import load_trainer, read_checkpoint
from seafuse_ros.node import ACK_QOS
from tests.helpers import spin_until, start_process, tmpfs
from tests.seafuse_bags.test_full_disk import _fill
from tests.seafuse_recon.nodes.test_trainer_node import BAG, SMALL, node_args, scene_aabb, stop

NAME = f"recon_full_disk_{os.getpid()}"
"""Node name, frame and service namespace of its own: another trainer on this ROS domain is not this one."""
IMAGES = 6
"""Camera frames played into the trainer before the test; the worker then trains on them continuously."""


@pytest.fixture
def disk(tmp_path):
    """A 24 MiB tmpfs (room for a checkpoint and its temporary) on tmp_path/disk, unmounted afterwards."""
    with tmpfs(tmp_path / "disk", 24) as mount_point:
        yield mount_point


def call(executor, client, timeout_s: float = 30.0) -> Trigger.Response:
    future = client.call_async(Trigger.Request())
    assert spin_until(executor, future.done, timeout_s), f"{client.srv_name} did not answer"
    return future.result()


def feed(node, executor, acks: list) -> None:
    """Lockstep replay of the bag's first IMAGES camera frames into the trainer."""
    from seafuse_bags.ros.player import BagPlayer

    player = BagPlayer(BAG, lockstep=True, lockstep_nodes=(f"/{NAME}",), context=node.context,
                       topics=["/camera/image_raw", "/camera/camera_info", "/gt/camera/pose"],
                       discovery_timeout_s=30.0, ack_timeout_s=30.0)  # fmt: skip
    thread = threading.Thread(target=player.run, daemon=True)
    thread.start()
    assert spin_until(executor, lambda: len(acks) >= IMAGES, 60.0), "the trainer did not take the frames"
    player.stop()
    assert spin_until(executor, lambda: not thread.is_alive(), 30.0)


@pytest.mark.skipif(not (BAG / "metadata.yaml").is_file(), reason="shipped tidal_flat bag missing")
def test_a_full_disk_keeps_the_checkpoint_reports_the_fault_and_training_goes_on(ros_node, disk):
    node, executor = ros_node
    status: list[ReconStatus] = []
    diags: list = []
    acks: list[ProcessedAck] = []
    node.create_subscription(
        ReconStatus, "/recon/status", lambda m: status.append(m) if m.header.frame_id == NAME else None, 50
    )
    node.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: diags.extend(s for s in m.status if s.hardware_id == NAME), 50
    )
    node.create_subscription(
        ProcessedAck,
        "/seafuse/ack",
        lambda a: acks.append(a) if a.node == f"/{NAME}" and a.topic == "/camera/image_raw" else None,
        ACK_QOS,
    )
    save = node.create_client(Trigger, f"/{NAME}/save_checkpoint")
    export = node.create_client(Trigger, f"/{NAME}/export")
    out_dir = disk / "recon"
    out_dir.mkdir()
    # No periodic checkpoint (one of its own could land between the fill and the calls); stale-input
    # thresholds past the test's length, so the level says only what the disk does.
    params = {**SMALL, "pose_topic": "/gt/camera/pose", "aabb": yaml.safe_load(scene_aabb()), "output_dir": str(out_dir),
              "checkpoint_period_s": 600.0, "resume": False, "status_period_s": 0.2, "preview_period_s": 600.0,
              "export_period_s": 600.0, "node.diagnostics_period_s": 0.2, "node.stale_warn_s": 600.0,
              "node.stale_error_s": 1200.0, "frame_id": NAME}  # fmt: skip
    remap = ["-r", f"__node:={NAME}", "-r", f"/recon/save_checkpoint:=/{NAME}/save_checkpoint",
             "-r", f"/recon/export:=/{NAME}/export"]  # fmt: skip
    proc = start_process(node_args(params) + remap)
    ckpt = out_dir / "checkpoint.pt"
    try:
        assert spin_until(executor, lambda: bool(status) and save.service_is_ready(), 60.0), "trainer did not start"
        feed(node, executor, acks)
        assert spin_until(executor, lambda: status[-1].iteration > 0, 30.0), "no training"
        first = call(executor, save)
        assert first.success, first.message
        before, saved_step = ckpt.read_bytes(), read_checkpoint(ckpt)["step"]
        assert call(executor, export).success

        _fill(disk / "filler")
        trained = status[-1].iteration
        failed = call(executor, save)
        assert not failed.success and "No space left on device" in failed.message, failed.message
        assert ckpt.read_bytes() == before
        assert load_trainer(ckpt)[0].step_count == saved_step  # loadable, and still the first save
        assert sorted(p.name for p in out_dir.iterdir()) == ["checkpoint.pt", "cloud.ply", "mesh.ply"]  # no temporary
        failed_export = call(executor, export)
        assert not failed_export.success, failed_export.message

        n = len(status)
        reported = lambda: [f for s in status[n:] for f in s.faults]  # noqa: E731
        assert spin_until(executor, lambda: len(reported()) >= 2, 10.0), [s.faults for s in status[n:]]
        faults = status[-1].faults
        assert len(faults) == 2 and faults[0].startswith("checkpoint: checkpoint not written"), faults
        assert failed.message in faults[0] and faults[1].startswith("export: export not written"), faults
        assert failed_export.message in faults[1], (failed_export.message, faults)
        m = len(diags)
        assert spin_until(executor, lambda: len(diags) > m + 1, 10.0)
        assert diags[-1].level == b"\x01" and "checkpoint not written" in diags[-1].message, diags[-1]
        values = {kv.key: kv.value for kv in diags[-1].values}
        assert values["checkpoint_error"] == failed.message, values
        # Training goes on on the full disk.
        assert spin_until(executor, lambda: status[-1].iteration > trained + 5, 20.0), (trained, status[-1])

        (disk / "filler").unlink()
        again = call(executor, save)
        assert again.success, again.message
        assert call(executor, export).success
        n, m = len(status), len(diags)
        assert spin_until(executor, lambda: len(status) > n + 1 and len(diags) > m + 1, 10.0)
        assert list(status[-1].faults) == [], status[-1].faults
        assert diags[-1].level == b"\x00" and diags[-1].message == "ok", diags[-1]
        assert read_checkpoint(ckpt)["step"] > trained
    finally:
        stop(proc)
