"""The matcher network, LightGlue-style small modules (paper 000 Sec. 3.4, eqs. 9-12).

LocalFeatureNet  : SuperPoint-like keypoint scores + local descriptors at stride 8.
SemanticNet      : a wider-context dense descriptor map standing in for DINOv2 (stride 16).
PositionalEncoder: MLP on normalised keypoint coordinates (added to queries/keys, never values).
SelfBlock        : self-attention within one image + residual MLP update h <- h + MLP([h | dh]).
CandidateCross   : cross-attention over the top-K semantic candidates S only (eqs. 9-12).
CrossModalMatcher: stacks the blocks and scores all pairs with a dual-softmax assignment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F  # noqa: N812
from torch import nn


@dataclass
class ModelConfig:
    """Architecture of the matcher network (stored with every checkpoint)."""

    dim: int = 64
    """Descriptor / attention feature dimension D (paper default 64)."""
    semantic_dim: int = 32
    """Dimension of the dense semantic descriptors g."""
    layers: int = 3
    """Number of (self, cross) attention layer pairs."""
    heads: int = 2
    """Attention heads in self-attention (cross-attention uses a single head of width D)."""
    top_k: int = 16
    """Size K of the candidate set S per keypoint (top-K by semantic cosine similarity)."""
    width: int = 32
    """Base channel width of the CNN backbones."""
    temperature: float = 0.1
    """Dual-softmax temperature."""
    positions: str = "absolute"
    """Positional encoding: 'absolute' (MLP, self- and cross-attention, paper 000) or 'rotary' (self only)."""

    def validate(self) -> None:
        from seafuse_common.config import require

        require(self.dim > 0 and self.dim % self.heads == 0, "model.dim must be > 0 and divisible by model.heads")
        require(self.semantic_dim > 0, "model.semantic_dim must be > 0")
        require(self.layers >= 0, "model.layers must be >= 0")
        require(self.top_k >= 1, "model.top_k must be >= 1")
        require(self.width >= 4, "model.width must be >= 4")
        require(self.temperature > 0, "model.temperature must be > 0")
        require(self.positions in ("absolute", "rotary"), "model.positions must be absolute or rotary")


def conv(cin: int, cout: int, stride: int = 1, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class LocalFeatureNet(nn.Module):
    """Grey image [B x 1 x H x W] -> descriptors [B x D x H/8 x W/8], score logits [B x 1 x H/8 x W/8]."""

    stride = 8

    def __init__(self, dim: int, width: int) -> None:
        super().__init__()
        w = width
        self.encoder = nn.Sequential(
            conv(1, w // 2, 2), conv(w // 2, w, 2), conv(w, w), conv(w, 2 * w, 2), conv(2 * w, 2 * w)
        )
        self.desc_head = nn.Sequential(conv(2 * w, 2 * w), nn.Conv2d(2 * w, dim, 1))
        self.score_head = nn.Sequential(conv(2 * w, w), nn.Conv2d(w, 1, 1))

    def forward(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.encoder(image)
        return self.desc_head(x), self.score_head(x)

    def describe(self, image: torch.Tensor) -> torch.Tensor:
        """Descriptors only, [B x D x H/8 x W/8] (forward's first output without the score head: ~10 % of
        the pass, spent for nothing where no keypoints are selected)."""
        return self.desc_head(self.encoder(image))


class SemanticNet(nn.Module):
    """Grey image [B x 1 x H x W] -> dense semantic descriptors [B x Ds x H/16 x W/16] (unit norm).

    Stride 16 plus dilated convolutions give a receptive field of ~200 px: region-level context
    that survives modality change, used only to choose candidates (DINOv2's role in the paper).
    """

    stride = 16

    def __init__(self, dim: int, width: int) -> None:
        super().__init__()
        w = width
        self.net = nn.Sequential(
            conv(1, w // 2, 2), conv(w // 2, w, 2), conv(w, 2 * w, 2), conv(2 * w, 2 * w, 2),
            conv(2 * w, 2 * w, dilation=2), conv(2 * w, 2 * w, dilation=4), nn.Conv2d(2 * w, dim, 1),
        )  # fmt: skip

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return F.normalize(self.net(image), dim=1)


def sample_map(fmap: torch.Tensor, kpts: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear sample a map [B x C x h x w] at pixel keypoints [B x N x 2] of an image size (W, H) -> [B x N x C]."""
    w, h = size
    grid = torch.stack([(kpts[..., 0] + 0.5) / w * 2 - 1, (kpts[..., 1] + 0.5) / h * 2 - 1], dim=-1)
    out = F.grid_sample(fmap, grid[:, None], mode="bilinear", align_corners=False)
    return out[:, :, 0].transpose(1, 2)


class PositionalEncoder(nn.Module):
    """Normalised coordinates [B x N x 2] in [-1, 1] -> positional embeddings p [B x N x D]."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(2, 2 * dim), nn.ReLU(), nn.Linear(2 * dim, dim))

    def forward(self, xy: torch.Tensor) -> torch.Tensor:
        return self.mlp(xy)


class RotaryEncoder(nn.Module):
    """Coordinates [B x N x 2] -> (cos, sin) [B x 1 x N x Dh] of learned Fourier frequencies (LightGlue):
    q.k of rotated queries and keys depends on the relative position of two keypoints of one image only."""

    def __init__(self, head_dim: int) -> None:
        super().__init__()
        self.freqs = nn.Linear(2, head_dim // 2, bias=False)
        nn.init.normal_(self.freqs.weight, std=1.0)

    def forward(self, xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        angle = self.freqs(xy).repeat_interleave(2, dim=-1)[:, None]
        return torch.cos(angle), torch.sin(angle)


def apply_rotary(t: torch.Tensor, rot: tuple[torch.Tensor, torch.Tensor]) -> torch.Tensor:
    """Rotate feature pairs of t [B x H x N x Dh] by the angles in rot."""
    pairs = t.unflatten(-1, (-1, 2))
    half = torch.stack([-pairs[..., 1], pairs[..., 0]], dim=-1).flatten(-2)
    return t * rot[0] + half * rot[1]


def xavier_linear(din: int, dout: int) -> nn.Linear:
    layer = nn.Linear(din, dout)
    nn.init.xavier_uniform_(layer.weight)  # paper: Xavier uniform initialisation of W^q, W^k, W^v
    nn.init.zeros_(layer.bias)
    return layer


class ResidualUpdate(nn.Module):
    """h <- h + MLP([h | dh])  (eq. 12)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(2 * dim, 2 * dim), nn.LayerNorm(2 * dim), nn.GELU(), nn.Linear(2 * dim, dim))

    def forward(self, h: torch.Tensor, dh: torch.Tensor) -> torch.Tensor:
        return h + self.mlp(torch.cat([h, dh], dim=-1))


