"""Scene base class: platform trajectory + meshes over time -> rendered `Frame`s."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from seafuse_bags.sim.frame import CLASS_NAMES, Box, Frame
from seafuse_bags.sim.geometry import Mesh, invert, rotation_log, rpy_matrix, transform_points, yaw_of
from seafuse_bags.sim.radar import render_radar
from seafuse_bags.sim.raycast import Raycaster
from seafuse_bags.sim.sensors import PoseNoiseConfig, render_camera, render_lidar

ALL_SENSORS = ("camera", "lidar", "radar")


@dataclass
class ObjectState:
    """A movable object at one instant (map frame)."""

    object_id: int
    label: str
    center: np.ndarray
    """[3] box centre in map."""
    size: np.ndarray
    """[3] length, width, height."""
    yaw: float
    """Heading in map, radians."""
    velocity: np.ndarray
    """[3] velocity in map, m/s."""


class SimScene:
    """A procedural, seeded scene. Subclasses build meshes and the platform trajectory.

    Usage: ``for frame in scene.frames(seconds=10, rate_hz=10): ...``. Frame k is a pure function
    of (seed, k, rate), so iterating twice gives identical arrays.
    """

    name = "scene"
    panoramic_ambient = True  # False where the ambient image is a pinhole view rendered in extra()

    def __init__(self, config, seed: int) -> None:
        config.validate() if hasattr(config, "validate") else None
        self.config = config
        self.seed = int(seed)
        self._nav_phase = np.random.default_rng([self.seed, 7]).uniform(0, 2 * np.pi, (2, 3))

    # ---- to be provided by subclasses --------------------------------------------------------
    def platform(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """True map -> base_link pose [4 x 4] and velocity [3] at time t."""
        raise NotImplementedError

    def mesh_at(self, t: float) -> tuple[Mesh, list[ObjectState]]:
        """Full scene mesh (static + moving parts) and the object states at time t."""
        raise NotImplementedError

    def extra(self, frame: Frame, caster: Raycaster, rng: np.random.Generator) -> None:
        """Hook for scene-specific outputs (e.g. pinhole ambient view + homography)."""

    # ---- shared machinery --------------------------------------------------------------------
    @property
    def sensors(self) -> tuple[str, ...]:
        """Sensors this scene carries."""
        return tuple(s for s in ALL_SENSORS if getattr(self.config, s, None) is not None)

    def extrinsics(self) -> dict[str, np.ndarray]:
        """Sensor name -> base_link -> sensor 4x4."""
        out = {}
        for name in self.sensors:
            out[name] = getattr(self.config, name).mount.extrinsic(optical=name == "camera")
        return out

    def nav_pose(self, t_w_b: np.ndarray, t: float, rng: np.random.Generator) -> np.ndarray:
        """GNSS/IMU-like pose: smooth bias (sum of slow sinusoids) plus white noise."""
        cfg: PoseNoiseConfig = self.config.nav
        bias = cfg.position_drift * np.sqrt(max(t, 1e-3)) * np.sin(0.05 * t + self._nav_phase[0])
        noisy = t_w_b.copy()
        noisy[:3, 3] += bias + rng.normal(0.0, cfg.position_std, 3)
        err = np.radians(cfg.rotation_std_deg) * rng.normal(size=3)
        noisy[:3, :3] = t_w_b[:3, :3] @ rpy_matrix(*err)
        return noisy

    def frames(
        self, seconds: float, rate_hz: float = 10.0, *, start_s: float = 0.0, sensors: tuple[str, ...] | None = None
    ) -> Iterator[Frame]:
        """Yield round(seconds * rate_hz) frames starting at start_s; sensors limits what is rendered."""
        if rate_hz <= 0 or seconds < 0:
            raise ValueError("rate_hz must be > 0 and seconds >= 0")
        wanted = self.sensors if sensors is None else tuple(s for s in sensors if s in self.sensors)
        start_k = round(start_s * rate_hz)
        for k in range(start_k, start_k + round(seconds * rate_hz)):
            yield self.render(k / rate_hz, index=k, sensors=wanted)

    def render(self, t: float, *, index: int = 0, sensors: tuple[str, ...] | None = None) -> Frame:
        """Render every wanted sensor at time t (seconds)."""
        sensors = self.sensors if sensors is None else sensors
        rng = np.random.default_rng([self.seed, index, round(t * 1e6) % (2**31)])
        mesh, objects = self.mesh_at(t)
        caster = Raycaster(mesh)
        t_w_b, v_w = self.platform(t)
        dt = 1e-3  # body rates by finite differences of the trajectory (what an IMU gyro measures)
        omega = rotation_log(t_w_b[:3, :3].T @ self.platform(t + dt)[0][:3, :3]) / dt
        ext = self.extrinsics()
        frame = Frame(
            scene=self.name,
            index=index,
            stamp_ns=round(t * 1e9),
            base_pose=t_w_b,
            base_velocity=v_w,
            base_angular_velocity=omega,
            nav_pose=self.nav_pose(t_w_b, t, rng),
            extrinsics=ext,
        )
        lighting = self.config.lighting
        if "camera" in sensors:
            cam = self.config.camera
            frame.camera_pose = t_w_b @ ext["camera"]
            frame.camera_nav_pose = frame.nav_pose @ ext["camera"]
            frame.camera_k = cam.k
            img = render_camera(caster, cam, frame.camera_pose, lighting, rng, t)
            frame.rgb, frame.depth, frame.camera_object_id = img.rgb, img.depth, img.object_id
        if "lidar" in sensors:
            frame.lidar_pose = t_w_b @ ext["lidar"]
            frame.lidar_pose_end = self.platform(t + self.config.lidar.scan_period_s)[0] @ ext["lidar"]
            scan = render_lidar(
                caster,
                self.config.lidar,
                frame.lidar_pose,
                lighting,
                rng,
                t_w_l_end=frame.lidar_pose_end,
                ambient=self.panoramic_ambient,
            )
            frame.lidar_points, frame.lidar_object_id, frame.lidar_ambient = scan.points, scan.object_id, scan.ambient
        if "radar" in sensors:
            frame.radar_pose = t_w_b @ ext["radar"]
            vel = np.array([o.velocity for o in objects]).reshape(-1, 3)
            scan = render_radar(
                caster,
                self.config.radar,
                frame.radar_pose,
                sensor_velocity=v_w,
                object_velocities=vel,
                rng=rng,
                sea_state=getattr(self.config, "sea_state", 0.0),
            )
            frame.radar_points, frame.radar_object_id = scan.points, scan.object_id
        frame.boxes = self.boxes(t_w_b, objects)
        self.extra(frame, caster, rng)
        return frame

    def boxes(self, t_w_b: np.ndarray, objects: list[ObjectState], *, max_range: float = 150.0) -> list[Box]:
        """Ground-truth boxes in base_link of the objects within max_range of the platform."""
        t_b_w = invert(t_w_b)
        out = []
        for o in objects:
            c = transform_points(t_b_w, o.center[None])[0]
            if np.linalg.norm(c[:2]) > max_range:
                continue
            heading_b = t_b_w[:3, :3] @ np.array([np.cos(o.yaw), np.sin(o.yaw), 0.0])
            yaw = float(np.arctan2(heading_b[1], heading_b[0]))
            label_id = CLASS_NAMES.index(o.label)
            out.append(Box(o.label, label_id, c, o.size.copy(), yaw, t_b_w[:3, :3] @ o.velocity, o.object_id))
        return out

    def scene_mesh(self, t: float = 0.0) -> Mesh:
        """The scene mesh at time t (for Chamfer metrics)."""
        return self.mesh_at(t)[0]


__all__ = ["ObjectState", "SimScene", "yaw_of"]
