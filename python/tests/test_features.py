"""Poses (sensor-frame clouds, one Pose type for every insert), Mapper(up=),
batched ray casts, pickling and copies, Map.from_numpy and log-odds."""

import copy
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from conftest import FLASER_ANGLE_MIN, FLASER_INCREMENT, INTEL, NO_RETURN, read_flaser

import occmap

# A unit quaternion (x, y, z, w) of a turn about a tilted axis.
Q = np.array([0.1, -0.2, 0.3, 0.9])
Q /= np.linalg.norm(Q)


def write_pcd(path, points, t, q_xyzw):
    """An ASCII PCD in the sensor frame, VIEWPOINT tx ty tz qw qx qy qz."""
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT {' '.join(repr(float(v)) for v in t)} "
        f"{' '.join(repr(float(q_xyzw[i])) for i in (3, 0, 1, 2))}\nPOINTS {len(points)}\nDATA ascii\n"
    )
    body = "\n".join(" ".join(repr(float(v)) for v in p) for p in points)
    Path(path).write_text(head + body + "\n")


def room(n=4000, seed=7):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-3, 3, (n, 3))
    axis = rng.integers(0, 3, n)
    p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -3.0, 3.0)
    return p.astype(np.float32).astype(np.float64)


@pytest.mark.parametrize("up", ["z", "y"])
def test_a_sensor_frame_cloud_with_a_pose_equals_the_cli(tmp_path, cli, exact, up):
    t = np.array([0.5, -0.25, 1.0])
    pts = room()
    write_pcd(tmp_path / "c.pcd", pts, t, Q)
    cli("map", tmp_path / "c.pcd", "--resolution", "0.1", "--up", up, "-o", tmp_path / "cli.occ")
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1), up=up)
    m.insert_pointcloud(pts, pose=occmap.Pose(t, Q))
    m.map().save(tmp_path / "py.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")
    # (xyz, quat) without the Pose type is the same pose.
    m2 = occmap.Mapper(occmap.MapConfig(resolution=0.1), up=up)
    m2.insert_pointcloud(pts, pose=(t, Q))
    assert occmap.compare(m.map(), m2.map(), exact=True)["exact"]


def test_pose_forms():
    t = (0.5, -0.25, 1.0)
    p = occmap.Pose(t, Q)
    m = p.matrix
    assert m.shape == (4, 4) and np.allclose(m[:3, 3], t) and np.allclose(m[3], [0, 0, 0, 1])
    from_m = occmap.Pose(m)
    assert np.allclose(from_m.quat_xyzw, Q) or np.allclose(from_m.quat_xyzw, -Q)
    assert np.array_equal(from_m.matrix, m)
    flat = occmap.Pose((1.0, 2.0, 0.5))
    assert np.allclose(flat.matrix[:2, :2], [[np.cos(0.5), -np.sin(0.5)], [np.sin(0.5), np.cos(0.5)]])
    assert flat.translation == (1.0, 2.0, 0.0)
    for bad in [(0, 0), np.eye(3), ((0, 0, 0), (0, 0, 0, 2.0)), (np.nan, 0, 0)]:
        with pytest.raises((ValueError, TypeError), match="pose"):
            occmap.Pose(bad)
    for pose in (p, from_m, flat):
        assert pickle.loads(pickle.dumps(pose)) == pose


def test_every_insert_takes_a_pose():
    scans = list(read_flaser(INTEL))[:40]
    a, b = occmap.Mapper(occmap.MapConfig(resolution=0.1)), occmap.Mapper(occmap.MapConfig(resolution=0.1))
    for r, pose in scans:
        a.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
        b.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, occmap.Pose(pose), range_max=NO_RETURN)
    assert occmap.compare(a.map(), b.map(), exact=True)["exact"]
    with pytest.raises(ValueError, match="planar"):
        a.insert_laser_scan(scans[0][0], FLASER_ANGLE_MIN, FLASER_INCREMENT, occmap.Pose((0, 0, 0), Q))
    # A depth image takes a 4x4 matrix or the same pose as a Pose.
    K = np.array([[30.0, 0, 15.5], [0, 31.0, 11.5], [0, 0, 1]])
    depth = np.full((24, 32), 1500, dtype=np.uint16)
    m = occmap.Pose((0.5, -0.25, 1.0), Q).matrix
    c, d = occmap.Mapper(occmap.MapConfig(resolution=0.05)), occmap.Mapper(occmap.MapConfig(resolution=0.05))
    c.insert_depth(depth, K, m)
    d.insert_depth(depth, K, occmap.Pose(m))
    assert occmap.compare(c.map(), d.map(), exact=True)["exact"]
    with pytest.raises(ValueError, match="origin.*pose"):
        c.insert_pointcloud(np.zeros((3, 3)))


@pytest.fixture(scope="module")
def lab():
    return occmap.map_files(INTEL, occmap.MapConfig(resolution=0.1, ignore_no_return=True))


