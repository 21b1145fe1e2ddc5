"""Descriptor maps of the turned canvases: one map per angle, the cell masks kept for one image size."""

import numpy as np
import torch

from seafuse_fusion.matcher.canvas_maps import CanvasMaps
from seafuse_fusion.matcher.dense_search import DenseSearchConfig
from seafuse_fusion.matcher.model import LocalFeatureNet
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


def test_every_angle_is_described_once_and_cell_masks_are_kept_for_one_image_size_only():
    net = _EquivariantNet()
    canvases = CanvasMaps(net, DenseSearchConfig())
    entries, maps, valid = canvases.maps(_image(96, 160), ANGLES)
    assert net.calls == len(ANGLES) and [deg for deg, _ in entries] == ANGLES
    assert maps.shape == (len(ANGLES), 8, 12, 20) and valid.shape == (len(ANGLES), 12, 20)
    assert valid[0].all() and not valid[ANGLES.index(30.0)].all()  # a turn leaves empty corners
    canvases.maps(_image(96, 96), ANGLES)
    assert {key[0] for key in canvases._valid_cells} == {(96, 96)}
