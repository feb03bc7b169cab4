"""DLPack in and out: every array argument takes an object that only
exports `__dlpack__` (as torch, JAX and CuPy tensors do), read through
`numpy.from_dlpack` with its own dtype and no copy; the arrays the module
returns are NumPy arrays, which export `__dlpack__` themselves."""

import numpy as np
import pytest

import occmap

M3 = occmap.MapConfig(resolution=0.2, dims="3d")


class DLPackOnly:
    """A tensor from another library, as NumPy sees it: no `__array__`, no
    buffer, no sequence, only the DLPack protocol."""

    def __init__(self, a):
        self._a = a
        self.exports = 0

    def __dlpack__(self, **kwargs):
        self.exports += 1
        return self._a.__dlpack__(**kwargs)

    def __dlpack_device__(self):
        return self._a.__dlpack_device__()


class OnDevice(DLPackOnly):
    """A tensor in memory NumPy cannot reach (a GPU's)."""

    def __dlpack__(self, **kwargs):
        raise BufferError("the tensor is on cuda:0")

    def __dlpack_device__(self):
        return (2, 0)  # kDLCUDA


def same(result, expected, name):
    if isinstance(expected, occmap.Map):
        d = occmap.compare(result, expected, exact=True)
        assert d["exact"], (name, d)
    elif isinstance(expected, np.ndarray):
        assert result.dtype == expected.dtype, name
        assert np.array_equal(result, expected, equal_nan=True), name
    elif isinstance(expected, dict):
        assert expected.keys() == result.keys(), name
        for k in expected:
            same(result[k], expected[k], f"{name}[{k}]")
    else:
        assert result == expected, name


def check_each_argument(call, args):
    """Each array argument in turn (the others NumPy), as a DLPack-only
    object of its C-order and Fortran-order arrays, gives what the NumPy
    arguments give; NumPy's own `__dlpack__` was the way in."""
    expected = call(*args)
    for i, a in enumerate(args):
        if not isinstance(a, np.ndarray):
            continue
        for order, v in [("C", np.ascontiguousarray(a)), ("F", np.asfortranarray(a))]:
            given = list(args)
            given[i] = DLPackOnly(v)
            same(call(*given), expected, f"argument {i}, {order} order")
            assert given[i].exports >= 1, f"argument {i} was not read through __dlpack__"


def cloud(n=3000, seed=1):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rng.uniform(1.0, 4.0, (n, 1))


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_insert_pointcloud(dtype):
    def call(points, origin):
        m = occmap.Mapper(M3, backend="cpu")
        m.insert_pointcloud(points, origin)
        return m.map()

    check_each_argument(call, [cloud().astype(dtype), np.array([0.1, -0.2, 0.05])])

    def posed(points, pose):
        m = occmap.Mapper(M3, backend="cpu")
        m.insert_pointcloud(points, pose=pose)
        return m.map()

    pose = occmap.Pose((0.5, 0.2, 0.1), (0.1, -0.2, 0.3, np.sqrt(0.86))).matrix
    check_each_argument(posed, [cloud().astype(dtype), pose])
    q = np.array([0.1, -0.2, 0.3, np.sqrt(0.86)])
    check_each_argument(lambda p, t, q: posed(p, (t, q)), [cloud().astype(dtype), np.array([0.5, 0.2, 0.1]), q])


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_insert_laser_scan(dtype):
    def call(ranges, pose):
        m = occmap.Mapper(occmap.MapConfig(resolution=0.1), backend="cpu")
        m.insert_laser_scan(ranges, -1.5, 0.02, pose, range_max=9.0)
        return m.map()

    ranges = np.random.default_rng(2).uniform(0.5, 10.0, 151).astype(dtype)
    check_each_argument(call, [ranges, np.array([0.3, -0.1, 0.4])])


@pytest.mark.parametrize("dtype", [np.uint16, np.float32, np.float64])
def test_insert_depth_keeps_the_tensors_dtype(dtype):
    # A uint16 tensor is depth in units of depth_scale: read as float64 it
    # would be taken for metres, a map 500 times too deep.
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
    check_each_argument(lambda p: room.log_odds(p), [probes()])
    check_each_argument(lambda p: room.query(p), [np.array([3.1, -0.4, 0.2])])
    check_each_argument(lambda p: room.occupancy(p), [np.array([3.1, -0.4, 0.2])])
    check_each_argument(lambda o, d: room.cast_ray(o, d), [np.array([0.0, 0.1, 0.2]), np.array([0.3, 1.0, -0.2])])
    rng = np.random.default_rng(3)
    check_each_argument(lambda o, d: room.cast_ray(o, d), [rng.uniform(-1, 1, (200, 3)), rng.normal(size=(200, 3))])
    check_each_argument(lambda o, d: room.cast_ray(o, d), [np.array([0.0, 0.1, 0.2]), rng.normal(size=(200, 3))])
    check_each_argument(
        lambda lo, hi: room.cells("known", box=(lo, hi))[0], [np.array([-2.0, -1.0, -0.5]), np.array([1.0, 2.0, 0.5])]
    )


def test_from_numpy(room):
    grid, origin, res = room.to_numpy("logodds")
    check_each_argument(lambda g, o: occmap.Map.from_numpy(g, o, res, layer="logodds"), [grid, np.array(origin)])


def test_a_tensor_numpy_cannot_reach_is_a_type_error_naming_the_argument(room):
    m = occmap.Mapper(M3, backend="cpu")
    with pytest.raises(TypeError, match=r"^points: .*cuda:0.*\.cpu\(\)"):
        m.insert_pointcloud(OnDevice(cloud()), (0.0, 0.0, 0.0))
    with pytest.raises(TypeError, match=r"^points: "):
        room.occupancy(OnDevice(probes()))
    with pytest.raises(TypeError, match=r"^depth: "):
        m.insert_depth(OnDevice(np.ones((4, 4), np.uint16)), np.eye(3), np.eye(4))
    with pytest.raises(TypeError, match=r"^pose: "):
        m.insert_pointcloud(cloud(), pose=OnDevice(np.eye(4)))


def test_arrays_returned_go_out_through_dlpack_without_a_copy(room):
    """What the module returns is a writeable NumPy array: `from_dlpack`
    (NumPy's, and the old no-argument `__dlpack__()` that torch calls) sees
    the same memory."""
    grid, _, _ = room.to_numpy()
    dirs = np.random.default_rng(3).normal(size=(50, 3))
    rays = room.cast_ray(np.zeros(3), dirs)
    centers, probs = room.cells("occupied")
    out = {
        "to_numpy": grid,
        "to_numpy logodds": room.to_numpy("logodds")[0],
        "to_numpy slice": room.to_numpy(slice=0.0)[0],
        "occupancy": room.occupancy(probes()),
        "occupancy probability": room.occupancy(probes(), probability=True),
        "log_odds": room.log_odds(probes()),
        "cells centers": centers,
        "cells probabilities": probs,
        **{f"cast_ray {k}": v for k, v in rays.items()},
        "Pose.matrix": occmap.Pose(np.eye(4)).matrix,
    }
    for name, a in out.items():
        assert type(a) is np.ndarray, name
        assert a.flags.writeable, name
        b = np.from_dlpack(a)
        assert np.shares_memory(a, b) and np.array_equal(a, b, equal_nan=True), name
        a.__dlpack__()  # the legacy export (no max_version) of a writeable array
        # A DLPack round trip goes back in as the array itself.
        if name == "to_numpy":
            again = occmap.Map.from_numpy(DLPackOnly(a), room.to_numpy()[1], room.resolution)
            assert np.array_equal(again.to_numpy()[0], a, equal_nan=True)