class SelfBlock(nn.Module):
    """Multi-head self-attention within one image; positions enter queries and keys only."""

    def __init__(self, dim: int, heads: int) -> None:
        super().__init__()
        self.heads = heads
        self.q, self.k, self.v = xavier_linear(dim, dim), xavier_linear(dim, dim), xavier_linear(dim, dim)
        self.out = xavier_linear(dim, dim)
        self.update = ResidualUpdate(dim)

    def forward(self, h: torch.Tensor, p, mask: torch.Tensor | None = None) -> torch.Tensor:
        """h [B x N x D]; p: embeddings [B x N x D] or rotary (cos, sin); mask [B x N] (True = valid)."""
        b, n, d = h.shape
        split = lambda t: t.view(b, n, self.heads, d // self.heads).transpose(1, 2)  # noqa: E731
        if isinstance(p, tuple):
            q, k, v = apply_rotary(split(self.q(h)), p), apply_rotary(split(self.k(h)), p), split(self.v(h))
        else:
            q, k, v = split(self.q(h + p)), split(self.k(h + p)), split(self.v(h))
        attn_mask = None if mask is None else mask[:, None, None, :]
        dh = F.scaled_dot_product_attention(q, k, v, attn_mask=attn_mask)
        return self.update(h, self.out(dh.transpose(1, 2).reshape(b, n, d)))


class CandidateCross(nn.Module):
    """Cross-attention of each keypoint of A over its K candidates S in B (eqs. 9-12)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.q, self.k, self.v = xavier_linear(dim, dim), xavier_linear(dim, dim), xavier_linear(dim, dim)
        self.update = ResidualUpdate(dim)

    def forward(
        self, h_a: torch.Tensor, p_a: torch.Tensor, h_b: torch.Tensor, p_b: torch.Tensor, cand: torch.Tensor
    ) -> torch.Tensor:
        """h_a, p_a [B x N x D]; h_b, p_b [B x M x D]; cand [B x N x K] indices into M -> h_a [B x N x D].

        q_i = W^q (h_i + p_i), k^S = W^k (h^S + p^S), v^S = W^v h^S; softmax over the K candidates.
        """
        b, n, k = cand.shape
        d = h_a.shape[-1]
        q = self.q(h_a if p_a is None else h_a + p_a)  # [B x N x D]; p None: no positions (rotary model)
        keys = self.k(h_b if p_b is None else h_b + p_b)  # project once per keypoint of B, then gather: [B x M x D]
        values = self.v(h_b)
        idx = cand.reshape(b, n * k, 1).expand(-1, -1, d)
        k_s = torch.gather(keys, 1, idx).view(b, n, k, d)
        v_s = torch.gather(values, 1, idx).view(b, n, k, d)
        attn = torch.softmax(torch.einsum("bnd,bnkd->bnk", q, k_s) / math.sqrt(d), dim=-1)
        dh = torch.einsum("bnk,bnkd->bnd", attn, v_s)
        return self.update(h_a, dh)


def select_candidates(g_a: torch.Tensor, g_b: torch.Tensor, k: int, mask_b: torch.Tensor | None = None) -> torch.Tensor:
    """Top-K most similar keypoints of B for every keypoint of A by cosine similarity of unit-norm
    semantic descriptors g_a [B x N x Ds], g_b [B x M x Ds] -> indices [B x N x min(K, M)]."""
    sim = torch.einsum("bnc,bmc->bnm", g_a, g_b)
    if mask_b is not None:
        sim = sim.masked_fill(~mask_b[:, None, :], -2.0)
    return sim.topk(min(k, sim.shape[-1]), dim=-1).indices


def dual_softmax(sim: torch.Tensor, temperature: float, mask_a=None, mask_b=None) -> torch.Tensor:
    """Similarity [B x N x M] -> log assignment probabilities log(softmax_row * softmax_col) [B x N x M]."""
    s = sim / temperature
    if mask_a is not None:
        s = s.masked_fill(~mask_a[:, :, None], -1e4)
    if mask_b is not None:
        s = s.masked_fill(~mask_b[:, None, :], -1e4)
    return F.log_softmax(s, dim=2) + F.log_softmax(s, dim=1)


class CrossModalMatcher(nn.Module):
    """Attention matcher over keypoints of two images; returns log assignment [B x N x M]."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        rotary = cfg.positions == "rotary"
        self.posenc = RotaryEncoder(cfg.dim // cfg.heads) if rotary else PositionalEncoder(cfg.dim)
        self.self_blocks = nn.ModuleList(SelfBlock(cfg.dim, cfg.heads) for _ in range(cfg.layers))
        self.cross_blocks = nn.ModuleList(CandidateCross(cfg.dim) for _ in range(cfg.layers))
        self.final = nn.Linear(cfg.dim, cfg.dim)

    def forward(self, a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> torch.Tensor:
        """a, b hold desc [B x N x D], sem [B x N x Ds], xy [B x N x 2] in [-1, 1], mask [B x N] (bool)."""
        h_a, h_b = a["desc"], b["desc"]
        p_a, p_b = self.posenc(a["xy"]), self.posenc(b["xy"])
        c_a, c_b = (None, None) if isinstance(p_a, tuple) else (p_a, p_b)  # positions in cross-attention
        cand_ab = select_candidates(a["sem"], b["sem"], self.cfg.top_k, b.get("mask"))
        cand_ba = select_candidates(b["sem"], a["sem"], self.cfg.top_k, a.get("mask"))
        for self_blk, cross_blk in zip(self.self_blocks, self.cross_blocks):
            h_a, h_b = self_blk(h_a, p_a, a.get("mask")), self_blk(h_b, p_b, b.get("mask"))
            h_a, h_b = cross_blk(h_a, c_a, h_b, c_b, cand_ab), cross_blk(h_b, c_b, h_a, c_a, cand_ba)
        f_a = F.normalize(self.final(h_a), dim=-1)
        f_b = F.normalize(self.final(h_b), dim=-1)
        sim = torch.einsum("bnd,bmd->bnm", f_a, f_b)
        return dual_softmax(sim, self.cfg.temperature, a.get("mask"), b.get("mask"))


class MatcherNet(nn.Module):
    """Backbones + matcher: everything a checkpoint holds."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.local = LocalFeatureNet(cfg.dim, cfg.width)
        self.semantic = SemanticNet(cfg.semantic_dim, cfg.width)
        self.matcher = CrossModalMatcher(cfg)

    def features(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        """Image [B x 1 x H x W] -> dense maps: desc [B x D x h x w] (unit norm), score [B x 1 x h x w],
        sem [B x Ds x h' x w'], and keypoints at every stride-8 cell centre xy_px [B x (h*w) x 2]."""
        desc, score = self.local(image)
        sem = self.semantic(image)
        bsz, _, h, w = desc.shape
        ys, xs = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
        s = LocalFeatureNet.stride
        xy = torch.stack([xs, ys], dim=-1).reshape(1, -1, 2).float() * s + (s - 1) / 2.0
        return {"desc": F.normalize(desc, dim=1), "score": score, "sem": sem, "xy_px": xy.expand(bsz, -1, -1)}


def keypoint_set(
    feats: dict[str, torch.Tensor], size: tuple[int, int], index: torch.Tensor | None = None
) -> dict[str, torch.Tensor]:
    """Dense maps -> per-keypoint tensors for the matcher (optionally a subset `index` [B x N])."""
    desc = feats["desc"].flatten(2).transpose(1, 2)
    score = feats["score"].flatten(1)
    xy = feats["xy_px"]
    if index is not None:
        desc = torch.gather(desc, 1, index[..., None].expand(-1, -1, desc.shape[-1]))
        score = torch.gather(score, 1, index)
        xy = torch.gather(xy, 1, index[..., None].expand(-1, -1, 2))
    w, h = size
    sem = sample_map(feats["sem"], xy, size)
    xy_norm = torch.stack([xy[..., 0] / w * 2 - 1, xy[..., 1] / h * 2 - 1], dim=-1)
    return {"desc": desc, "sem": F.normalize(sem, dim=-1), "xy": xy_norm, "xy_px": xy, "score": score}


@torch.no_grad()
def fuse_batchnorm(module: torch.nn.Module) -> torch.nn.Module:
    """Fold every eval-mode BatchNorm2d into the preceding Conv2d (same outputs, ~35 % less CPU time)."""
    for seq in module.modules():
        if not isinstance(seq, torch.nn.Sequential):
            continue
        layers = list(seq)
        for i in range(len(layers) - 1):
            conv, bn = layers[i], layers[i + 1]
            if isinstance(conv, torch.nn.Conv2d) and isinstance(bn, torch.nn.BatchNorm2d):
                scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
                fused = torch.nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride,
                                        conv.padding, conv.dilation, conv.groups, bias=True)  # fmt: skip
                fused.weight.copy_(conv.weight * scale[:, None, None, None])
                bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
                fused.bias.copy_((bias - bn.running_mean) * scale + bn.bias)
                seq[i], seq[i + 1] = fused, torch.nn.Identity()
    return module
