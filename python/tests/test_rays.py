"""Batched cast_ray reads a compact copy of the map's states (two bits a
cell, brick slots in a dense array when the bricks' box is small, whole
bricks passed that cannot end a ray): each ray's answer is still the one-ray
cast's, in 3D, with and without stopping at unknown cells, on dense and
sparse maps."""

import numpy as np
import pytest

import occmap


def each_rays_cast(m, origins, dirs, **kw):
    out = m.cast_ray(origins, dirs, **kw)
    assert out["centre"] is out["center"]  # one array, both spellings
    hits = 0
    for i in range(len(dirs)):
        one = m.cast_ray(origins[i], dirs[i], **kw)
        if one is None:
            assert not out["hit"][i] and np.isnan(out["distance"][i]), i
            continue
        assert list(out["cell"][i]) == one["cell"], i
        assert list(out["centre"][i]) == one["centre"] == one["center"], i
        assert out["distance"][i] == one["distance"], i
        assert np.array_equal(out["probability"][i], one["probability"], equal_nan=True), i
        assert out["hit"][i] == (not np.isnan(one["probability"])), i
        hits += out["hit"][i]
    return hits


def rays(n, centre, spread, seed):
    rng = np.random.default_rng(seed)
    return centre + rng.uniform(-spread, spread, (n, 3)), rng.normal(size=(n, 3))


@pytest.fixture(scope="module")
def block():
    """A fully known 3D grid (whole bricks known, so bricks without an
    occupied cell are passed whole) with sparse occupied cells and an
    unknown hole."""
    rng = np.random.default_rng(5)
    g = np.full((40, 48, 56), 0.2, np.float32)
    g[rng.random(g.shape) < 0.01] = 0.9
    g[10:20, 12:30, 8:16] = np.nan
    g[:, :, 32:] = 0.1  # whole bricks with no occupied cell
    return occmap.Map.from_numpy(g, (-2.0, -2.0, -1.0), 0.1)


@pytest.mark.parametrize("ignore_unknown", [True, False])
def test_dense_map(block, ignore_unknown):
    o, d = rays(400, np.array([0.8, 0.4, 1.0]), 1.5, seed=1)
    hits = each_rays_cast(block, o, d, ignore_unknown=ignore_unknown)
    assert 50 < hits < 400
    hits = each_rays_cast(block, o, d, max_range=0.7, ignore_unknown=ignore_unknown)
    assert 0 < hits < 400


@pytest.mark.parametrize("ignore_unknown", [True, False])
def test_sparse_map_far_apart(ignore_unknown):
    # Two clusters 300 m apart: the bricks' box is far larger than the
    # bricks, so the slots are looked up by hash.
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1, dims="3d"), backend="cpu")
    far = np.array([300.0, -280.0, 310.0])
    for c in (np.zeros(3), far):
        rng = np.random.default_rng(2)
        p = rng.normal(size=(4000, 3))
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        m.insert_pointcloud(c + p * rng.uniform(1.0, 2.5, (4000, 1)), c)
    room = m.map()
    for c in (np.zeros(3), far):
        o, d = rays(300, c, 0.5, seed=3)
        assert 0 < each_rays_cast(room, o, d, ignore_unknown=ignore_unknown) <= 300


def test_cells_walked(block):
    # A walk moves one cell along one axis a step, so a ray that ends at a
    # cell walked the cells between it and the origin's (the origin rounded
    # to the walk's 1/256 cell), both included; a bad row walked none.
    o, d = rays(500, np.array([0.8, 0.4, 1.0]), 1.5, seed=4)
    d[7] = 0.0
    o[9] = np.nan
    for ignore_unknown in (True, False):
        out = block.cast_ray(o, d, ignore_unknown=ignore_unknown)
        assert out["cells"].dtype == np.uint64
        ended = ~np.isnan(out["distance"])
        start = np.floor(np.round(o[ended] / 0.1 * 256) / 256).astype(np.int64)
        want = np.abs(out["cell"][ended] - start).sum(axis=1) + 1
        assert np.array_equal(out["cells"][ended], want)
        assert out["cells"][7] == out["cells"][9] == 0
        assert (out["cells"] > 0).sum() == 498
    # Along x from the middle of cell 12 through free cells: the 5 cells
    # 12..16 to where max_range ends (0.42 m on, in cell 16).
    out = block.cast_ray(np.array([[1.25, 0.05, 0.05]]), np.array([[1.0, 0, 0]]), max_range=0.42)
    assert not out["hit"][0] and out["cells"][0] == 5
