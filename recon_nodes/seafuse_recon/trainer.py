"""The reconstruction trainer: samples rays from posed frames, optimises the field (and optionally
the per-frame poses), evaluates held-out views, renders at any pose and exports cloud / mesh.

Frames live in slots (stable indices for the appearance embedding and pose corrections), so that
the incremental node can add and drop keyframes while training continues.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from seafuse_recon.cameras import generate_rays, ray_lengths, se3_exp
from seafuse_recon.config import ReconConfig
from seafuse_recon.data import Frame, PixelStore, scene_box
from seafuse_recon.frame_clouds import CameraCloud, camera_cloud
from seafuse_recon.losses import chamfer_loss, depth_loss, eikonal_loss, plane_chamfer_loss, sdf_depth_loss
from seafuse_recon.metrics import psnr, ssim
from seafuse_recon.models import HashModel, VanillaModel


@dataclass
class StepResult:
    """Losses and throughput of one optimisation step."""

    losses: dict[str, float]
    psnr: float
    rays: int
    seconds: float


@dataclass
class EvalResult:
    """Held-out metrics (means over the evaluated frames)."""

    psnr: float
    ssim: float
    depth_error_m: float
    per_frame: list[dict[str, float]] = field(default_factory=list)


class Trainer:
    """Owns the model, the optimiser and the training frames."""

    def __init__(
        self,
        config: ReconConfig,
        *,
        aabb: np.ndarray,
        capacity: int,
        model: str = "hash",
        device: str | None = None,
    ) -> None:
        self.config = config
        self.kind = model
        torch.manual_seed(config.seed)
        self.generator = torch.Generator().manual_seed(config.seed)
        self.device = device or ("cuda" if torch.cuda.is_available() else "cpu")
        self.capacity = capacity
        box = torch.tensor(np.asarray(aabb, dtype=np.float32)).reshape(2, 3)
        if model == "vanilla":
            self.model: HashModel | VanillaModel = VanillaModel(aabb=box)
        else:
            self.model = HashModel(config.field, config.sampler, aabb=box, num_images=capacity)
        self.pose_xi = torch.nn.Parameter(torch.zeros(capacity, 6))
        # Pose corrections are optimised with the translation in units of the box's largest side:
        # in metres, Adam's ~lr-sized steps (1 mm at 1e-3) took 1000 steps to undo a 1 m error in a
        # 130 m survey, while the rotation (radians) moved at a usable rate.
        self.pose_translation_scale = float((box[1] - box[0]).max())
        groups = [{"params": list(self.model.parameters()), "lr": config.lr if model == "hash" else 5e-4}]
        if config.pose.refine:
            groups.append({"params": [self.pose_xi], "lr": config.pose.lr})
        self.optimizer = torch.optim.Adam(groups, eps=1e-15)
        self.frames: dict[int, Frame] = {}
        self._store: PixelStore | None = None
        self._clouds: dict[int, CameraCloud | None] = {}
        """Measured cloud per slot for the Chamfer loss, built on first use."""
        self.store_bytes = 0
        """Bytes of the pixel store as last built (0 before the first): readable without building it."""
        self.step_count = 0
        self.train_seconds = 0.0
        self.rays_trained = 0
        self.last: StepResult | None = None

    # -- frames ------------------------------------------------------------------------------
    @classmethod
    def from_frames(
        cls, config: ReconConfig, frames: list[Frame], *, aabb: np.ndarray | None = None, **kwargs
    ) -> Trainer:
        """A trainer holding `frames`, over `aabb` [2 x 3] (default: the box their cameras and depth see)."""
        box = scene_box(frames) if aabb is None else aabb
        trainer = cls(config, aabb=box, capacity=max(len(frames), 1), **kwargs)
        for f in frames:
            trainer.add_frame(f)
        return trainer

    def add_frame(self, frame: Frame) -> int:
        """Put a frame into a free slot (resetting that slot's pose and appearance); returns the slot."""
        free = [s for s in range(self.capacity) if s not in self.frames]
        if not free:
            raise RuntimeError("no free frame slot; remove a frame first")
        slot = free[0]
        with torch.no_grad():
            self.pose_xi[slot].zero_()
            app = getattr(getattr(self.model, "field", None), "appearance", None)
            if app is not None:
                app.weight[slot].zero_()
        self.frames[slot] = frame
        self._store = None
        self._clouds.pop(slot, None)
        return slot

    def remove_frame(self, slot: int) -> None:
        self.frames.pop(slot, None)
        self._store = None
        self._clouds.pop(slot, None)

    @property
    def store(self) -> PixelStore:
        if self._store is None:
            slots = sorted(self.frames)
            self._store = PixelStore([self.frames[s] for s in slots], slots)
            self.store_bytes = self._store.nbytes
        return self._store

    def refined_c2w(self, slots: torch.Tensor, c2w: torch.Tensor) -> torch.Tensor:
        """Apply the per-frame corrections [N x 6] (right-multiplied, in the camera frame)."""
        if not self.config.pose.refine:
            return c2w
        xi = self.pose_xi[slots]
        return c2w @ se3_exp(torch.cat([xi[:, :3] * self.pose_translation_scale, xi[:, 3:]], 1))

    def frame_pose(self, slot: int) -> np.ndarray:
        """Current (refined) camera-to-world of a slot."""
        c2w = torch.tensor(self.frames[slot].c2w, dtype=torch.float32)[None]
        with torch.no_grad():
            return self.refined_c2w(torch.tensor([slot]), c2w)[0].double().numpy()

    def snapshot(self) -> Trainer:
        """A frozen copy to render and export from while this trainer goes on training: the model and the pose
        corrections copied, the frames shared (never modified), no optimiser."""
        snap = copy.copy(self)
        snap.model = copy.deepcopy(self.model)
        snap.pose_xi = torch.nn.Parameter(self.pose_xi.detach().clone(), requires_grad=False)
        snap.frames = dict(self.frames)
        snap.optimizer, snap._store, snap._clouds = None, None, {}
        return snap

    # -- optimisation ------------------------------------------------------------------------
    def _rays(self, pick: torch.Tensor, uv: torch.Tensor):
        store = self.store
        slots = store.slots[pick]
        c2w = self.refined_c2w(slots, store.c2w[pick])
        return generate_rays(store.intrinsics[pick], c2w, uv, slots)

    def step(self) -> StepResult:
        """One optimisation step over a random batch of rays."""
        t0 = time.perf_counter()
        cfg, store = self.config, self.store
        self.model.train()
        if cfg.pose.refine and cfg.pose.coarse_to_fine_steps and isinstance(self.model, HashModel):
            self.model.field.encoding.set_progress(self.step_count / cfg.pose.coarse_to_fine_steps)
        losses: dict[str, torch.Tensor] = {}
        rays_used = 0
        frames = store.rgb_frames if len(store.rgb_frames) else store.ambient_frames
        pick, uv, gidx = store.sample(cfg.batch_rays, frames=frames, generator=self.generator)
        rays = self._rays(pick, uv)
        out = self.model.render(rays, train=True)
        target = store.colors[gidx].float() / 255.0
        losses["rgb"] = torch.mean((out.rgb - target) ** 2)
        if out.aux_rgb is not None:
            losses["rgb_coarse"] = torch.mean((out.aux_rgb - target) ** 2)
        rays_used += len(rays)
        extent = float((self.model_aabb[1] - self.model_aabb[0]).max())
        if cfg.loss.depth_weight > 0 and store.depth_pixels.numel():
            losses["depth"] = cfg.loss.depth_weight * self._depth_term(out, rays, pick, uv, gidx, extent)
            rays_used += 0 if store.depth_pixels.numel() > 0.3 * store.depth.numel() else cfg.batch_rays // 4
        if cfg.loss.ambient_weight > 0 and len(store.ambient_frames) and self._has_ambient_head:
            losses["ambient"] = cfg.loss.ambient_weight * self._ambient_term()
            rays_used += cfg.batch_rays // 4
        if self.model.is_sdf and cfg.loss.sdf_depth_weight > 0 and store.depth_pixels.numel():
            losses["sdf_depth"] = cfg.loss.sdf_depth_weight * self._sdf_depth_term(extent)
        if self.model.is_sdf and cfg.loss.eikonal_weight > 0:
            surf = (rays.origins + out.depth.detach()[:, None] * rays.directions)[:256]
            losses["eikonal"] = cfg.loss.eikonal_weight * eikonal_loss(self.model.field, surf, self.generator)
        # The Chamfer term involves the poses only (measured clouds, no field): without refinement it is moot.
        cloud_order = self._cloud_order() if cfg.pose.refine and cfg.loss.chamfer_weight > 0 else []
        if len(cloud_order) >= 2:
            losses["chamfer"] = cfg.loss.chamfer_weight * self._chamfer_term(cloud_order, extent)
        total = sum(losses.values())
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        if cfg.pose.refine:
            self.optimizer.param_groups[-1]["lr"] = cfg.pose.lr_at(self.step_count)
        self.optimizer.step()
        self.step_count += 1
        sc = cfg.sampler
        if self.step_count >= sc.occupancy_warmup and self.step_count % sc.occupancy_update_every == 0:
            self.model.update_occupancy(self.generator)
        dt = time.perf_counter() - t0
        self.train_seconds += dt
        self.rays_trained += rays_used
        result = StepResult(
            {k: float(v.detach()) for k, v in losses.items()}, psnr(out.rgb.detach(), target), rays_used, dt
        )
        self.last = result
        return result

    @property
    def model_aabb(self) -> torch.Tensor:
        return self.model.field.aabb if isinstance(self.model, HashModel) else self.model.nerf.aabb

    @property
    def _has_ambient_head(self) -> bool:
        return isinstance(self.model, HashModel) and self.model.field.ambient_mlp is not None

    def _ambient_term(self) -> torch.Tensor:
        """LiDAR ambient image through its own head on the shared geometry (paper 000)."""
        store = self.store
        pick, uv, gidx = store.sample(
            self.config.batch_rays // 4, frames=store.ambient_frames, generator=self.generator
        )
        out = self.model.render(self._rays(pick, uv), train=True, want_ambient=True)
        return torch.mean((out.ambient - store.colors[gidx, 0].float() / 255.0) ** 2)

    def _depth_term(self, out, rays, pick, uv, gidx, extent: float) -> torch.Tensor:
        store = self.store
        if store.depth_pixels.numel() > 0.3 * store.depth.numel():
            z = store.depth[gidx]
            pred = out.depth
        else:  # sparse LiDAR depth: a batch of its own
            pick, uv, gidx = store.sample_depth(self.config.batch_rays // 4, generator=self.generator)
            rays = self._rays(pick, uv)
            pred = self.model.render(rays, train=True).depth
            z = store.depth[gidx]
        ray_len = ray_lengths(store.intrinsics[pick], uv)
        return depth_loss(pred, z * ray_len, z > 0) / extent

    def _sdf_depth_term(self, extent: float) -> torch.Tensor:
        """SDF prior at measured depth pixels of their own batch (field queries only, no rendering)."""
        store = self.store
        pick, uv, gidx = store.sample_depth(self.config.batch_rays // 4, generator=self.generator)
        z = store.depth[gidx]
        ok = z > 0
        rays = self._rays(pick[ok], uv[ok])
        ray_len = ray_lengths(store.intrinsics[pick[ok]], uv[ok])
        free = self.config.loss.free_space_weight
        loss = sdf_depth_loss(self.model.field, rays.origins, rays.directions, z[ok] * ray_len, self.generator,
                              free_space_weight=free)  # fmt: skip
        return loss / extent

    def _cloud(self, slot: int) -> CameraCloud | None:
        if slot not in self._clouds:
            frame = self.frames[slot]
            usable = frame.modality == "rgb" and frame.depth is not None
            points = self.config.loss.chamfer_points
            self._clouds[slot] = camera_cloud(frame, max_points=points, seed=self.config.seed) if usable else None
        return self._clouds[slot]

    def _cloud_order(self) -> list[int]:
        """Slots of the frames with a measured cloud, in stamp order (the 'consecutive' of eq. 11)."""
        slots = [s for s in self.frames if self._cloud(s) is not None]
        return sorted(slots, key=lambda s: (self.frames[s].stamp_ns, s))

    def _chamfer_term(self, order: list[int], extent: float) -> torch.Tensor:
        """Paper 004 eq. 11: consecutive frames' measured clouds, moved by their current (refined)
        poses, should describe the same surface; point-to-plane (see losses.plane_chamfer_loss).
        order: `_cloud_order()` of this step."""
        firsts = torch.randint(len(order) - 1, (self.config.loss.chamfer_pairs,), generator=self.generator)
        terms = []
        for i in firsts.tolist():
            pair = order[i : i + 2]
            base = torch.tensor(np.stack([self.frames[s].c2w for s in pair]), dtype=torch.float32)
            c2w = self.refined_c2w(torch.tensor(pair), base)
            world = []
            for k, slot in enumerate(pair):
                cloud = self._clouds[slot]
                rot, trans = c2w[k, :3, :3], c2w[k, :3, 3]
                world.append((cloud.points @ rot.T + trans, cloud.normals @ rot.detach().T))
            if self.config.loss.chamfer_point_to_plane:
                terms.append(plane_chamfer_loss(world[0][0], world[0][1], world[1][0], world[1][1]))
            else:
                terms.append(chamfer_loss(world[0][0], world[1][0]))
        return torch.stack(terms).mean() / extent

    def fit(self, *, seconds: float, max_steps: int | None = None, checkpoints=(), on_checkpoint=None) -> None:
        """Train for `seconds` of optimisation time (evaluation excluded); call on_checkpoint(t) as
        the training time passes each value of `checkpoints`."""
        pending = sorted(c for c in checkpoints if c <= seconds)
        while self.train_seconds < seconds and (max_steps is None or self.step_count < max_steps):
            self.step()
            while pending and self.train_seconds >= pending[0]:
                if on_checkpoint is not None:
                    on_checkpoint(pending.pop(0))
                else:
                    pending.pop(0)
        for c in pending:
            if on_checkpoint is not None:
                on_checkpoint(c)

    @property
    def rays_per_second(self) -> float:
        return self.rays_trained / self.train_seconds if self.train_seconds > 0 else 0.0

    # -- rendering and evaluation ------------------------------------------------------------
    @torch.no_grad()
    def render_image(self, intrinsics: np.ndarray, c2w: np.ndarray, width: int, height: int, *, slot: int = -1,
                     ambient: bool = False) -> dict[str, np.ndarray]:  # fmt: skip
        """Render colour [H x W x 3] (or ambient [H x W]), z-depth [H x W] and opacity at any pose."""
        self.model.eval()
        v, u = torch.meshgrid(torch.arange(height) + 0.5, torch.arange(width) + 0.5, indexing="ij")
        uv = torch.stack([u.reshape(-1), v.reshape(-1)], dim=-1)
        k = torch.tensor(np.asarray(intrinsics, np.float32))[None].expand(len(uv), 4)
        c = torch.tensor(np.asarray(c2w, np.float32))[None].expand(len(uv), 4, 4)
        idx = torch.full((len(uv),), max(slot, 0) if slot >= 0 else self.capacity, dtype=torch.long)
        rgb, depth, acc = [], [], []
        for sl in torch.arange(len(uv)).split(self.config.eval_chunk):
            rays = generate_rays(k[sl], c[sl], uv[sl], idx[sl])
            out = self.model.render(rays, train=False, want_ambient=ambient)
            rgb.append(out.ambient[:, None] if ambient else out.rgb)
            depth.append(out.depth / ray_lengths(k[sl], uv[sl]))
            acc.append(out.acc)
        img = torch.cat(rgb).reshape(height, width, -1).clamp(0, 1).numpy()
        return {
            "rgb": img[:, :, 0] if ambient else img,
            "depth": torch.cat(depth).reshape(height, width).numpy(),
            "acc": torch.cat(acc).reshape(height, width).numpy(),
        }

    def evaluate(self, frames: list[Frame], *, max_frames: int | None = None) -> EvalResult:
        """Held-out PSNR / SSIM (colour) and mean absolute z-depth error where depth is known."""
        rows = []
        for f in frames[:max_frames]:
            h, w = f.size
            pose = f.gt_c2w if f.gt_c2w is not None else f.c2w
            out = self.render_image(f.intrinsics, pose, w, h, ambient=f.modality == "ambient")
            pred = torch.from_numpy(out["rgb"]).reshape(h, w, -1)
            gt = torch.from_numpy(f.image.astype(np.float32) / (255.0 if f.image.dtype == np.uint8 else 1.0))
            gt = gt.reshape(h, w, -1)
            row = {"psnr": psnr(pred, gt), "ssim": ssim(pred, gt)}
            if f.depth is not None and (f.depth > 0).any():
                m = f.depth > 0
                row["depth_error_m"] = float(np.abs(out["depth"][m] - f.depth[m]).mean())
            rows.append(row)
        mean = lambda k: float(np.mean([r[k] for r in rows if k in r])) if any(k in r for r in rows) else float("nan")  # noqa: E731
        return EvalResult(psnr=mean("psnr"), ssim=mean("ssim"), depth_error_m=mean("depth_error_m"), per_frame=rows)

    # -- checkpoints (seafuse_recon.checkpoint: atomic writes, validated weights-only loads) --------
    def state_dict(self) -> dict:
        from seafuse_recon.checkpoint import trainer_state

        return trainer_state(self)

    def save(self, path) -> None:
        """Atomically write a checkpoint (temporary file + fsync + rename)."""
        from seafuse_recon.checkpoint import save_checkpoint

        save_checkpoint(self, path)

    @classmethod
    def load(cls, path) -> Trainer:
        """Rebuild a trainer (without frames) from a checkpoint written by `save`
        (seafuse_recon.checkpoint.CheckpointError if it is unreadable or inconsistent)."""
        from seafuse_recon.checkpoint import load_trainer

        return load_trainer(path)[0]
