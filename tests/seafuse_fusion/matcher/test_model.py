import numpy as np
import torch

from seafuse_fusion.matcher.canvas import rot90_matrix
from seafuse_fusion.matcher.model import (
    CandidateCross,
    MatcherNet,
    ModelConfig,
    RotaryEncoder,
    SelfBlock,
    dual_softmax,
    keypoint_set,
    select_candidates,
)


def test_candidate_selection_shapes_and_content():
    torch.manual_seed(0)
    g_b = torch.nn.functional.normalize(torch.randn(2, 50, 8), dim=-1)
    g_a = g_b[:, :30] + 0.01 * torch.randn(2, 30, 8)  # A's keypoint i is B's keypoint i
    cand = select_candidates(g_a, g_b, 5)
    assert cand.shape == (2, 30, 5)
    assert torch.equal(cand[..., 0], torch.arange(30).expand(2, -1))  # most similar first
    mask = torch.ones(2, 50, dtype=torch.bool)
    mask[:, :10] = False
    assert (select_candidates(g_a, g_b, 5, mask) >= 10).all()
    assert select_candidates(g_a, g_b[:, :3], 5).shape == (2, 30, 3)  # K capped by M


@torch.no_grad()
def test_attention_shapes_and_positional_separation():
    torch.manual_seed(0)
    h_a, p_a, h_b, p_b = torch.randn(2, 7, 16), torch.randn(2, 7, 16), torch.randn(2, 9, 16), torch.randn(2, 9, 16)
    assert SelfBlock(16, 2)(h_a, p_a).shape == (2, 7, 16)
    cross = CandidateCross(16)
    cand = torch.randint(0, 9, (2, 7, 4))
    assert cross(h_a, p_a, h_b, p_b, cand).shape == (2, 7, 16)
    # Values carry no positions: with one candidate the attention weight is 1 and p_b cannot matter.
    one = cand[..., :1]
    np.testing.assert_allclose(cross(h_a, p_a, h_b, p_b, one), cross(h_a, p_a, h_b, p_b + 5.0, one), atol=1e-5)
    assert not torch.allclose(cross(h_a, p_a, h_b, p_b, cand), cross(h_a, p_a, h_b, p_b + 5.0, cand))


@torch.no_grad()
def test_rotary_positions_are_relative_and_absent_from_cross_attention():
    torch.manual_seed(0)
    block, enc = SelfBlock(16, 2), RotaryEncoder(8)
    h, xy = torch.randn(1, 7, 16), torch.rand(1, 7, 2) * 2 - 1
    moved = block(h, enc(xy + torch.tensor([0.4, -0.3])))  # the whole image shifted: no absolute position
    np.testing.assert_allclose(block(h, enc(xy)), moved, atol=1e-5)
    assert not torch.allclose(block(h, enc(xy)), block(h, enc(xy.flip(1))), atol=1e-3)  # relative layout counts
    # the rotary matcher gives identical matches when image B's keypoints all move (no "same place" prior)
    net = MatcherNet(ModelConfig(layers=1, positions="rotary")).eval()
    a = {"desc": torch.randn(1, 6, 64), "sem": torch.nn.functional.normalize(torch.randn(1, 6, 32), dim=-1)}
    b = {"desc": torch.randn(1, 8, 64), "sem": torch.nn.functional.normalize(torch.randn(1, 8, 32), dim=-1)}
    a["xy"], b["xy"] = torch.rand(1, 6, 2) - 0.5, torch.rand(1, 8, 2) - 0.5
    shifted = {**b, "xy": b["xy"] + 0.45}
    np.testing.assert_allclose(net.matcher(a, b), net.matcher(a, shifted), atol=1e-4)
    absolute = MatcherNet(ModelConfig(layers=1)).eval()
    assert not torch.allclose(absolute.matcher(a, b), absolute.matcher(a, shifted), atol=1e-3)


def test_dual_softmax_is_log_probability():
    log_p = dual_softmax(torch.randn(1, 5, 6), 0.1)
    p = log_p.exp()
    assert p.shape == (1, 5, 6) and (p <= 1 + 1e-6).all() and (p.sum(-1) <= 1 + 1e-5).all()


def test_network_end_to_end_shapes():
    net = MatcherNet(ModelConfig(layers=1)).eval()
    with torch.inference_mode():
        f = net.features(torch.randn(1, 1, 64, 96))
        assert f["desc"].shape == (1, 64, 8, 12) and f["score"].shape == (1, 1, 8, 12)
        k = keypoint_set(f, (96, 64), torch.tensor([[0, 5, 95]]))
        assert k["desc"].shape == (1, 3, 64) and k["sem"].shape == (1, 3, 32) and k["xy"].abs().max() <= 1
        np.testing.assert_allclose(k["xy_px"][0, 2].numpy(), [11 * 8 + 3.5, 7 * 8 + 3.5])
        assert net.matcher(k, k).shape == (1, 3, 3)
        image = torch.randn(2, 1, 64, 96)
        torch.testing.assert_close(net.local.describe(image), net.local(image)[0], rtol=0, atol=0)  # no score head


def test_rot90_matrix_maps_rotated_pixels_back():
    img = np.arange(12).reshape(3, 4)
    for k in range(4):
        rot, M = np.rot90(img, k), rot90_matrix(k, 4, 3)
        for y in range(rot.shape[0]):
            for x in range(rot.shape[1]):
                ox, oy, _ = M @ [x, y, 1]
                assert img[int(oy), int(ox)] == rot[y, x]


def test_batchnorm_fusion_keeps_outputs():
    from seafuse_fusion.matcher.model import fuse_batchnorm

    torch.manual_seed(0)
    net = MatcherNet(ModelConfig(layers=1))
    net.train()
    with torch.no_grad():
        net.features(torch.randn(4, 1, 64, 64))  # populate BN running stats
    net.eval()
    x = torch.randn(1, 1, 64, 96)
    with torch.no_grad():
        ref = net.features(x)
        import copy

        fused = fuse_batchnorm(copy.deepcopy(net)).features(x)
    for key in ("desc", "score", "sem"):
        torch.testing.assert_close(fused[key], ref[key], atol=1e-4, rtol=1e-4)
