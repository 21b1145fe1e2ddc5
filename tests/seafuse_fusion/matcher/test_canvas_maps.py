"""Descriptor maps of the turned canvases: quarter-turned maps are the maps of the turned canvases when the
descriptors are equivariant to quarter turns; the cell masks follow the image size."""

import numpy as np
import pytest
import torch

from seafuse_fusion.matcher.canvas_maps import CanvasMaps
from seafuse_fusion.matcher.dense_search import DenseSearchConfig
from seafuse_fusion.matcher.model import LocalFeatureNet, turn_descriptor_map
from seafuse_fusion.matcher.weights import load_net
from tests.seafuse_fusion.matcher.equivariant import cell_statistics, smooth_image

ANGLES = [float(a) for a in range(0, 360, 10)]


class _EquivariantNet(LocalFeatureNet):
    """Per-cell statistics of the 8 x 8 pixels: exactly equivariant to quarter turns."""

    def __init__(self) -> None:
        super().__init__(dim=8, width=8)
        self.calls = 0

    def describe(self, images: torch.Tensor) -> torch.Tensor:
        self.calls += images.shape[0]
        return cell_statistics(images)


def _image(h: int, w: int) -> np.ndarray:
    return smooth_image(h, w, seed=3)


@pytest.mark.parametrize(("shape", "passes"), [((96, 96), 9), ((96, 160), 18)])
def test_quarter_turned_maps_are_the_maps_of_the_turned_canvases(shape, passes):
    net, g1 = _EquivariantNet(), _image(*shape)
    every = CanvasMaps(net, DenseSearchConfig()).maps(g1, ANGLES)
    net.calls = 0
    quarter = CanvasMaps(net, DenseSearchConfig(quarter_turns=True)).maps(g1, ANGLES)
    assert net.calls == passes  # the canvases of 0-80 deg (and their w x h twins for a non-square image)
    for (deg, back), (deg_q, back_q) in zip(every[0], quarter[0], strict=True):
        assert deg == deg_q
        np.testing.assert_allclose(back_q, back, atol=1e-9)
    assert torch.equal(quarter[2], every[2])  # the same cells carry content
    assert torch.allclose(quarter[1] * quarter[2][:, None], every[1] * every[2][:, None], atol=1e-4)


def test_cell_masks_are_kept_for_one_image_size_only():
    canvases = CanvasMaps(_EquivariantNet(), DenseSearchConfig(quarter_turns=True))
    canvases.maps(_image(96, 160), ANGLES)
    assert {key[2] for key in canvases._valid_cells} == {False, True}  # the h x w and the w x h canvases
    canvases.maps(_image(96, 96), ANGLES)
    assert {key[0] for key in canvases._valid_cells} == {(96, 96)}


class _SymmetrisedNet(LocalFeatureNet):
    """F(x) = sum_j T_j(g(x turned by -j)) for the shipped local head g and T_j = `turn_descriptor_map` by j:
    exactly F(x turned by k) = T_k(F(x)) when T is a group action (groups of channels shifted with each turn)."""

    def __init__(self, groups: int) -> None:
        super().__init__(dim=8, width=8)
        self.inner = load_net().local.eval()
        self.groups = groups

    def describe(self, images: torch.Tensor) -> torch.Tensor:
        turned = [self.inner.describe(torch.rot90(images, -j, dims=(2, 3))) for j in range(4)]
        return sum(turn_descriptor_map(m, j, self.groups) for j, m in enumerate(turned))


@pytest.mark.parametrize("groups", [1, 4])
@pytest.mark.parametrize("shape", [(64, 64), (48, 80)])
def test_turned_descriptor_groups_follow_the_quarter_turns(groups, shape):
    """With `turn_groups` descriptors (a quarter turn shifts the channel groups), quarter-turned maps are
    the maps of the turned canvases; without the shift (groups 1 on a group-4 network) they are not."""
    net, g1 = _SymmetrisedNet(groups), _image(*shape)
    with torch.no_grad():
        every = CanvasMaps(net, DenseSearchConfig()).maps(g1, ANGLES)
        quarter = CanvasMaps(net, DenseSearchConfig(quarter_turns=True), turn_groups=groups).maps(g1, ANGLES)
    inside = every[2][:, None]
    assert torch.allclose(quarter[1] * inside, every[1] * inside, atol=1e-4)
    if groups == 4:
        wrong = CanvasMaps(net, DenseSearchConfig(quarter_turns=True), turn_groups=1).maps(g1, ANGLES)
        assert not torch.allclose(wrong[1] * inside, every[1] * inside, atol=1e-2)


def test_turn_descriptor_map_is_a_group_action():
    maps = torch.randn(2, 8, 5, 7)
    for groups in (1, 2, 4):
        np.testing.assert_array_equal(turn_descriptor_map(maps, 4, groups), maps)
        np.testing.assert_allclose(
            turn_descriptor_map(turn_descriptor_map(maps, 1, groups), 2, groups), turn_descriptor_map(maps, 3, groups)
        )
    assert torch.equal(turn_descriptor_map(maps, 1, 1), torch.rot90(maps, 1, dims=(2, 3)))
