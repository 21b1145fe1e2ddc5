"""Approximate nearest neighbours (lookup grid) and FPFH mutual matching against exact KD-tree
results; the grid-accelerated refinement reaches the exact refinement's pose."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import open3d as o3d
from scipy.spatial import cKDTree

from seafuse_fusion.icp import se3
from seafuse_fusion.icp.config import RegistrationConfig
from seafuse_fusion.icp.global_init import mutual_matches
from seafuse_fusion.icp.lookup import LookupGrid
from seafuse_fusion.icp.registration import CloudRegistrar


def _scene(rng, n: int = 4000) -> np.ndarray:
    """Floor, two walls and a box: a well-constrained synthetic target."""
    floor = np.column_stack([rng.uniform(-5, 5, n), rng.uniform(-5, 5, n), np.zeros(n)])
    wall_x = np.column_stack([np.full(n // 2, 5.0), rng.uniform(-5, 5, n // 2), rng.uniform(0, 3, n // 2)])
    wall_y = np.column_stack([rng.uniform(-5, 5, n // 2), np.full(n // 2, 5.0), rng.uniform(0, 3, n // 2)])
    box = rng.uniform([-1, -1, 0], [1, 1, 1.5], size=(n // 2, 3))
    box[np.arange(len(box)) % 3 == 0, 0] = 1.0
    box[np.arange(len(box)) % 3 == 1, 1] = -1.0
    box[np.arange(len(box)) % 3 == 2, 2] = 1.5
    return np.vstack([floor, wall_x, wall_y, box])


def test_grid_neighbours_are_near_exact_and_respect_max_distance():
    rng = np.random.default_rng(0)
    target = _scene(rng)
    tree = cKDTree(target)
    grid = LookupGrid(tree, target, resolution=0.1, max_dist=0.5, max_cells=2_000_000)
    queries = target[rng.integers(0, len(target), 3000)] + rng.normal(scale=0.3, size=(3000, 3))
    queries = np.vstack([queries, [[100.0, 0.0, 0.0], [-7.0, 0.0, 0.0]]])  # outside / beyond max_dist
    lazy_dist, lazy_idx = grid.query(queries)
    exact_dist, exact_idx = tree.query(queries, k=1, distance_upper_bound=0.5)
    found = np.isfinite(lazy_dist)
    assert np.all(lazy_dist[found] <= 0.5) and np.all(lazy_idx[~found] == len(target))
    assert not found[-2:].any()
    both = found & np.isfinite(exact_dist)
    assert both.sum() > 0.97 * np.isfinite(exact_dist).sum()
    # A cell's point is at most half a cell diagonal farther than the true nearest neighbour.
    assert np.all(lazy_dist[both] - exact_dist[both] <= np.sqrt(3.0) * grid.resolution + 1e-9)
    assert np.mean(lazy_idx[both] == exact_idx[both]) > 0.5
    # Filling the band up front gives the same answers as lazy resolution.
    full = LookupGrid(tree, target, resolution=0.1, max_dist=0.5, max_cells=2_000_000)
    full.fill()
    assert np.array_equal(full.query(queries)[1], lazy_idx)


def test_grid_resolution_grows_to_the_cell_budget():
    target = _scene(np.random.default_rng(1))
    grid = LookupGrid(cKDTree(target), target, resolution=0.01, max_dist=0.5, max_cells=100_000)
    assert grid.resolution > 0.01 and np.prod(grid.shape) <= 1.1 * 100_000


def test_mutual_matches_equal_kd_tree_mutual_neighbours():
    rng = np.random.default_rng(2)
    a, b = o3d.pipelines.registration.Feature(), o3d.pipelines.registration.Feature()
    a.data, b.data = rng.random((33, 700)), rng.random((33, 900))
    pairs = mutual_matches(a, b)
    src, tgt = a.data.T, b.data.T
    _, to_t = cKDTree(tgt).query(src)
    _, to_s = cKDTree(src).query(tgt)
    mutual = np.flatnonzero(to_s[to_t] == np.arange(len(src)))
    assert len(pairs) > 0 and np.array_equal(pairs[:, 0], mutual) and np.array_equal(pairs[:, 1], to_t[mutual])


def test_grid_refinement_matches_exact_refinement():
    rng = np.random.default_rng(3)
    target = _scene(rng)
    truth = se3.exp(np.array([0.3, -0.2, 0.1, 0.02, -0.03, 0.08]))
    source = (target[rng.permutation(len(target))[:5000]] - truth[:3, 3]) @ truth[:3, :3]  # truth maps source -> target
    source += rng.normal(scale=0.01, size=source.shape)
    base = RegistrationConfig()
    results = {}
    for name, res in (("exact", 0.0), ("grid", 0.125)):
        registrar = CloudRegistrar(replace(base, refine=replace(base.refine, lookup_resolution=res)))
        prepared = registrar.prepare(target)
        results[name] = registrar.register(source, prepared, init=np.eye(4))
        assert (prepared.lookup(registrar) is None) == (res == 0.0)
    for result in results.values():
        dist, angle = se3.pose_error(result.transformation, truth)
        assert dist < 0.03 and angle < 0.3 and result.converged, (dist, angle)
    dist, angle = se3.pose_error(results["grid"].transformation, results["exact"].transformation)
    assert dist < 0.01 and angle < 0.1, (dist, angle)
    assert abs(results["grid"].fitness - results["exact"].fitness) < 0.01


def test_hopeless_coarse_stage_is_aborted_and_finished_when_chosen():
    from seafuse_fusion.icp.refine import refine

    rng = np.random.default_rng(4)
    target = _scene(rng)
    source = target[rng.permutation(len(target))[:5000]] + np.array([0.1, 0.0, 0.0])
    cfg = RegistrationConfig().refine
    prepared = CloudRegistrar().prepare(target)
    args = (source, prepared.tree, prepared.points, prepared.normals, np.eye(4), cfg)
    aborted = refine(*args, abort_below=1.01)
    assert aborted.aborted and aborted.final.num_source == cfg.coarse_points
    full = refine(*args, abort_below=0.5)
    assert not full.aborted and full.final.num_source == len(source)
    # In a registration where every candidate is "poor", the chosen one is always fully refined.
    config = RegistrationConfig()
    config.global_init.min_fitness = 1.0
    result = CloudRegistrar(config).register(source, CloudRegistrar(config).prepare(target), init=np.eye(4))
    assert result.iterations > aborted.iterations and result.fitness > 0.9
