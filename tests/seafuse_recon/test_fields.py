"""Hash encoding gradients and the field heads."""

import torch

from seafuse_recon.config import FieldConfig
from seafuse_recon.fields import HashEncoding, ReconField, WaterMedium, hash_native
from seafuse_recon.fields.vanilla import positional_encoding


def test_hash_encoding_gradcheck_wrt_points_and_table():
    enc = HashEncoding(num_levels=3, log2_hashmap_size=10, base_resolution=2, max_resolution=40).double()
    assert 0 < enc.num_dense < 3, "test must cover both dense and hashed levels"
    x = torch.rand(6, 3, dtype=torch.float64).mul(0.9).add(0.05).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda p: enc(p), (x,), eps=1e-6, atol=1e-5)
    table = enc.table.detach().clone().requires_grad_(True)

    def f(t):
        return torch.func.functional_call(enc, {"table": t}, (x.detach(),))

    assert torch.autograd.gradcheck(f, (table,), eps=1e-6, atol=1e-5)


def test_fused_hash_encoding_matches_pytorch_values_and_table_gradient():
    enc = HashEncoding(num_levels=4, log2_hashmap_size=10, base_resolution=4, max_resolution=64)
    assert 0 < enc.num_dense < 4, "test must cover both dense and hashed levels"
    assert hash_native.kernel() is not None, "the fused kernel must build here (g++ and ninja are installed)"
    enc.level_weights.copy_(torch.tensor([1.0, 0.5, 1.0, 0.25]))
    x = torch.rand(500, 3, generator=torch.Generator().manual_seed(0)) * 1.2 - 0.1  # some outside [0, 1]^3
    results = []
    for fused in (False, True):
        enc.use_fused, enc.table.grad = fused, None
        out = enc(x)
        (out * torch.linspace(-1, 1, out.numel()).reshape(out.shape)).sum().backward()
        results.append((out.detach(), enc.table.grad.clone()))
    assert hash_native.applies(x, enc.table) and not hash_native.applies(x.requires_grad_(True), enc.table)
    (ref_out, ref_grad), (out, grad) = results
    assert torch.allclose(out, ref_out, atol=1e-6) and torch.allclose(grad, ref_grad, atol=1e-6)
    assert ref_grad.abs().sum() > 0


def test_mixed_precision_runs_the_mlps_in_bf16_but_keeps_the_sdf_float32():
    """Density: bf16 MLPs close to float32 (and different from it where the CPU has bf16); SDF: the same geometry."""
    from seafuse_recon.fields.field import native_bf16

    aabb = torch.tensor([[-1.0, -1, -1], [1, 1, 1]])
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(5000, 3, generator=gen) * 2 - 1
    d = torch.nn.functional.normalize(torch.randn(5000, 3, generator=gen), dim=-1)
    idx = torch.zeros(5000, dtype=torch.long)
    for mode in ("density", "sdf"):
        torch.manual_seed(0)
        f = ReconField(FieldConfig(mode=mode, num_levels=4, log2_hashmap_size=12), aabb=aabb, num_images=1)
        outs = []
        for mixed in (False, True):
            f.config.mixed_precision = mixed
            with torch.no_grad():
                outs.append(f(x, d, idx))
        full, half = outs
        assert torch.allclose(half.rgb, full.rgb, atol=2e-2)
        if mode == "sdf":
            assert torch.equal(half.geometry, full.geometry)
        else:
            assert torch.allclose(half.geometry, full.geometry, rtol=5e-2)
            assert torch.equal(half.geometry, full.geometry) != native_bf16("cpu")


def test_hash_encoding_interpolates_vertex_values():
    enc = HashEncoding(num_levels=1, features_per_level=1, log2_hashmap_size=10, base_resolution=4, max_resolution=4)
    with torch.no_grad():
        enc.table.zero_()
        # Dense level: vertex (i, j, k) -> i + j * 5 + k * 25; put value 1 at vertex (1, 0, 0).
        enc.table[1] = 1.0
    x = torch.tensor([[0.25, 0.0, 0.0], [0.125, 0.0, 0.0], [0.5, 0.0, 0.0]])
    out = enc(x)[:, 0]
    assert torch.allclose(out, torch.tensor([1.0, 0.5, 0.0]), atol=1e-6)


def test_coarse_to_fine_masks_fine_levels():
    enc = HashEncoding(num_levels=4, log2_hashmap_size=10, base_resolution=2, max_resolution=16)
    enc.set_progress(0.0)
    assert enc.level_weights.tolist() == [1.0, 0.0, 0.0, 0.0]
    enc.set_progress(1.0)
    assert enc.level_weights.tolist() == [1.0, 1.0, 1.0, 1.0]


def test_field_modes_ambient_head_and_sdf_gradient():
    aabb = torch.tensor([[-1.0, -1, -1], [1, 1, 1]])
    for mode in ("density", "sdf"):
        f = ReconField(FieldConfig(mode=mode, num_levels=4, log2_hashmap_size=12), aabb=aabb, num_images=3)
        x = torch.rand(10, 3) * 2 - 1
        d = torch.nn.functional.normalize(torch.randn(10, 3), dim=-1)
        out = f(x, d, torch.zeros(10, dtype=torch.long), want_ambient=True)
        assert out.rgb.shape == (10, 3) and out.ambient.shape == (10,)
        if mode == "density":
            assert (out.geometry > 0).all()
    f, x = f.double(), x.double()
    _, grad = f.sdf_with_gradient(x)
    eps = torch.tensor([1e-7, 0, 0], dtype=torch.float64)
    num = (f.geometry(x + eps)[0] - f.geometry(x - eps)[0]) / 2e-7
    assert torch.allclose(grad[:, 0], num, rtol=1e-4, atol=1e-7)


def test_integrated_positional_encoding_damps_high_frequencies():
    x = torch.zeros(1, 3)
    small = positional_encoding(x, 4, var=torch.full((1, 3), 1e-6))
    big = positional_encoding(x, 4, var=torch.full((1, 3), 10.0))
    # cos terms at zero mean: ~1 with small variance, ~0 at the highest frequency with a large one.
    assert small[0, -1] > 0.99 and big[0, -1] < 1e-3


def test_water_medium_attenuates_with_range():
    water = WaterMedium()
    rgb = torch.ones(2, 3)
    out = water(rgb, torch.tensor([1.0, 50.0]), torch.ones(2))
    b_inf = torch.sigmoid(water.b_inf_logit)
    assert (out[0] > out[1]).all()
    assert torch.allclose(out[1], b_inf + (1 - b_inf) * torch.exp(-water.log_beta_d.exp() * 50), atol=0.05)


def test_a_novel_view_gets_the_mean_appearance_of_the_trained_images():
    aabb = torch.tensor([[-1.0, -1, -1], [1, 1, 1]])
    f = ReconField(FieldConfig(num_levels=4, log2_hashmap_size=12, appearance_dim=2), aabb=aabb, num_images=3)
    with torch.no_grad():
        f.appearance.weight[:2] = torch.tensor([[1.0, 3.0], [3.0, 5.0]])  # slot 2 never trained: still zero
    codes = f._appearance_codes(torch.tensor([0, 1, 3]))
    assert torch.equal(codes, torch.tensor([[1.0, 3.0], [3.0, 5.0], [2.0, 4.0]]))
