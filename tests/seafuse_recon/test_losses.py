"""Loss terms against hand-computed values on analytic fields, and the SDF depth prior training a real field."""

import torch

from seafuse_recon.config import FieldConfig
from seafuse_recon.fields import ReconField
from seafuse_recon.losses import chamfer_loss, depth_loss, sdf_depth_loss


class PlaneField:
    """Analytic SDF of the plane z = height in the box [-20, 20]^3 (metres)."""

    def __init__(self, height: float) -> None:
        self.aabb = torch.tensor([[-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]])
        self.height = height

    def geometry(self, x: torch.Tensor):
        return x[:, 2] - self.height, None


def _down_rays(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """n rays from 10 m above the ground plane z = 0, 30 deg off nadir in varied azimuths."""
    az = torch.linspace(0, 6.0, n)
    tilt = torch.tensor(0.5236)
    d = torch.stack([torch.sin(tilt) * torch.cos(az), torch.sin(tilt) * torch.sin(az), -torch.cos(tilt).expand(n)], 1)
    origins = torch.tensor([[0.0, 0.0, 10.0]]).expand(n, 3)
    return origins, d, 10.0 / torch.cos(tilt).expand(n)


def test_sdf_depth_loss_is_zero_for_the_true_surface_and_measures_an_offset():
    origins, d, hit_t = _down_rays(64)
    gen = torch.Generator().manual_seed(0)
    assert sdf_depth_loss(PlaneField(0.0), origins, d, hit_t, gen).item() < 1e-5
    # Zero level floating 2 m above the ground: |phi(hit)| = 2 m, and front samples within 2 m of the
    # hit get negative phi (free space marked solid).
    floating = sdf_depth_loss(PlaneField(2.0), origins, d, hit_t, gen).item()
    assert 2.0 < floating < 4.0
    # A zero level 2 m below breaks the bound phi <= delta: phi = delta cos(30 deg) + 2 in front.
    sunk = sdf_depth_loss(PlaneField(-2.0), origins, d, hit_t, gen).item()
    assert 3.5 < sunk < 4.0


class SlabFloaterField(PlaneField):
    """The ground plane z = 0 plus a solid 4 m slab floating at 5 < z < 9 (a floater below a sensor at 10 m)."""

    def geometry(self, x: torch.Tensor):
        return torch.minimum(x[:, 2], (x[:, 2] - 7.0).abs() - 2.0), None


def test_free_space_sample_penalises_a_floater_near_the_sensor():
    origins, d, hit_t = _down_rays(4096)
    assert sdf_depth_loss(PlaneField(0.0), origins, d, hit_t, torch.Generator().manual_seed(0),
                          free_space_weight=1.0).item() < 1e-5  # fmt: skip
    floater = SlabFloaterField(0.0)
    near = sdf_depth_loss(floater, origins, d, hit_t, torch.Generator().manual_seed(0)).item()
    both = sdf_depth_loss(floater, origins, d, hit_t, torch.Generator().manual_seed(0), free_space_weight=1.0).item()
    # Same seed: the near-surface samples are identical, so the difference is the uniform sample's
    # term. A point a fraction s of the way back from the hit sits at z = 10 s, and inside the slab
    # phi = |z - 7| - 2 < 0 < delta: E = int_0^1 relu(2 - |10 s - 7|) ds = 0.4.
    assert abs((both - near) - 0.4) < 0.05


def test_sdf_depth_loss_pulls_a_hash_field_onto_the_measured_surface():
    torch.manual_seed(0)
    field = ReconField(FieldConfig(mode="sdf", num_levels=4, log2_hashmap_size=10, max_resolution=32),
                       aabb=torch.tensor([[-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]]), num_images=1)  # fmt: skip
    opt = torch.optim.Adam(field.parameters(), lr=1e-2)
    origins, d, hit_t = _down_rays(256)
    gen = torch.Generator().manual_seed(0)
    hits = origins + hit_t[:, None] * d
    # Start from a zero level floating 3 m above the measured ground (phi = z - 3).
    for _ in range(200):
        x = (torch.rand(512, 3, generator=gen) - 0.5) * torch.tensor([30.0, 30.0, 16.0])
        loss = ((field.geometry(x)[0] - (x[:, 2] - 3.0)) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        before = field.geometry(hits)[0].abs().mean().item()
    for _ in range(150):
        loss = sdf_depth_loss(field, origins, d, hit_t, gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        residual = field.geometry(hits)[0].abs().mean().item()
        front = field.geometry(hits - 3.0 * d)[0]
    assert before > 2.0 and residual < 0.25 * before
    # 3 m in front of the surface along the ray: free space, at most 3 m from the plane.
    assert (front > 0).float().mean() > 0.9 and (front < 3.2).float().mean() > 0.9


def test_depth_and_chamfer_losses_hand_computed():
    pred, target = torch.tensor([1.0, 2.0, 5.0]), torch.tensor([1.5, 2.0, 0.0])
    assert depth_loss(pred, target, target > 0).item() == 0.25
    assert depth_loss(pred, target, torch.zeros(3, dtype=torch.bool)).item() == 0.0
    a = torch.tensor([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    b = torch.tensor([[0.0, 0.0, 0.5]])
    # a -> b: 0.5 and sqrt(1.25); b -> a: 0.5.
    assert abs(chamfer_loss(a, b).item() - 0.5 * ((0.5 + 1.25**0.5) / 2 + 0.5)) < 1e-6
