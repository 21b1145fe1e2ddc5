"""Volume rendering against hand-computed values (paper 000 eqs. 1-4 and 7)."""

import math

import torch

from seafuse_recon.renderers import density_alpha, expected_depth, render_weights, sdf_alpha


def sigmoid(z):
    return 1 / (1 + math.exp(-z))


def test_sdf_alpha_matches_hand_computation():
    s = 10.0
    sdf = torch.tensor([[0.3, 0.1, -0.1, -0.3]])
    alpha = sdf_alpha(sdf, s)
    expected = [
        (sigmoid(3.0) - sigmoid(1.0)) / sigmoid(3.0),
        (sigmoid(1.0) - sigmoid(-1.0)) / sigmoid(1.0),
        (sigmoid(-1.0) - sigmoid(-3.0)) / sigmoid(-1.0),
    ]
    assert torch.allclose(alpha[0], torch.tensor(expected), atol=1e-5)
    # Leaving the surface (sdf increasing) gives alpha 0 (the max(., 0) of eq. 7).
    assert sdf_alpha(torch.tensor([[-0.2, 0.2]]), s).item() == 0.0


def test_density_alpha_weights_and_depth():
    t = torch.tensor([[1.0, 2.0, 3.0, 4.0]])
    sigma = torch.tensor([[0.0, math.log(2.0), 100.0, 0.0]])
    alpha = density_alpha(sigma, t)
    assert torch.allclose(alpha, torch.tensor([[0.0, 0.5, 1.0]]), atol=1e-5)
    w = render_weights(alpha)
    assert torch.allclose(w, torch.tensor([[0.0, 0.5, 0.5]]), atol=1e-5)
    depth = expected_depth(w, t, torch.tensor([4.0]))
    assert torch.allclose(depth, torch.tensor([0.5 * 2.5 + 0.5 * 3.5]), atol=1e-4)
