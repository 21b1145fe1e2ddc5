"""The demo report's mesh view: a flat survey mesh (wide and low, like the tidal flat) must be
visible, i.e. drawn in colour by height on a z axis of its own range, not grey on white."""

import matplotlib.image as mpimg
import numpy as np

from seafuse_fusion.suite import figures


def _flat_terrain(n: int = 40) -> np.ndarray:
    """[3T x 3] triangle list of a 120 m x 120 m terrain with +-3 m relief."""
    xs = np.linspace(-60.0, 60.0, n)
    x, y = np.meshgrid(xs, xs, indexing="ij")
    z = 3.0 * np.sin(x / 15.0) * np.cos(y / 20.0)
    grid = np.stack([x, y, z], axis=-1)
    a, b, c, d = grid[:-1, :-1], grid[1:, :-1], grid[:-1, 1:], grid[1:, 1:]
    tris = np.concatenate([np.stack([a, b, c], axis=-2), np.stack([b, d, c], axis=-2)]).reshape(-1, 3, 3)
    return tris.reshape(-1, 3)


def test_flat_mesh_is_drawn_in_colour(tmp_path):
    name = figures.mesh_view(_flat_terrain(), tmp_path / "mesh.png", "terrain")
    assert name == "mesh.png"
    rgb = mpimg.imread(tmp_path / "mesh.png")[..., :3]
    saturation = rgb.max(axis=-1) - rgb.min(axis=-1)
    # Grey shading has no saturation; the height colours cover a good part of the plot.
    assert (saturation > 0.2).mean() > 0.05


def test_empty_mesh_still_writes_a_figure(tmp_path):
    assert figures.mesh_view(np.zeros((0, 3)), tmp_path / "empty.png", "nothing") == "empty.png"
    assert (tmp_path / "empty.png").stat().st_size > 0


def test_render_view_greys_pixels_without_depth(tmp_path):
    """The rendered and the true depth share one colour scale, and a pixel without depth (a sky without a
    LiDAR return) is grey, not the colour of the nearest range."""
    rgb = np.zeros((30, 40, 3), np.uint8)
    truth = np.full((30, 40), 20.0, np.float32)
    truth[:15] = 0.0  # the upper half: no return
    rendered = np.full((30, 40), 15.0, np.float32)  # nearer than the truth: darker
    name = figures.render_view([rgb], ["camera"], [rendered, truth], ["rendered", "true"], tmp_path / "view.png")
    assert name == "view.png"
    image = mpimg.imread(tmp_path / "view.png")[..., :3]
    grey = (np.abs(image - 0.8).max(axis=-1) < 0.02).mean()
    assert 0.02 < grey < 0.3  # the no-return half of one panel of three
