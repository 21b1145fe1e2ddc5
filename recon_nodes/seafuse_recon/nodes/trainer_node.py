"""Incremental NeRF/SDF reconstruction trainer node.

Subscribes the camera image + CameraInfo, a pose (PoseStamped or Odometry), LiDAR points and
(optionally) the ambient image; associates them by stamp, keeps keyframes in a bounded buffer and
trains the hash-grid field either in a worker thread (continuous) or `steps_per_keyframe` steps in
the callback (lockstep-deterministic). Publishes /recon/status, a held-out preview, the surface
cloud and the mesh; services /recon/save_checkpoint and /recon/export write into output_dir.
Every `checkpoint_period_s` it writes output_dir/checkpoint.pt atomically; on start (`resume`) it
continues from a compatible checkpoint there (seafuse_recon.autosave), so a respawn after a crash
loses at most one checkpoint period of training.
"""

from __future__ import annotations

import os
import resource
import sys
import threading
import time
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Odometry
from rclpy._rclpy_pybind11 import RCLError
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker

from seafuse_common.diagnostics import WARN
from seafuse_common.paths import config_file, confined_path
from seafuse_common.sensors import lidar_beams, sensor_to_sensor
from seafuse_msgs.msg import ReconStatus
from seafuse_recon.autosave import SessionCheckpointer
from seafuse_recon.export import write_cloud_ply, write_mesh_ply
from seafuse_recon.exporter import ExportCancelledError, extract_mesh, surface_cloud
from seafuse_recon.nodes.background import BackgroundJob
from seafuse_recon.nodes.trainer_config import TrainerNodeConfig
from seafuse_recon.session import ReconSession
from seafuse_ros.convert import (
    ConversionError,
    array_to_image,
    array_to_pointcloud2,
    camera_info_to_intrinsics,
    image_to_array,
    make_header,
    pointcloud2_to_array,
    pose_to_matrix,
    time_to_ns,
    to_rgb,
    xyz_array,
    xyz_to_cloud_array,
)
from seafuse_ros.node import SeaFuseNode, run_node

COLOR_ENCODINGS = ("rgb8", "bgr8", "rgba8", "bgra8", "mono8", "8UC3", "8UC1")


def safe_output_path(output_dir: str, name: str) -> Path:
    """output_dir / name, refusing anything that resolves outside output_dir (PathEscapeError)."""
    return confined_path(output_dir, name)


def rss_bytes() -> int:
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * resource.getpagesize()
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


