"""RCF-Free network (paper 003 Sec. 3): image branch, BEV-Point radar branch, triple-path fusion, head.

Shapes use B = batch, C = channels, Hf x Wf = image feature map, Zf = FV rows, D = range bins,
Gx x Gy = output BEV grid (rows along x forward, columns along y left-to-right), K = classes.
The only geometry the network knows is the nominal co-located mounting (camera looking along +x
with a nominal horizontal FOV): no extrinsic calibration enters the forward pass. The one exception
is `model.lift = 'calibrated'` (`CalibratedLift`), the calibration-dependent baseline of the bench.
"""

from __future__ import annotations

import copy
import math

import torch
import torch.nn.functional as F  # noqa: N812 (PyTorch convention)
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from seafuse_fusion.detector.config import DetectorConfig

# Head channels: objectness, K class logits, then 8 box terms.
BOX_TERMS = ("dx", "dy", "log_l", "log_w", "sin2", "cos2", "z", "log_h")


def conv_bn(cin: int, cout: int, stride: int = 1, k: int = 3) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride, k // 2, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


def fold_batchnorm(module: nn.Module) -> nn.Module:
    """An eval-mode copy of module with the BatchNorm of every conv_bn folded into its convolution:
    the same outputs (to float rounding) with one pass over each feature map less."""
    folded = copy.deepcopy(module).eval()
    for block in folded.modules():
        if isinstance(block, nn.Sequential) and len(block) == 3 and isinstance(block[1], nn.BatchNorm2d):
            block[0] = fuse_conv_bn_eval(block[0], block[1])
            block[1] = nn.Identity()
    return folded


class ImageBackbone(nn.Module):
    """Small CNN trained from scratch: [B x 3 x H x W] -> [B x C x H/8 x W/8]."""

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            conv_bn(3, 16, 2),
            conv_bn(16, 32, 2),
            conv_bn(32, 32),
            conv_bn(32, channels, 2),
            conv_bn(channels, channels),
        )

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.layers(image)


class ColumnMLP(nn.Module):
    """MLP along the image height of every column: [B x C x Hf x Wf] -> [B x C x out_rows x Wf].

    The view-decoupling MLP of the paper: each image column holds one azimuth, so a learned map
    from image rows to FV rows (or to range bins for BEV) needs no calibration.
    """

    def __init__(self, in_rows: int, out_rows: int, channels: int, hidden: int = 64) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(in_rows, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_rows))
        self.mix = conv_bn(channels, channels, k=1)

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        out = self.mlp(feat.transpose(2, 3)).transpose(2, 3)
        return self.mix(out)


