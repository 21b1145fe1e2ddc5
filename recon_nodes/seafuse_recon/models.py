"""Renderable models: the hash-grid field with empty-space skipping, and the vanilla NeRF baseline.

Both map a RayBundle to RenderOutputs, so that one trainer, one evaluation and one benchmark harness
serve all configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from seafuse_recon.cameras import RayBundle, clip_to_box
from seafuse_recon.config import FieldConfig, SamplerConfig
from seafuse_recon.fields import ReconField, VanillaNeRF, WaterMedium
from seafuse_recon.renderers import composite, density_alpha, expected_depth, render_weights, sample_pdf, sdf_alpha
from seafuse_recon.samplers import OccupancyGrid, expand_mask_along_ray, stratified_samples


@dataclass
class RenderOutputs:
    """Per-ray rendering results."""

    rgb: torch.Tensor
    """[R x 3] colour."""
    depth: torch.Tensor
    """[R] ray termination distance, metres (along the unit direction)."""
    acc: torch.Tensor
    """[R] accumulated opacity."""
    ambient: torch.Tensor | None = None
    """[R] LiDAR ambient intensity (ambient head only)."""
    aux_rgb: torch.Tensor | None = None
    """[R x 3] the coarse network's colour (vanilla NeRF) for its own loss term."""
    num_samples: int = 0
    """Field evaluations spent on these rays (after empty-space skipping)."""


class HashModel(nn.Module):
    """Hash-grid field + occupancy grid + optional water medium + a learned background colour per ray direction."""

    def __init__(self, field_cfg: FieldConfig, sampler_cfg: SamplerConfig, *, aabb: torch.Tensor, num_images: int):
        super().__init__()
        self.sampler_cfg = sampler_cfg
        self.field = ReconField(field_cfg, aabb=aabb, num_images=num_images)
        self.water = WaterMedium() if field_cfg.water else None
        self.background = nn.Parameter(torch.zeros(3))
        # What a ray sees past the box depends on its direction (a sky's gradient, a horizon): with one colour
        # the field grew fog inside the box to paint it (a sky over water: the held-out depth error doubles).
        self.sky = nn.Sequential(nn.Linear(3, 32), nn.ReLU(), nn.Linear(32, 3))
        self.occupancy = OccupancyGrid(
            self.field.aabb, resolution=sampler_cfg.occupancy_resolution, threshold=sampler_cfg.occupancy_threshold
        )

    @property
    def is_sdf(self) -> bool:
        return self.field.config.mode == "sdf"

    def render(self, rays: RayBundle, *, train: bool, want_ambient: bool = False) -> RenderOutputs:
        """Rays [R] -> RenderOutputs; samples in empty cells are never evaluated."""
        rays = self._tighten(clip_to_box(rays, self.field.aabb))
        t = stratified_samples(rays, self.sampler_cfg.num_samples, jitter=train)  # [R x S]
        x = rays.origins[:, None] + t[..., None] * rays.directions[:, None]  # [R x S x 3]
        mask = expand_mask_along_ray(self.occupancy.occupied(x.reshape(-1, 3)).reshape(t.shape))
        flat = mask.reshape(-1)
        sel = flat.nonzero()[:, 0]
        r_idx = sel // t.shape[1]
        radii = (rays.radius[r_idx] * t.reshape(-1)[sel]) if self.sampler_cfg.cone else None
        out = self.field(
            x.reshape(-1, 3)[sel],
            rays.directions[r_idx],
            rays.image_idx[r_idx],
            radii=radii,
            want_rgb=not want_ambient,
            want_ambient=want_ambient,
        )
        geo = torch.zeros(flat.shape[0], dtype=x.dtype).index_put((sel,), out.geometry).reshape(t.shape)
        if self.is_sdf:
            # s is in units of 1 / box size, so the same init works for a 5 m and a 150 m scene.
            alpha = sdf_alpha(geo / self.field.extent, self.field.log_s.exp())
        else:
            alpha = density_alpha(geo, t)
        alpha = alpha * (mask[:, :-1] & mask[:, 1:])
        weights = render_weights(alpha)  # [R x S-1]
        acc = weights.sum(dim=1)
        depth = expected_depth(weights, t, rays.far)
        if want_ambient:
            amb = torch.zeros(flat.shape[0], dtype=x.dtype).index_put((sel,), out.ambient).reshape(t.shape)
            ambient = composite(weights, amb[:, :-1, None])[:, 0]
            return RenderOutputs(rgb=torch.zeros(len(rays), 3), depth=depth, acc=acc, ambient=ambient,
                                 num_samples=int(sel.numel()))  # fmt: skip
        rgb_s = torch.zeros(flat.shape[0], 3, dtype=x.dtype).index_put((sel,), out.rgb).reshape(*t.shape, 3)
        rgb = composite(weights, rgb_s[:, :-1])
        if self.water is not None:
            rgb = self.water(rgb, depth, acc)
        else:
            rgb = rgb + (1.0 - acc)[:, None] * torch.sigmoid(self.background[None] + self.sky(rays.directions))
        return RenderOutputs(rgb=rgb, depth=depth, acc=acc, num_samples=int(sel.numel()))

    @torch.no_grad()
    def _tighten(self, rays: RayBundle, probes: int = 256) -> RayBundle:
        """Shrink [near, far] to the occupied stretch of each ray (cheap grid look-ups only), so that
        the field samples concentrate where geometry can be."""
        if not self.occupancy.active:
            return rays
        t = stratified_samples(rays, probes, jitter=False)
        x = rays.origins[:, None] + t[..., None] * rays.directions[:, None]
        occ = self.occupancy.occupied(x.reshape(-1, 3)).reshape(t.shape)
        any_occ = occ.any(dim=1)
        idx = torch.arange(probes)[None].expand_as(occ)
        first = torch.where(occ, idx, probes).amin(dim=1).clamp(max=probes - 1)
        last = torch.where(occ, idx, -1).amax(dim=1).clamp(min=0)
        step = (rays.far - rays.near) / (probes - 1)
        near = torch.where(any_occ, rays.near + (first - 1).clamp(min=0) * step, rays.near)
        far = torch.where(any_occ, rays.near + (last + 1).clamp(max=probes - 1) * step, rays.far)
        rays.near, rays.far = near, torch.maximum(far, near + 1e-3)
        return rays

    @torch.no_grad()
    def update_occupancy(self, generator: torch.Generator | None = None) -> None:
        """Refresh (part of) the occupancy grid from the current geometry."""
        field = self.field

        def opacity(x: torch.Tensor, cell: float) -> torch.Tensor:
            geo, _ = field.geometry(x)
            if self.is_sdf:
                # Occupied: within a few cells of the zero level set, or inside (rays stop there).
                return (geo < 3.0 * cell).float()
            return 1.0 - torch.exp(-geo * cell)

        self.occupancy.update(opacity, generator=generator)


