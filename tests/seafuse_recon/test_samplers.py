"""samplers.py: the occupancy grid's one-cell dilation against a 3-D max pool, and its update."""

import torch

from seafuse_recon.samplers import OccupancyGrid, dilate_one_cell


def test_dilation_is_the_3x3x3_max_pool_including_the_borders():
    generator = torch.Generator().manual_seed(0)
    for shape in ((64, 64, 64), (5, 7, 3), (1, 4, 4)):
        mask = torch.rand(shape, generator=generator) > 0.97
        mask[0, 0, 0] = mask[-1, -1, -1] = True  # corners: the pool's padding is empty there
        pooled = torch.nn.functional.max_pool3d(mask.float()[None, None], 3, stride=1, padding=1)[0, 0] > 0
        assert torch.equal(dilate_one_cell(mask), pooled)
    assert not dilate_one_cell(torch.zeros(4, 4, 4, dtype=torch.bool)).any()


def test_update_marks_the_cells_around_an_opaque_point():
    grid = OccupancyGrid(torch.tensor([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]), resolution=16, threshold=0.01)
    centre = torch.tensor([0.5, 0.5, 0.5])
    grid.update(lambda x, cell: ((x - centre).norm(dim=1) < 0.05).float(), generator=torch.Generator().manual_seed(1))
    assert grid.active
    occupied = grid.mask.nonzero()
    assert 8 <= len(occupied) <= 64  # the cells at the centre and their neighbours, nothing far away
    assert (occupied - 7.5).abs().max() <= 2.5
    assert bool(grid.occupied(centre[None])[0]) and not bool(grid.occupied(torch.tensor([[0.05, 0.05, 0.05]]))[0])
