"""The head-level left-right mirror average (post.mirror_average)."""

import dataclasses

import numpy as np
import torch

from seafuse_fusion.detector.bev_point import encode
from seafuse_fusion.detector.config import DetectorConfig
from seafuse_fusion.detector.infer import mirror_head, run_head, to_tensors
from seafuse_fusion.detector.model import RCFFree, decode
from tests.seafuse_fusion.detector.synthetic import synthetic_frames


def test_mirror_head_mirrors_every_decoded_box():
    cfg = DetectorConfig()
    g = cfg.grid
    head = torch.randn(2, 1 + len(cfg.classes) + 8, g.cells_x, g.cells_y, generator=torch.Generator().manual_seed(0))
    plain, mirrored = decode(head, cfg), decode(mirror_head(head, cfg), cfg)
    # Cell (i, j) of the mirrored head holds the box of cell (i, Gy - 1 - j), at y -> -y and yaw -> -yaw.
    reorder = torch.arange(g.cells_x * g.cells_y).reshape(g.cells_x, g.cells_y).flip(-1).flatten()
    a, b = plain["boxes"][:, reorder], mirrored["boxes"]
    torch.testing.assert_close(b[..., [0, 2, 3]], a[..., [0, 2, 3]])
    torch.testing.assert_close(b[..., 1], -a[..., 1], atol=1e-4, rtol=0)
    torch.testing.assert_close(torch.cos(2 * b[..., 4]), torch.cos(2 * a[..., 4]), atol=1e-5, rtol=0)
    torch.testing.assert_close(torch.sin(2 * b[..., 4]), -torch.sin(2 * a[..., 4]), atol=1e-5, rtol=0)
    for key in ("obj", "cls", "z", "h"):
        torch.testing.assert_close(mirrored[key], plain[key][:, reorder])


def test_mirror_average_is_the_mean_of_both_views():
    torch.manual_seed(0)
    cfg = DetectorConfig()
    model = RCFFree(cfg).eval()
    frame = synthetic_frames(1, cfg)[0]
    image, raster = to_tensors(frame["image"][None], encode(frame["radar"], cfg.encoder)[None])
    on = dataclasses.replace(cfg, post=dataclasses.replace(cfg.post, mirror_average=True))
    with torch.no_grad():
        plain = run_head(model, cfg, image, raster, None)
        averaged = run_head(model, on, image, raster, None)
        flipped = run_head(model, cfg, image.flip(-1), raster.flip(-1), None)
        averaged_of_flipped = run_head(model, on, image.flip(-1), raster.flip(-1), None)
    torch.testing.assert_close(plain, model(image, raster, None)["head"])
    torch.testing.assert_close(averaged, 0.5 * (plain + mirror_head(flipped, cfg)))
    # The average of the mirrored inputs is the mirrored average: the two views enter symmetrically.
    torch.testing.assert_close(averaged_of_flipped, mirror_head(averaged, cfg), atol=1e-5, rtol=1e-4)
    assert not np.allclose(plain.numpy(), averaged.numpy())