class VanillaModel(nn.Module):
    """Positional-encoding NeRF with hierarchical sampling (64 coarse + 64 fine by default)."""

    def __init__(self, *, aabb: torch.Tensor, num_coarse: int = 64, num_fine: int = 64) -> None:
        super().__init__()
        self.nerf = VanillaNeRF(aabb=aabb)
        self.num_coarse, self.num_fine = num_coarse, num_fine
        self.background = nn.Parameter(torch.zeros(3))

    is_sdf = False

    def _pass(self, net, rays: RayBundle, t: torch.Tensor):
        x = rays.origins[:, None] + t[..., None] * rays.directions[:, None]
        d = rays.directions[:, None].expand_as(x)
        sigma, rgb = net(self.nerf.normalize(x.reshape(-1, 3)), d.reshape(-1, 3))
        weights = render_weights(density_alpha(sigma.reshape(t.shape), t))
        rgb = composite(weights, rgb.reshape(*t.shape, 3)[:, :-1], torch.sigmoid(self.background))
        return weights, rgb

    def render(self, rays: RayBundle, *, train: bool, want_ambient: bool = False) -> RenderOutputs:
        rays = clip_to_box(rays, self.nerf.aabb)
        t_c = stratified_samples(rays, self.num_coarse, jitter=train)
        w_c, rgb_c = self._pass(self.nerf.coarse, rays, t_c)
        mid = 0.5 * (t_c[:, 1:] + t_c[:, :-1])
        t_f = sample_pdf(mid, w_c[:, 1:-1].detach(), self.num_fine, jitter=train)
        t_all = torch.cat([t_c, t_f.detach()], dim=-1).sort(dim=-1).values
        w_f, rgb_f = self._pass(self.nerf.fine, rays, t_all)
        depth = expected_depth(w_f, t_all, rays.far)
        n = len(rays) * (self.num_coarse + t_all.shape[1])
        return RenderOutputs(rgb=rgb_f, depth=depth, acc=w_f.sum(dim=1), aux_rgb=rgb_c, num_samples=n)

    def update_occupancy(self, generator: torch.Generator | None = None) -> None:
        """The baseline has no empty-space skipping."""
