"""Hash-grid field with a density (NeRF) or signed-distance (NeuS) geometry head, a colour head
with per-image appearance embedding and a LiDAR ambient head sharing the geometry (paper 000)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import torch
from torch import nn

from seafuse_common.cpu import cpu_has_native_bf16
from seafuse_recon.config import FieldConfig
from seafuse_recon.fields.hash_encoding import HashEncoding


@dataclass
class FieldOutputs:
    """Per-sample field values."""

    geometry: torch.Tensor
    """[N] volume density sigma (density mode, 1/m) or signed distance (sdf mode, metres)."""
    rgb: torch.Tensor
    """[N x 3] colour in [0, 1]."""
    ambient: torch.Tensor | None
    """[N] LiDAR ambient intensity in [0, 1] (None without the ambient head)."""


def sh_encoding(d: torch.Tensor) -> torch.Tensor:
    """Real spherical harmonics up to degree 2 of unit directions [N x 3] -> [N x 9]."""
    x, y, z = d.unbind(-1)
    return torch.stack(
        [
            torch.full_like(x, 0.28209479),
            -0.48860251 * y,
            0.48860251 * z,
            -0.48860251 * x,
            1.09254843 * x * y,
            -1.09254843 * y * z,
            0.31539157 * (2 * z * z - x * x - y * y),
            -1.09254843 * x * z,
            0.54627421 * (x * x - y * y),
        ],
        dim=-1,
    )


@cache
def native_bf16(device_type: str) -> bool:
    """Whether bfloat16 matrix products run natively on this device type (else they are emulated, slower)."""
    if device_type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return device_type == "cpu" and cpu_has_native_bf16() and torch.backends.mkldnn.is_available()


def mlp(in_dim: int, hidden: int, out_dim: int, layers: int = 2) -> nn.Sequential:
    mods: list[nn.Module] = []
    dim = in_dim
    for _ in range(layers - 1):
        mods += [nn.Linear(dim, hidden), nn.ReLU(inplace=True)]
        dim = hidden
    mods.append(nn.Linear(dim, out_dim))
    return nn.Sequential(*mods)


class ReconField(nn.Module):
    """Geometry + appearance field over an axis-aligned box of the world (map frame)."""

    def __init__(self, config: FieldConfig, *, aabb: torch.Tensor, num_images: int) -> None:
        super().__init__()
        self.config = config
        self.register_buffer("aabb", aabb.to(torch.float32).reshape(2, 3))
        self.encoding = HashEncoding(
            num_levels=config.num_levels,
            features_per_level=config.features_per_level,
            log2_hashmap_size=config.log2_hashmap_size,
            base_resolution=config.base_resolution,
            max_resolution=config.max_resolution,
        )
        self.geo_mlp = mlp(self.encoding.output_dim, config.hidden_dim, 1 + config.geo_feat_dim)
        head_in = config.geo_feat_dim + 9
        self.appearance = nn.Embedding(max(num_images, 1), config.appearance_dim) if config.appearance_dim else None
        if self.appearance is not None:
            nn.init.zeros_(self.appearance.weight)
        self.rgb_mlp = mlp(head_in + config.appearance_dim, config.hidden_dim, 3, layers=3)
        self.ambient_mlp = mlp(head_in, config.hidden_dim, 1, layers=2) if config.ambient_head else None
        # NeuS sharpness s = exp(log_s), learnable (paper 000 eq. 7).
        self.log_s = nn.Parameter(torch.tensor(float(config.init_sharpness)).log())

    @property
    def extent(self) -> float:
        """Largest side of the box, metres (the SDF is stored in units of this length)."""
        return float((self.aabb[1] - self.aabb[0]).max())

    def _run(self, net: nn.Module, x: torch.Tensor, *, mixed: bool = True) -> torch.Tensor:
        """net(x) [N x out], in bfloat16 with config.mixed_precision on a device that has it, returned as x's dtype."""
        mixed = mixed and self.config.mixed_precision and x.dtype == torch.float32 and native_bf16(x.device.type)
        if not mixed:
            return net(x)
        # Rows padded to a multiple of 4096: oneDNN builds a bfloat16 kernel per matrix shape, and the sample count
        # changes every step.
        n = x.shape[0]
        padded = torch.nn.functional.pad(x, (0, 0, 0, -n % 4096))
        with torch.autocast(x.device.type, dtype=torch.bfloat16):
            return net(padded)[:n].to(x.dtype)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        """World points [N x 3] -> unit cube [N x 3]."""
        return (x - self.aabb[0]) / (self.aabb[1] - self.aabb[0])

    def _encode(self, x: torch.Tensor, radii: torch.Tensor | None) -> torch.Tensor:
        feats = self.encoding(self.normalize(x))
        if radii is not None:
            # Integrated hash features (Zip-NeRF style): a level whose cells are smaller than the
            # cone footprint is down-weighted by erf(1 / sqrt(8 r^2 N^2)) instead of aliasing.
            r = (radii / self.extent).clamp(min=1e-8)[:, None]
            w = torch.erf(1.0 / torch.sqrt(8 * (r * self.encoding.resolutions[None]) ** 2))
            f = self.encoding.features_per_level
            feats = (feats.reshape(x.shape[0], -1, f) * w[..., None]).reshape(x.shape[0], -1)
        return feats

    def geometry(self, x: torch.Tensor, radii: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """World points [N x 3] -> (geometry [N], geo features [N x G])."""
        # A signed distance needs more than bfloat16's 8 bits near its zero level (the mesh and the Eikonal term).
        h = self._run(self.geo_mlp, self._encode(x, radii), mixed=self.config.mode == "density")
        raw, feat = h[:, 0], h[:, 1:]
        if self.config.mode == "density":
            # Density per unit of the box size (as Instant-NGP's unit cube): a large scene starts
            # as transparent as a small one instead of fogging up within metres of the camera.
            return torch.exp(torch.clamp(raw - 1.0, max=15.0)) / self.extent, feat
        # SDF in metres; the small positive bias starts with free space so rays see no surface yet.
        return (raw + 0.05) * self.extent, feat

    def sdf_with_gradient(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """SDF [N] and its spatial gradient [N x 3] (for the Eikonal loss; keeps the graph)."""
        x = x.detach().requires_grad_(True)
        with torch.enable_grad():
            sdf, _ = self.geometry(x)
            (grad,) = torch.autograd.grad(sdf.sum(), x, create_graph=True)
        return sdf, grad

    def _appearance_codes(self, image_idx: torch.Tensor) -> torch.Tensor:
        """Image index [N] (long) -> appearance codes [N x A]. An index past the table (a view no training image
        gave: held-out or novel) gets the mean code of the trained images, as nerfacto renders such views; the
        code of one particular image would paint its exposure and colour cast onto every novel view."""
        table = self.appearance.weight
        codes = self.appearance(image_idx.clamp(0, table.shape[0] - 1))
        unseen = image_idx >= table.shape[0]
        if bool(unseen.any()):
            trained = table.detach().abs().sum(dim=1) > 0  # rows start at zero: untouched slots are not averaged
            mean = table[trained].mean(dim=0) if bool(trained.any()) else torch.zeros_like(table[0])
            codes = torch.where(unseen[:, None], mean[None], codes)
        return codes

    def forward(
        self,
        x: torch.Tensor,
        d: torch.Tensor,
        image_idx: torch.Tensor,
        *,
        radii: torch.Tensor | None = None,
        want_rgb: bool = True,
        want_ambient: bool = False,
    ) -> FieldOutputs:
        """Points [N x 3], unit directions [N x 3], image index [N] (long) -> FieldOutputs."""
        geo, feat = self.geometry(x, radii)
        head_in = torch.cat([feat, sh_encoding(d)], dim=-1)
        rgb = torch.zeros(x.shape[0], 3, dtype=x.dtype, device=x.device)
        if want_rgb:
            app_in = head_in
            if self.appearance is not None:
                app_in = torch.cat([head_in, self._appearance_codes(image_idx)], dim=-1)
            rgb = torch.sigmoid(self._run(self.rgb_mlp, app_in))
        ambient = None
        if want_ambient and self.ambient_mlp is not None:
            ambient = torch.sigmoid(self._run(self.ambient_mlp, head_in))[:, 0]
        return FieldOutputs(geometry=geo, rgb=rgb, ambient=ambient)
