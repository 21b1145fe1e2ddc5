"""Chamfer and cloud-to-cloud distances on clouds with known offsets."""

import numpy as np
import pytest

from seafuse_fusion.icp.metrics import chamfer, cloud_to_cloud


def test_cloud_to_cloud_of_a_shifted_grid():
    g = np.stack(np.meshgrid(np.arange(10.0), np.arange(10.0), [0.0]), axis=-1).reshape(-1, 3)
    shifted = g + np.array([0.0, 0.0, 0.3])
    d = cloud_to_cloud(shifted, g)
    assert d.mean == pytest.approx(0.3) and d.rmse == pytest.approx(0.3) and d.std == pytest.approx(0.0, abs=1e-12)
    assert d.count == 100
    assert chamfer(shifted, g) == pytest.approx(0.6)
    assert chamfer(g, g) == 0.0


def test_chamfer_is_symmetric_and_sees_missing_parts():
    rng = np.random.default_rng(0)
    a = rng.uniform(size=(500, 3))
    part = a[a[:, 0] < 0.5]
    assert chamfer(a, part) == pytest.approx(chamfer(part, a))
    assert cloud_to_cloud(part, a).mean == 0.0  # a part lies on the whole
    assert cloud_to_cloud(a, part).max > 0.3  # the whole does not lie on a part
    with pytest.raises(ValueError):
        cloud_to_cloud(np.zeros((0, 3)), a)