def test_batched_cast_ray_is_each_rays_cast(lab):
    rng = np.random.default_rng(4)
    n = 300
    origins = np.column_stack([rng.uniform(-10, 5, n), rng.uniform(-20, 5, n), np.zeros(n)])
    angles = rng.uniform(0, 2 * np.pi, n)
    dirs = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])
    for ignore_unknown in (True, False):
        out = lab.cast_ray(origins, dirs, max_range=2.0, ignore_unknown=ignore_unknown)
        assert out["hit"].dtype == bool and out["cell"].shape == (n, 3) and out["distance"].shape == (n,)
        for i in range(n):
            one = lab.cast_ray(origins[i], dirs[i], max_range=2.0, ignore_unknown=ignore_unknown)
            if one is None:
                assert not out["hit"][i] and np.isnan(out["distance"][i])
                continue
            assert list(out["cell"][i]) == one["cell"] and out["distance"][i] == one["distance"]
            assert out["hit"][i] == (not np.isnan(one["probability"]))
        hits = out["hit"].sum()
        assert 0 < hits < n
    # Stopping at unknown cells can only end rays earlier.
    through = lab.cast_ray(origins, dirs, max_range=2.0)
    stop = lab.cast_ray(origins, dirs, max_range=2.0, ignore_unknown=False)
    assert stop["hit"].sum() <= through["hit"].sum()
    # One origin for every ray; bad rows are no hit.
    bad = dirs.copy()
    bad[3] = 0.0
    bad[5, 0] = np.nan
    one_origin = lab.cast_ray(origins[0], bad)
    assert not one_origin["hit"][[3, 5]].any() and np.isnan(one_origin["distance"][[3, 5]]).all()
    with pytest.raises(ValueError, match="rows"):
        lab.cast_ray(origins[:5], dirs[:4])


def test_pickling_and_copies(lab, tmp_path):
    c = occmap.MapConfig(resolution=0.1, policy="per-ray", counts=True, dims="3d", batch_scans=7)
    assert c == occmap.MapConfig(resolution=0.1, policy="per-ray", counts=True, dims="3d", batch_scans=7)
    assert c != occmap.MapConfig(resolution=0.1)
    for back in (pickle.loads(pickle.dumps(c)), copy.copy(c), copy.deepcopy(c)):
        assert back == c and repr(back) == repr(c)
    back = pickle.loads(pickle.dumps(lab))
    assert occmap.compare(back, lab, exact=True)["exact"] and back.config == lab.config
    assert copy.deepcopy(lab) is lab  # maps never change
    # A pickled mapper goes on as the original does.
    scans = list(read_flaser(INTEL))[:60]
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1))
    for r, pose in scans[:30]:
        m.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
    twin, clone = pickle.loads(pickle.dumps(m)), copy.copy(m)
    assert twin.stats == m.stats
    for mapper in (m, twin, clone):
        for r, pose in scans[30:]:
            mapper.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
    assert occmap.compare(twin.map(), m.map(), exact=True)["exact"]
    assert occmap.compare(clone.map(), m.map(), exact=True)["exact"]
    assert twin.stats["scans"] == m.stats["scans"] == 60
    assert pickle.loads(pickle.dumps(occmap.Mapper())).stats["scans"] == 0


def _map_in_a_process(config):
    return occmap.map_files(INTEL, config).info()["known_cells"]


def test_a_pickled_config_goes_to_a_process_pool():
    config = occmap.MapConfig(resolution=0.2)
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        got = list(pool.map(_map_in_a_process, [config, config]))
    assert got == [occmap.map_files(INTEL, config).info()["known_cells"]] * 2


def test_from_numpy_and_back(lab):
    grid, origin, res = lab.to_numpy("logodds")
    back = occmap.Map.from_numpy(grid, origin, res, layer="logodds")
    assert occmap.compare(back, lab, exact=True)["exact"]
    g2, o2, r2 = back.to_numpy("logodds")
    assert np.array_equal(g2, grid, equal_nan=True) and o2 == origin and r2 == res
    p = occmap.Map.from_numpy(lab.to_numpy()[0], origin, res)
    assert occmap.compare(p, lab)["agreement"] == 1.0
    cube = np.full((2, 3, 4), np.nan)
    cube[1, 2, 3] = 0.9
    m = occmap.Map.from_numpy(cube, (1.0, 2.0, 3.0), 0.5)
    assert m.dims == "3d" and m.occupancy((1.0 + 3 * 0.5 + 0.1, 2.0 + 2 * 0.5 + 0.1, 3.0 + 0.5 + 0.1)) == 1
    with pytest.raises(ValueError, match="probability"):
        occmap.Map.from_numpy(np.array([[1.5]]), (0, 0, 0), 0.1)
    with pytest.raises(ValueError, match="2D"):
        occmap.Map.from_numpy(np.zeros(4), (0, 0, 0), 0.1)
    empty = occmap.Map(occmap.MapConfig(resolution=0.2, dims="3d"))
    assert empty.dims == "3d" and empty.bounds() is None and empty.resolution == 0.2


def test_log_odds_at_points(lab):
    centers, probs = lab.cells("known")
    lo = lab.log_odds(centers[:500])
    assert np.allclose(1 / (1 + np.exp(-lo)), probs[:500])
    assert np.isnan(lab.log_odds((500.0, 500.0, 0.0)))