class ReconTrainerNode(SeaFuseNode):
    NODE_NAME = "recon_trainer"
    CONFIG = TrainerNodeConfig

    def __init__(self) -> None:
        super().__init__(self.NODE_NAME, config_cls=self.CONFIG)
        cfg: TrainerNodeConfig = self.config
        import torch

        torch.set_num_threads(cfg.recon.threads)
        t_cl, beams = None, None
        if cfg.sensors_file:
            t_cl = sensor_to_sensor(config_file(cfg.sensors_file), source="lidar", target="camera")
            beams = lidar_beams(config_file(cfg.sensors_file))
            self.get_logger().info(
                f"lidar -> camera_optical from {cfg.sensors_file}:\n{np.array2string(t_cl, precision=4)}\n"
                f"LiDAR beams: {beams or 'none (a ray without a return is not taken as free space)'}"
            )
        aabb = np.asarray(cfg.aabb, dtype=np.float64).reshape(2, 3) if cfg.aabb else None
        self.session = ReconSession(cfg.recon, tolerance_s=cfg.stamp_tolerance_s, init_keyframes=cfg.init_keyframes,
                                    t_cam_lidar=t_cl, lidar_beams=beams, aabb=aabb,
                                    pending_timeout_s=cfg.pending_timeout_s)  # fmt: skip
        qos = qos_profile_sensor_data
        self.create_subscription(Image, cfg.image_topic, self.on_image, qos)
        self.create_subscription(CameraInfo, cfg.camera_info_topic, self.on_camera_info, qos)
        pose_type = Odometry if cfg.pose_is_odometry else PoseStamped
        self.create_subscription(pose_type, cfg.pose_topic, self.on_pose, qos)
        if t_cl is not None:
            self.create_subscription(PointCloud2, cfg.lidar_topic, self.on_lidar, qos)
        self.status_pub = self.create_publisher(ReconStatus, "/recon/status", 10)
        self.preview_pub = self.create_publisher(Image, "/recon/preview/image", 2)
        self.depth_pub = self.create_publisher(Image, "/recon/preview/depth", 2)
        self.cloud_pub = self.create_publisher(PointCloud2, "/recon/cloud", 2)
        self.mesh_pub = self.create_publisher(Marker, "/recon/mesh", 2)
        self.create_service(Trigger, "/recon/save_checkpoint", self.on_save_checkpoint)
        self.create_service(Trigger, "/recon/export", self.on_export)
        self.create_timer(cfg.status_period_s, self.publish_status)
        self.create_timer(cfg.preview_period_s, self.publish_preview)
        self.create_timer(cfg.export_period_s, self.publish_geometry)
        self.checkpointer = SessionCheckpointer(
            self.session,
            safe_output_path(cfg.output_dir, "checkpoint.pt"),
            capacity=cfg.recon.frames.max_keyframes + 1,
            aabb=aabb,
        )
        self._discard_reported = False
        self._resume()
        self._checkpoint_job = BackgroundJob(self.write_checkpoint, name="recon_checkpoint")
        if cfg.checkpoint_period_s > 0:
            self.create_timer(cfg.checkpoint_period_s, self.checkpoint_tick)
        self._last_rays = (time.monotonic(), 0)
        self._closing = threading.Event()
        """Set by close(): the worker stops after its step, a running export at its next step."""
        self._worker = None
        self._export_job = BackgroundJob(self._export_geometry, name="recon_export")
        self._preview_job = BackgroundJob(self._render_preview, name="recon_preview")
        if cfg.steps_per_keyframe == 0:
            self._worker = threading.Thread(target=self._train_loop, name="recon_worker", daemon=True)
            self._worker.start()

    # -- inputs ------------------------------------------------------------------------------
    def on_pose(self, msg) -> None:
        topic = self.config.pose_topic
        stamp = time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        try:
            c2w = pose_to_matrix(msg.pose.pose if isinstance(msg, Odometry) else msg.pose)
        except ConversionError as exc:
            return self.reject(topic, "bad_pose", str(exc), stamp_ns=stamp)
        self.session.add_pose(stamp, c2w)
        self._resolve(self.session.process_pending())
        self.diag.accepted(topic, 0.0)
        self.ack(topic, stamp)

    def on_camera_info(self, msg: CameraInfo) -> None:
        topic = self.config.camera_info_topic
        stamp = time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        try:
            intr = camera_info_to_intrinsics(msg)
        except ConversionError as exc:
            return self.reject(topic, "bad_camera_info", str(exc), stamp_ns=stamp)
        self.session.add_camera_info(stamp, np.array([intr.fx, intr.fy, intr.cx, intr.cy]), (intr.width, intr.height))
        self._resolve(self.session.process_pending())
        self.diag.accepted(topic, 0.0)
        self.ack(topic, stamp)

    def on_lidar(self, msg: PointCloud2) -> None:
        topic = self.config.lidar_topic
        stamp = time_to_ns(msg.header.stamp)
        self.diag.received(topic)
        try:
            xyz = xyz_array(pointcloud2_to_array(msg))
        except ConversionError as exc:
            return self.reject(topic, "bad_cloud", str(exc), stamp_ns=stamp)
        if len(xyz) == 0:
            return self.reject(topic, "empty_cloud", "no finite points", stamp_ns=stamp)
        self.session.add_lidar(stamp, xyz)
        self._resolve(self.session.process_pending())
        self.diag.accepted(topic, 0.0)
        self.ack(topic, stamp)

    def on_image(self, msg: Image) -> None:
        topic = self.config.image_topic
        stamp = time_to_ns(msg.header.stamp)
        start = time.perf_counter()
        self.diag.received(topic)
        if msg.encoding not in COLOR_ENCODINGS:
            self.session.frames_received += 1
            self.session.frames_rejected += 1
            return self.reject(topic, "wrong_encoding", f"encoding {msg.encoding!r}", stamp_ns=stamp)
        try:
            rgb = np.ascontiguousarray(to_rgb(image_to_array(msg), msg.encoding))
        except ConversionError as exc:
            self.session.frames_received += 1
            self.session.frames_rejected += 1
            return self.reject(topic, "bad_image", str(exc), stamp_ns=stamp)
        if not self.session.check_stamp(stamp):
            self.get_logger().info("image stamps went backwards (looped replay): buffers reset")
            self.diag.set_value("resets", self.session.resets)
        self._resolve(self.session.add_image(stamp, rgb))
        # Queued until its CameraInfo / pose / LiDAR arrive: done with the message as far as the
        # player is concerned; a later rejection is counted in the diagnostics.
        self.diag.accepted(topic, time.perf_counter() - start)
        self.ack(topic, stamp)

    def _resolve(self, resolved) -> None:
        """Count rejected images (already acknowledged) and train on new keyframes in lockstep mode."""
        topic = self.config.image_topic
        for stamp, outcome in resolved:
            if not outcome.accepted:
                self.diag.rejected(topic, outcome.reason)
                warn, suppressed = self._throttle.allow(outcome.reason)
                if warn:
                    more = f" ({suppressed} more since last warning)" if suppressed else ""
                    self.get_logger().warning(f"rejected image at {stamp} ns: {outcome.reason}{more}")
            elif outcome.keyframe and self.config.steps_per_keyframe:
                self.session.train(self.config.steps_per_keyframe)

    # -- training ----------------------------------------------------------------------------
    def _train_loop(self) -> None:
        while not self._closing.is_set():
            if self.session.train(1) == 0:
                time.sleep(0.1)
            elif self.config.worker_pause_s:
                time.sleep(self.config.worker_pause_s)

    def close(self) -> None:
        """Stop training, cancel a running export, write the last checkpoint; logs what took how long
        (the launcher escalates to SIGTERM after the suite's shutdown_timeout_s)."""
        started = time.perf_counter()
        self._closing.set()
        if self._worker is not None:
            self._worker.join(timeout=30.0)
        worker_s = time.perf_counter() - started
        for job in (self._export_job, self._preview_job, self._checkpoint_job):
            job.join(timeout=30.0)
        jobs_s = time.perf_counter() - started - worker_s
        if self.config.checkpoint_period_s > 0:
            self.write_checkpoint()  # a clean shutdown loses nothing
        total_s = time.perf_counter() - started
        self.get_logger().info(
            f"shutdown took {total_s:.2f} s: training step {worker_s:.2f} s, background jobs {jobs_s:.2f} s, "
            f"checkpoint {total_s - worker_s - jobs_s:.2f} s"
        )

    # -- checkpoints -------------------------------------------------------------------------
    def _resume(self) -> None:
        if not self.config.resume:
            if self.checkpointer.path.exists():
                self.get_logger().info(f"resume is off: {self.checkpointer.path} will be overwritten")
            return
        outcome = self.checkpointer.resume()
        if outcome.refused:
            self.get_logger().warning(outcome.message)
            self.diag.set_value("checkpoint_refused", outcome.message)
        else:
            self.get_logger().info(outcome.message)
        if outcome.resumed:
            self.diag.set_value("resumed_from_step", outcome.step)
            self.diag.set_value("resumed_train_s", f"{outcome.train_seconds:.1f}")

    def checkpoint_tick(self) -> None:
        """Timer: write the periodic checkpoint in its own thread. The copy needs the session lock,
        which an export holds for seconds; waiting for it in the executor held back every input,
        and a SIGINT then found spin() inside this callback until the export ended (the shutdown
        overran the launcher's 15 s and got SIGTERM, then SIGKILL, on a loaded 2-core machine)."""
        if not self._checkpoint_job.start():
            self.diag.set_value("checkpoints_skipped_busy", self._checkpoint_job.skipped)

    def write_checkpoint(self, *, force: bool = False):
        """Atomically write output_dir/checkpoint.pt (None when there is nothing new to save)."""
        try:
            saved = self.checkpointer.save(force=force)
        except (OSError, RuntimeError) as exc:  # disk full, directory not writable: keep training
            warn, _ = self._throttle.allow("checkpoint_failed")
            if warn:
                self.get_logger().warning(f"checkpoint not written: {exc}")
            self.diag.set_value("checkpoint_error", str(exc))
            self.diag.set_fault("checkpoint", WARN, f"checkpoint not written (the previous one is kept): {exc}")
            if force:
                raise
            return None
        if saved is not None:
            self.diag.clear_fault("checkpoint")
            self.diag.timing("checkpoint_write", saved.seconds)
            self.diag.set_value("checkpoint_step", saved.step)
            self.diag.set_value("checkpoint_bytes", saved.bytes)
            self.diag.set_value("checkpoints_written", self.checkpointer.written)
        return saved

    # -- outputs -----------------------------------------------------------------------------
    def _stamp_header(self):
        return make_header(self.get_clock().now().nanoseconds, self.config.frame_id)

    def publish_status(self) -> None:
        s = self.session
        trainer = s.trainer
        now = time.monotonic()
        rays = trainer.rays_trained if trainer is not None else 0
        t0, r0 = self._last_rays
        self._last_rays = (now, rays)
        msg = ReconStatus(header=self._stamp_header())
        msg.iteration = trainer.step_count if trainer is not None else 0
        msg.num_keyframes = s.num_keyframes
        msg.frames_received = s.frames_received
        msg.frames_rejected = s.frames_rejected
        msg.rays_per_second = float(max(rays - r0, 0) / max(now - t0, 1e-6))
        last = trainer.last if trainer is not None else None
        msg.train_psnr = float(last.psnr) if last is not None else float("nan")
        msg.heldout_psnr = float(s.last_eval.psnr) if s.last_eval is not None else float("nan")
        msg.heldout_depth_error_m = float(s.last_eval.depth_error_m) if s.last_eval is not None else float("nan")
        if last is not None:
            msg.loss_names = list(last.losses)
            msg.loss_values = [float(v) for v in last.losses.values()]
        msg.rss_bytes = rss_bytes()
        msg.buffer_bytes = s.buffer_bytes
        msg.faults = self.diag.fault_messages()
        self.publish_counted(self.status_pub, msg)
        self.diag.set_value("keyframes", s.num_keyframes)
        self.diag.set_value("box_regrowths", s.box_regrowths)
        if trainer is not None:
            self.diag.set_value("scene_box", np.round(trainer.model_aabb.numpy().reshape(-1), 2).tolist())
        if s.resume_discarded and not self._discard_reported:
            self._discard_reported = True
            self.get_logger().warning(s.resume_discarded)
            self.diag.set_value("resume_discarded", s.resume_discarded)
        self.diag.set_value("rss_mb", f"{msg.rss_bytes / 2**20:.0f}")

    def publish_preview(self) -> None:
        """Timer: render the preview in its own thread, from a snapshot of the model (seconds of CPU; in the
        executor it held back every input meanwhile). One render at a time; a tick that finds one running is skipped."""
        if self.session.trainer is not None and not self._preview_job.start():
            self.diag.set_value("previews_skipped_busy", self._preview_job.skipped)

    def _render_preview(self) -> None:
        try:
            out = self.session.preview(self.config.preview_scale)
        except (RuntimeError, ValueError) as exc:  # a torch failure must not end the node
            self.get_logger().warning(f"preview render failed: {exc}")
            return
        if out is None:
            return
        # Stamped with the rendered view's camera stamp (not "now"), so it pairs with that camera image.
        header = make_header(out["stamp_ns"], self.config.frame_id) if "stamp_ns" in out else self._stamp_header()
        rgb = (np.clip(out["rgb"], 0, 1) * 255 + 0.5).astype(np.uint8)
        try:
            self.publish_counted(self.preview_pub, array_to_image(rgb, encoding="rgb8", header=header))
            depth = out["depth"].astype(np.float32)
            self.publish_counted(self.depth_pub, array_to_image(depth, encoding="32FC1", header=header))
        except RCLError:
            if self.context.ok():
                raise  # a render that outlives the node has nothing to publish to (as the export)

    def _geometry(self):
        trainer = self.session.snapshot()  # exported outside the session lock: training goes on meanwhile
        if trainer is None or not trainer.frames:
            return None  # nothing to publish from a resumed model before its first keyframe
        stop = self._closing.is_set
        pts, cols = surface_cloud(trainer, stride=4, should_stop=stop)
        verts, faces = extract_mesh(trainer, should_stop=stop, cloud=pts)
        return pts, cols, verts, faces

    def publish_geometry(self) -> None:
        """Timer: start the cloud + mesh export in its own thread. It costs seconds of CPU here
        (renders and a marching-tetrahedra grid), and in the executor it would hold back every
        input and ack meanwhile; one export at a time, a tick that finds one running is skipped."""
        if not self._export_job.start():
            self.diag.set_value("exports_skipped_busy", self._export_job.skipped)

    def _export_geometry(self) -> None:
        started = time.perf_counter()
        try:
            geo = self._geometry()
        except ExportCancelledError:
            return  # the node is shutting down
        except (RuntimeError, ValueError) as exc:  # a torch or mesh failure must not end the node
            self.get_logger().warning(f"geometry export failed: {exc}")
            self.diag.set_value("export_error", str(exc)[:200])
            return
        if geo is None:
            return
        pts, cols, verts, faces = geo
        header = self._stamp_header()
        self.diag.set_value("export_points", len(pts))
        self.diag.set_value("export_triangles", len(faces))
        try:
            # An empty cloud or mesh (early in training) says nothing: publish only what has content.
            if len(pts):
                rgb = (np.clip(cols, 0, 1) * 255).astype(np.uint8)
                cloud = xyz_to_cloud_array(pts, r=rgb[:, 0], g=rgb[:, 1], b=rgb[:, 2])
                self.publish_counted(self.cloud_pub, array_to_pointcloud2(cloud, header=header))
            if len(faces):
                self.publish_counted(self.mesh_pub, self._marker(verts, faces, header))
        except RCLError:
            if self.context.ok():
                raise
            return  # the node shut down while this export was running: nothing to publish to
        self.diag.timing("export", time.perf_counter() - started)

    def _marker(self, verts: np.ndarray, faces: np.ndarray, header) -> Marker:
        m = Marker(header=header, ns="recon", id=0, type=Marker.TRIANGLE_LIST, action=Marker.ADD)
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = m.scale.z = 1.0
        m.color.r, m.color.g, m.color.b, m.color.a = 0.7, 0.7, 0.75, 1.0
        if len(faces) > self.config.max_marker_triangles:
            faces = faces[np.linspace(0, len(faces) - 1, self.config.max_marker_triangles).astype(np.int64)]
        tri = verts[faces].reshape(-1, 3)
        m.points = [Point(x=float(x), y=float(y), z=float(z)) for x, y, z in tri]
        return m

    # -- services ----------------------------------------------------------------------------
    def on_save_checkpoint(self, _request, response):
        try:
            saved = self.write_checkpoint(force=True)
            if saved is None:
                raise RuntimeError("no model yet (waiting for keyframes)")
            response.success = True
            response.message = f"{saved.path} (step {saved.step}, {saved.bytes} bytes, {saved.seconds * 1e3:.0f} ms)"
        except (OSError, RuntimeError, ValueError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_export(self, _request, response):
        try:
            mesh_path = safe_output_path(self.config.output_dir, "mesh.ply")
            cloud_path = safe_output_path(self.config.output_dir, "cloud.ply")
            geo = self._geometry()
            if geo is None:
                raise RuntimeError("no model yet (waiting for keyframes)")
            pts, cols, verts, faces = geo
            mesh_path.parent.mkdir(parents=True, exist_ok=True)
            _replace_with(cloud_path, lambda tmp: write_cloud_ply(tmp, pts, cols))
            _replace_with(mesh_path, lambda tmp: write_mesh_ply(tmp, verts, faces))
            response.success = True
            response.message = f"{cloud_path} ({len(pts)} points), {mesh_path} ({len(faces)} triangles)"
            self.diag.clear_fault("export")
        except (OSError, RuntimeError, ValueError) as exc:
            response.success, response.message = False, str(exc)
            if isinstance(exc, OSError):  # disk full, folder gone: the previous files are kept
                self.diag.set_fault("export", WARN, f"export not written (the previous one is kept): {exc}")
        return response


def _replace_with(path: Path, write) -> None:
    """Call write(tmp) on a temporary file beside `path`, then rename it over `path`; on failure the
    temporary file is removed and `path` is left as it was."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def main(args=None) -> int:
    return run_node(ReconTrainerNode, args)


if __name__ == "__main__":
    sys.exit(main())