class MobileSelfAttention(nn.Module):
    """Separable self-attention (MAM, Sec. 3.1), O(k) in the number of tokens k.

    y = x + ((sum_i softmax(x W_I)_i (x W_K)_i) * ReLU(x W_V)) W_O, with x = x_o W_shared.
    Input and output [B x C x H x W].
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.shared = nn.Linear(channels, channels)
        self.w_i = nn.Linear(channels, 1)
        self.w_k = nn.Linear(channels, channels)
        self.w_v = nn.Linear(channels, channels)
        self.w_o = nn.Linear(channels, channels)

    def forward(self, feat: torch.Tensor) -> torch.Tensor:
        b, c, h, w = feat.shape
        x = self.shared(feat.flatten(2).transpose(1, 2))  # [B x k x C]
        scores = torch.softmax(self.w_i(x), dim=1)  # context scores [B x k x 1]
        context = (scores * self.w_k(x)).sum(dim=1, keepdim=True)  # context vector [B x 1 x C]
        y = x + self.w_o(context * torch.relu(self.w_v(x)))
        return y.transpose(1, 2).reshape(b, c, h, w)


def cell_centres(cfg: DetectorConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """x and y of every output BEV cell centre, base_link metres: two [Gx x Gy] tensors."""
    g = cfg.grid
    xs = g.x_max - (torch.arange(g.cells_x) + 0.5) * g.cell
    ys = g.y_half - (torch.arange(g.cells_y) + 0.5) * g.cell
    return torch.meshgrid(xs, ys, indexing="ij")


def polar_sampling_grid(cfg: DetectorConfig, *, with_range: bool = True) -> torch.Tensor:
    """[1 x Gx x Gy x 2] grid_sample coordinates of each BEV cell in a (range bin, image column) map.

    Column coordinate from the nominal pinhole: u = -tan(azimuth) / tan(hfov / 2) (left = +y = -u);
    row coordinate = range / range_max in [-1, 1]. Cells outside the FOV sample zeros.
    """
    g = cfg.grid
    gx, gy = cell_centres(cfg)
    u = -(gy / gx) / math.tan(math.radians(cfg.model.nominal_hfov_deg) / 2)
    rng = torch.sqrt(gx**2 + gy**2)
    r_max = math.hypot(g.x_max, g.y_half)
    v = 2 * rng / r_max - 1 if with_range else torch.zeros_like(rng)
    return torch.stack([u, v], dim=-1)[None].float()


class CalibratedLift(nn.Module):
    """Calibration-dependent image -> BEV lift: the bench's projection baseline, not RCF-Free.

    Every BEV cell centre, at each height of `model.lift_heights_m`, is projected into the image
    with P = K [R^T | -R^T t] (`augment.camera_projection`: base_link -> network-input pixels) and
    the image features there are sampled (ImVoxelNet / BEVFusion style; zeros outside the image or
    behind the camera); a 1x1 conv mixes the heights. A wrong calibration samples the wrong pixels.
    """

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        m = cfg.model
        gx, gy = cell_centres(cfg)
        pts = [torch.stack([gx, gy, torch.full_like(gx, z), torch.ones_like(gx)], -1) for z in m.lift_heights_m]
        self.register_buffer("points", torch.stack(pts).float(), persistent=False)  # [Nh x Gx x Gy x 4]
        self.size = (m.image_width, m.image_height)
        self.mix = conv_bn(m.channels * len(m.lift_heights_m), m.channels, k=1)

    def sample_grid(self, projection: torch.Tensor) -> torch.Tensor:
        """projection [B x 3 x 4] -> grid_sample coordinates [B x Nh x Gx x Gy x 2] (2 = off-image)."""
        uvw = torch.einsum("bij,hxyj->bhxyi", projection, self.points)
        depth = uvw[..., 2]
        w, h = self.size
        u = (uvw[..., 0] / depth.clamp(min=1e-3) + 0.5) / w * 2 - 1
        v = (uvw[..., 1] / depth.clamp(min=1e-3) + 0.5) / h * 2 - 1
        grid = torch.stack([u, v], -1)
        return torch.where((depth > 0.1)[..., None], grid, torch.full_like(grid, 2.0))

    def forward(self, feat: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        """feat [B x C x Hf x Wf], grid [B x Nh x Gx x Gy x 2] (`sample_grid`) -> image BEV [B x C x Gx x Gy]."""
        b, nh, gx, gy, _ = grid.shape
        sampled = F.grid_sample(feat, grid.reshape(b, nh * gx, gy, 2), mode="bilinear", padding_mode="zeros",
                                align_corners=False)  # fmt: skip
        return self.mix(sampled.reshape(b, feat.shape[1] * nh, gx, gy))


class RadarBranch(nn.Module):
    """CNN on the BEV-Point raster: [B x C_r x S x S] (C_r = encoder.channels) over [-R, R]^2 -> [B x C x Gx x Gy] (forward area).

    Only the window of the raster under the detection grid (plus a margin for the receptive
    field) goes through the CNN: the rear half of [-R, R]^2 is never detected from.
    """

    MARGIN = 8  # raster cells of context kept around the grid window

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        c = cfg.model.channels
        raster_cell = 2 * cfg.encoder.range_m / cfg.encoder.size
        ratio = cfg.grid.cell / raster_cell
        n_down = round(math.log2(ratio))
        if n_down < 0 or not math.isclose(2**n_down, ratio, rel_tol=1e-6):
            raise ValueError(f"grid cell {cfg.grid.cell} m must be a power-of-two multiple of the raster cell")
        layers, cin = [], cfg.encoder.channels
        for i in range(n_down):
            cout = min(c, 24 * (i + 1))
            layers.append(conv_bn(cin, cout, 2))
            cin = cout
        layers += [conv_bn(cin, c), conv_bn(c, c), conv_bn(c, c)]
        self.layers = nn.Sequential(*layers)
        half, m = cfg.encoder.size // 2, self.MARGIN
        rows, cols = round(cfg.grid.x_max / raster_cell), round(2 * cfg.grid.y_half / raster_cell)
        self.window = (half - rows - m, half + m, half - cols // 2 - m, half + cols // 2 + m)
        self.crop = m // 2**n_down
        self.cells = (cfg.grid.cells_x, cfg.grid.cells_y)

    def forward(self, raster: torch.Tensor) -> torch.Tensor:
        r0, r1, c0, c1 = self.window
        # Zero-pad where the margin leaves the raster (grid edge == raster edge).
        pad = (max(0, -c0), max(0, c1 - raster.shape[3]), max(0, -r0), max(0, r1 - raster.shape[2]))
        raster = F.pad(raster, pad)
        r0, r1, c0, c1 = r0 + pad[2], r1 + pad[2], c0 + pad[0], c1 + pad[0]
        feat = self.layers(raster[:, :, r0:r1, c0:c1])
        k = self.crop
        return feat[:, :, k : k + self.cells[0], k : k + self.cells[1]]


class BevCrossAttention(nn.Module):
    """F_out = F_q + CrossAtt(F_q, F_kv) with softmax(Q K^T / sqrt(d)) V over BEV cells (Sec. 3.3).

    Queries are the radar BEV cells (the residual keeps the radar features), keys/values the
    image BEV cells (2x pooled to bound the cost); learned positional embeddings on both. With
    pool > 1 queries and keys are pooled by that factor more and the attended features are
    upsampled back to the grid before the residual (large grids: the cost falls with pool^4).
    """

    def __init__(self, channels: int, attn_dim: int, cells: tuple[int, int], pool: int = 1) -> None:
        super().__init__()
        self.pos = nn.Parameter(torch.zeros(1, channels, *cells))
        nn.init.normal_(self.pos, std=0.02)
        self.q = nn.Conv2d(channels, attn_dim, 1)
        self.k = nn.Conv2d(channels, attn_dim, 1)
        self.v = nn.Conv2d(channels, channels, 1)
        self.out = nn.Conv2d(channels, channels, 1)
        self.scale = attn_dim**-0.5
        self.pool = pool

    def forward(self, query_bev: torch.Tensor, kv_bev: torch.Tensor) -> torch.Tensor:
        b, c, h, w = query_bev.shape
        query = query_bev + self.pos
        if self.pool > 1:
            query = F.avg_pool2d(query, self.pool)
        q = self.q(query).flatten(2).transpose(1, 2)  # [B x HW/pool^2 x d]
        kv = F.avg_pool2d(kv_bev + self.pos, 2 * self.pool)
        k = self.k(kv).flatten(2)  # [B x d x HW/(2 pool)^2]
        v = self.v(kv).flatten(2).transpose(1, 2)  # [B x HW/(2 pool)^2 x C]
        att = torch.softmax(q @ k * self.scale, dim=-1)
        fused = (att @ v).transpose(1, 2).reshape(b, c, h // self.pool, w // self.pool)
        if self.pool > 1:
            fused = F.interpolate(fused, size=(h, w), mode="bilinear", align_corners=False)
        return query_bev + self.out(fused)


class SimilarityCrossFusion(nn.Module):
    """SCF (Sec. 3.3): f_c = MeanPool_z(f_fv); s_ij = <f_c,i, f_bev,ij>; f_e = Conv([f_bev, s * f_c]).

    The FV column of each BEV cell is the one at the cell's azimuth (nominal mounting), so f_c is
    pushed along the depth of its column (CPF) and weighted by its similarity (SGF).
    """

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        c = cfg.model.channels
        self.register_buffer("grid", polar_sampling_grid(cfg, with_range=False), persistent=False)
        self.fuse = nn.Sequential(conv_bn(2 * c, c), conv_bn(c, c))
        self.scale = c**-0.5

    def forward(self, fv: torch.Tensor, bev: torch.Tensor, grid: torch.Tensor | None = None) -> torch.Tensor:
        """grid [B x Gx x Gy x 2]: the FV column of each cell; None = the nominal mounting's."""
        f_c = fv.mean(dim=2, keepdim=True)  # [B x C x 1 x Wf]
        grid = self.grid.expand(bev.shape[0], -1, -1, -1) if grid is None else grid
        f_c = F.grid_sample(f_c, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        s = torch.sigmoid((f_c * bev).sum(dim=1, keepdim=True) * self.scale)  # [B x 1 x Gx x Gy]
        return self.fuse(torch.cat([bev, s * f_c], dim=1))


class DetectionHead(nn.Module):
    """Per BEV cell: objectness, K class logits and 8 box terms -> [B x (1 + K + 8) x Gx x Gy]."""

    def __init__(self, channels: int, num_classes: int) -> None:
        super().__init__()
        self.body = conv_bn(channels, channels)
        self.out = nn.Conv2d(channels, 1 + num_classes + len(BOX_TERMS), 1)
        nn.init.constant_(self.out.bias[:1], -4.0)  # rare objects: start with low objectness

    def forward(self, bev: torch.Tensor) -> torch.Tensor:
        return self.out(self.body(bev))


class RCFFree(nn.Module):
    """The full network; forward returns a dict of raw maps (see `forward`)."""

    def __init__(self, cfg: DetectorConfig) -> None:
        super().__init__()
        m, k = cfg.model, len(cfg.classes)
        self.cfg = cfg
        c, hf = m.channels, m.image_height // 8
        if m.use_camera:
            self.backbone = ImageBackbone(c)
            self.to_fv = ColumnMLP(hf, m.fv_rows, c)
            if m.lift == "calibrated":
                self.lift = CalibratedLift(cfg)
            else:
                self.to_polar_bev = ColumnMLP(hf, m.depth_bins, c)
                self.register_buffer("polar_grid", polar_sampling_grid(cfg), persistent=False)
            self.mam = MobileSelfAttention(c) if m.use_mam else nn.Identity()
            self.fv_mask = nn.Conv2d(c, k + 1, 1)
            self.bev_mask = nn.Conv2d(c, k + 1, 1)
        cells = (cfg.grid.cells_x, cfg.grid.cells_y)
        self.radar = RadarBranch(cfg) if m.use_radar else None
        self.triple = m.fusion == "triple" and m.use_camera
        if self.triple:
            if m.use_radar:
                self.cross = BevCrossAttention(c, m.attn_dim, cells, m.attn_pool)
            self.scf = SimilarityCrossFusion(cfg)
        else:
            self.concat = conv_bn(c * (int(m.use_radar) + int(m.use_camera)), c)
        self.head = DetectionHead(c, k)

    def image_views(
        self, image: torch.Tensor, lift_grid: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """[B x 3 x H x W] in [0, 1] -> FV features [B x C x Zf x Wf], image BEV [B x C x Gx x Gy].
        lift_grid: the calibrated lift's `sample_grid` (that baseline only)."""
        feat = self.backbone(image - 0.5)
        fv = self.mam(self.to_fv(feat))
        if lift_grid is not None:
            return fv, self.lift(feat, lift_grid)
        polar = self.to_polar_bev(feat)  # [B x C x D x Wf]: range bins x azimuth columns
        grid = self.polar_grid.expand(image.shape[0], -1, -1, -1)
        bev = F.grid_sample(polar, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        return fv, bev

    def forward(self, image: torch.Tensor, raster: torch.Tensor | None = None,
                projection: torch.Tensor | None = None) -> dict[str, torch.Tensor]:  # fmt: skip
        """image [B x 3 x H x W] in [0, 1], raster [B x C_r x S x S] BEV-Point channels in [0, 1],
        projection [B x 3 x 4] base_link -> pixels: read only by the calibrated-lift baseline
        (`model.lift = 'calibrated'`, which requires it); RCF-Free ignores it.

        Returns head [B x (1+K+8) x Gx x Gy] and, with the image branch, fv_mask [B x (K+1) x Zf x Wf],
        bev_mask [B x (K+1) x Gx x Gy].
        """
        radar_bev = None
        if self.radar is not None:
            if raster is None:
                raster = image.new_zeros(image.shape[0], self.cfg.encoder.channels, self.cfg.encoder.size,
                                         self.cfg.encoder.size)  # fmt: skip
            radar_bev = self.radar(raster)
        if not self.cfg.model.use_camera:
            return {"head": self.head(self.concat(radar_bev))}
        lift_grid = None
        if self.cfg.model.lift == "calibrated":
            if projection is None:
                raise ValueError("model.lift 'calibrated' needs the camera projection [B x 3 x 4]")
            lift_grid = self.lift.sample_grid(projection)  # [B x Nh x Gx x Gy x 2], used twice below
        fv, img_bev = self.image_views(image, lift_grid)
        out = {"fv_mask": self.fv_mask(fv), "bev_mask": self.bev_mask(img_bev)}
        if self.triple:
            bev = self.cross(radar_bev, img_bev) if radar_bev is not None else img_bev
            # The calibrated baseline finds a cell's FV column by projecting it (water level) too.
            column = None
            if lift_grid is not None:
                column = lift_grid[:, 0].clone()
                column[..., 1] = torch.where(column[..., 0].abs() <= 1, 0.0, 2.0)
            bev = self.scf(fv, bev, column)
        else:
            bev = self.concat(torch.cat([radar_bev, img_bev], 1) if radar_bev is not None else img_bev)
        out["head"] = self.head(bev)
        return out


def decode(head: torch.Tensor, cfg: DetectorConfig) -> dict[str, torch.Tensor]:
    """Raw head [B x (1+K+8) x Gx x Gy] -> per-cell boxes.

    Returns obj [B x G], cls [B x G x K] probabilities, boxes [B x G x 5] (x, y, l, w, yaw), z, h [B x G].
    """
    k = len(cfg.classes)
    g = cfg.grid
    b = head.shape[0]
    flat = head.flatten(2).transpose(1, 2)  # [B x G x ch]
    cx, cy = (t.to(head.device).reshape(1, -1) for t in cell_centres(cfg))
    t = flat[..., 1 + k :]
    # Offsets in cells, unbounded: interior cells of a boat regress a centre several cells away.
    x = cx + t[..., 0] * g.cell
    y = cy + t[..., 1] * g.cell
    size = 2.0 * torch.exp(t[..., 2:4].clamp(-5, 4))  # 2 m at init: between buoys and boats
    yaw = 0.5 * torch.atan2(t[..., 4], t[..., 5])
    boxes = torch.stack([x, y, size[..., 0], size[..., 1], yaw], -1)
    return {
        "obj": torch.sigmoid(flat[..., 0]),
        "cls": torch.sigmoid(flat[..., 1 : 1 + k]),
        "boxes": boxes.reshape(b, -1, 5),
        "z": t[..., 6],
        "h": torch.exp(t[..., 7].clamp(-4, 4)),
    }
