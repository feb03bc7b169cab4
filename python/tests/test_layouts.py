"""Every array argument of every method reads the array's values, not its
memory: C order, Fortran order, strided, negative-stride and big-endian
arrays give exactly what a C-order copy gives (or raise TypeError, never a
wrong map). `(R @ Pc.T).T + t` and `np.vstack([x, y, z]).T` are F-ordered."""

import numpy as np
import pytest

import occmap

M3 = occmap.MapConfig(resolution=0.2, dims="3d")


def layouts(a):
    """(name, array) pairs: `a`'s values in each memory layout."""
    a = np.ascontiguousarray(a)
    every = tuple(slice(None, None, 2) for _ in a.shape)
    back = tuple(slice(None, None, -1) for _ in a.shape)
    wide = np.full(tuple(2 * n for n in a.shape), 7, dtype=a.dtype)
    wide[every] = a
    big = a.astype(a.dtype.newbyteorder(">"))
    out = [
        ("C", a),
        ("F", np.asfortranarray(a)),
        ("strided", wide[every]),
        ("negative strides", a[back].copy()[back]),
        ("big-endian", big),
        ("big-endian F", np.asfortranarray(big)),
        ("big-endian negative strides", big[back].copy()[back]),
    ]
    for name, v in out:
        assert np.array_equal(v, a, equal_nan=a.dtype.kind == "f"), name
    return out


def same(result, expected, name):
    if isinstance(expected, occmap.Map):
        d = occmap.compare(result, expected)
        assert d["exact"], (name, d)
    elif isinstance(expected, np.ndarray):
        assert np.array_equal(result, expected, equal_nan=True), name
    else:
        assert result == expected, name


def check_each_argument(call, args):
    """For each array argument in turn, every layout of it (the others C)
    gives what the C-order arrays give, or a TypeError."""
    expected = call(*args)
    for i, a in enumerate(args):
        if not isinstance(a, np.ndarray):
            continue
        for name, v in layouts(a):
            given = list(args)
            given[i] = v
            try:
                result = call(*given)
            except TypeError:
                continue
            same(result, expected, f"argument {i}, {name}")


def cloud(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rng.uniform(1.0, 4.0, (n, 1))


def test_the_fortran_idiom_maps_as_its_c_copy():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pw = (R @ cloud().T).T + np.array([0.5, 0.25, 1.0])
    assert pw.flags.f_contiguous and not pw.flags.c_contiguous
    a, b = occmap.Mapper(M3, backend="cpu"), occmap.Mapper(M3, backend="cpu")
    a.insert_pointcloud(pw, (0.5, 0.25, 1.0))
    b.insert_pointcloud(np.ascontiguousarray(pw), (0.5, 0.25, 1.0))
    assert occmap.compare(a.map(), b.map())["exact"]


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_insert_pointcloud(dtype):
    def call(points, origin):
        m = occmap.Mapper(M3, backend="cpu")
        m.insert_pointcloud(points, origin)
        return m.map()

    check_each_argument(call, [cloud().astype(dtype), np.array([0.1, 0.2, 0.3])])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_insert_laser_scan(dtype):
    def call(ranges, pose):
        m = occmap.Mapper(occmap.MapConfig(resolution=0.1), backend="cpu")
        m.insert_laser_scan(ranges, -1.5, 0.02, pose, range_max=9.0)
        return m.map()

    ranges = np.random.default_rng(2).uniform(0.5, 10.0, 151).astype(dtype)
    check_each_argument(call, [ranges, np.array([0.3, -0.2, 0.4])])


@pytest.mark.parametrize("dtype", [np.uint16, np.float32, np.float64])
def test_insert_depth(dtype):
    def call(depth, K, pose):
        m = occmap.Mapper(occmap.MapConfig(resolution=0.05), backend="cpu")
        m.insert_depth(depth, K, pose, depth_scale=0.002 if dtype == np.uint16 else 1.0)
        return m.map()

    h, w = 24, 32
    v, u = np.mgrid[0:h, 0:w]
    depth = (1500 + 10 * u + 7 * v).astype(np.uint16)
    depth[::5, ::3] = 0
    if dtype != np.uint16:
        depth = (depth * 0.002).astype(dtype)
    K = np.array([[30.0, 0, 15.5], [0, 31.0, 11.5], [0, 0, 1]])
    c, s = np.cos(0.3), np.sin(0.3)
    pose = np.array([[c, -s, 0, 0.5], [s, c, 0, -0.25], [0, 0, 1, 1.0], [0, 0, 0, 1]])
    check_each_argument(call, [depth, K, pose])


@pytest.fixture(scope="module")
def room():
    m = occmap.Mapper(M3, backend="cpu")
    m.insert_pointcloud(cloud(20000, seed=4), (0.0, 0.0, 0.0))
    return m.map()


def probes(n=500):
    return np.random.default_rng(9).uniform(-4.5, 4.5, (n, 3))


def test_map_queries(room):
    check_each_argument(lambda p: room.occupancy(p), [probes()])
    check_each_argument(lambda p: room.occupancy(p, probability=True), [probes()])
    check_each_argument(lambda p: room.query(p), [np.array([3.1, -0.4, 0.2])])
    check_each_argument(lambda o, d: room.cast_ray(o, d), [np.array([0.0, 0.1, 0.2]), np.array([0.3, 1.0, -0.2])])

    def cells(lo, hi):
        return room.cells("known", box=(lo, hi))[0]

    check_each_argument(cells, [np.array([-2.0, -1.0, -0.5]), np.array([1.0, 2.0, 0.5])])


def test_2d_map_queries():
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1), backend="cpu")
    m.insert_laser_scan(np.random.default_rng(2).uniform(0.5, 10.0, 151), -1.5, 0.02, (0, 0, 0), range_max=9.0)
    flat = m.map()
    check_each_argument(lambda p: flat.occupancy(p), [probes()[:, :2]])


def test_batched_rays_log_odds_and_poses(room):
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(200, 3))
    origins = rng.uniform(-1, 1, (200, 3))

    def rays(o, d):
        out = room.cast_ray(o, d)
        return np.concatenate([out["cell"].ravel(), out["distance"], out["probability"]])

    check_each_argument(rays, [origins, dirs])
    check_each_argument(lambda p: room.log_odds(p), [probes()])

    def posed(points, m):
        mapper = occmap.Mapper(M3, backend="cpu")
        mapper.insert_pointcloud(points, pose=m)
        return mapper.map()

    check_each_argument(posed, [cloud(), occmap.Pose((0.5, 0.2, 0.1), (0.1, -0.2, 0.3, np.sqrt(0.86))).matrix])
    check_each_argument(lambda t, q: occmap.Pose(t, q).matrix, [np.array([0.5, 0.2, 0.1]), np.array([0.1, -0.2, 0.3, np.sqrt(0.86)])])


def test_from_numpy(room):
    grid, origin, res = room.to_numpy("logodds")
    check_each_argument(lambda g, o: occmap.Map.from_numpy(g, o, res, layer="logodds"), [grid, np.array(origin)])
