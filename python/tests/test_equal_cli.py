"""Maps from Python equal the CLI's maps of the same inputs, cell for cell
(`occmap compare --exact`, both directions)."""

import numpy as np
import pytest
from conftest import (
    FLASER_ANGLE_MIN,
    FLASER_INCREMENT,
    INTEL,
    NO_RETURN,
    RGBD,
    read_flaser,
    write_pcd,
    write_png16,
)

import occmap


def test_version_is_the_crates():
    root = open(INTEL.parents[3] / "python" / "Cargo.toml").read()
    assert f'version = "{occmap.__version__}"' in root


def test_map_files_intel_equals_cli(tmp_path, cli, exact):
    occmap.map_files([str(INTEL)], occmap.MapConfig(resolution=0.05)).save(tmp_path / "py.occ")
    cli("map", INTEL, "--resolution", "0.05", "-o", tmp_path / "cli.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")


def test_map_files_flags_equal_cli(tmp_path, cli, exact):
    config = occmap.MapConfig(resolution=0.1, policy="per-ray", max_range=20.0, counts=True, ignore_no_return=True)
    m = occmap.map_files(INTEL, config, backend="cpu", pose="odom")
    m.save(tmp_path / "py.occ")
    cli("map", INTEL, "--resolution", "0.1", "--policy", "per-ray", "--max-range", "20", "--counts",
        "--ignore-no-return", "--pose", "odom", "--backend", "cpu", "-o", tmp_path / "cli.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")


def test_laser_scans_from_numpy_equal_cli(tmp_path, cli, exact):
    mapper = occmap.Mapper(occmap.MapConfig(resolution=0.05))
    for ranges, pose in read_flaser(INTEL):
        mapper.insert_laser_scan(ranges, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
    assert mapper.stats["scans"] == 910
    mapper.map().save(tmp_path / "py.occ")
    cli("map", INTEL, "--resolution", "0.05", "--clear-no-return", "-o", tmp_path / "cli.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")


def test_snapshot_mid_run_equals_a_run_over_the_prefix(tmp_path, exact):
    scans = list(read_flaser(INTEL))
    config = occmap.MapConfig(resolution=0.1)
    whole, prefix = occmap.Mapper(config), occmap.Mapper(config)
    for i, (r, pose) in enumerate(scans):
        whole.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
        if i < 333:
            prefix.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
        if i == 332:
            mid = whole.map()
    d = occmap.compare(mid, prefix.map())
    assert d["exact"] and d["agree"] > 100_000, d
    # The mapper went on after the snapshot: its final map is the whole run's.
    assert not occmap.compare(mid, whole.map())["exact"]
    assert occmap.compare(whole.map(), occmap.map_files(INTEL, config, clear_no_return=True))["exact"]


@pytest.fixture(scope="module")
def pcd_dir(tmp_path_factory):
    """Three ASCII PCD clouds of a box room seen from three viewpoints;
    values are float32-exact so every reader gets the same numbers."""
    d = tmp_path_factory.mktemp("clouds")
    rng = np.random.default_rng(7)
    clouds = []
    for i, vp in enumerate([(0.5, 0.25, 1.0), (1.5, -0.75, 1.25), (-1.0, 1.0, 0.75)]):
        # Points on the walls of a 6 m x 6 m x 3 m room, in the sensor frame.
        n = 4000
        p = rng.uniform(-3, 3, (n, 3))
        axis = rng.integers(0, 3, n)
        p[np.arange(n), axis] = np.where(rng.random(n) < 0.5, -3.0, 3.0)
        p[:, 2] = np.clip(p[:, 2], 0.0, 3.0) - vp[2]
        p = p.astype(np.float32).astype(np.float64)
        write_pcd(d / f"cloud-{i}.pcd", p, vp)
        clouds.append((p, np.array(vp)))
    return d, clouds


def test_pcd_directory_equals_cli(tmp_path, cli, exact, pcd_dir):
    d, clouds = pcd_dir
    config = occmap.MapConfig(resolution=0.1, max_range=10.0)
    occmap.map_files([d], config).save(tmp_path / "py.occ")
    cli("map", d, "--resolution", "0.1", "--max-range", "10", "-o", tmp_path / "cli.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")
    # The same clouds from NumPy, in the world frame.
    mapper = occmap.Mapper(config)
    for p, vp in clouds:
        mapper.insert_pointcloud(p + vp, vp)
    mapper.map().save(tmp_path / "np.occ")
    exact(tmp_path / "np.occ", tmp_path / "cli.occ")


def test_float32_and_float64_points_agree():
    rng = np.random.default_rng(3)
    p = rng.uniform(-4, 4, (5000, 3)).astype(np.float32)
    a, b = occmap.Mapper(occmap.MapConfig(resolution=0.2)), occmap.Mapper(occmap.MapConfig(resolution=0.2))
    a.insert_pointcloud(p, (0.0, 0.0, 0.0))
    b.insert_pointcloud(p.astype(np.float64), np.zeros(3))
    # A strided (non-contiguous) view is read in place too.
    c = occmap.Mapper(occmap.MapConfig(resolution=0.2))
    wide = np.zeros((5000, 6))
    wide[:, ::2] = p
    c.insert_pointcloud(wide[:, ::2], [0, 0, 0])
    assert occmap.compare(a.map(), b.map())["exact"]
    assert occmap.compare(a.map(), c.map())["exact"]


def test_rgbd_frames_equal_cli(tmp_path, cli, exact):
    config = occmap.MapConfig(resolution=0.05, max_range=8.0)
    occmap.map_files([RGBD], config, up="y", depth_stride=2).save(tmp_path / "py.occ")
    cli("map", RGBD, "--up", "y", "--resolution", "0.05", "--max-range", "8", "--depth-stride", "2",
        "-o", tmp_path / "cli.occ")
    exact(tmp_path / "py.occ", tmp_path / "cli.occ")


def test_depth_from_numpy_equals_cli(tmp_path, cli, exact):
    """A depth frame written as files for the CLI and given as arrays to
    insert_depth, uint16 (with depth_scale) and float32 metres."""
    h, w = 48, 64
    v, u = np.mgrid[0:h, 0:w]
    depth = (1500 + 10 * u + 7 * v).astype(np.uint16)
    depth[::5, ::3] = 0  # no reading
    K = np.array([[60.0, 0, 31.5], [0, 60.0, 23.5], [0, 0, 1]])
    c, s = np.cos(0.3), np.sin(0.3)
    pose = np.array([[c, -s, 0, 0.5], [s, c, 0, -0.25], [0, 0, 1, 1.0], [0, 0, 0, 1]])
    frames = tmp_path / "frames"
    frames.mkdir()
    write_png16(frames / "frame-000000.depth.png", depth)
    np.savetxt(frames / "frame-000000.pose.txt", pose, fmt="%.17g")
    np.savetxt(frames / "camera-intrinsics.txt", K, fmt="%.17g")
    cli("map", frames, "--resolution", "0.05", "--depth-scale", "0.002", "-o", tmp_path / "cli.occ")

    mapper = occmap.Mapper(occmap.MapConfig(resolution=0.05))
    mapper.insert_depth(depth, K, pose, depth_scale=0.002)
    mapper.map().save(tmp_path / "u16.occ")
    exact(tmp_path / "u16.occ", tmp_path / "cli.occ")

    # float32 metres: the same depths where they are float32-exact.
    metres = depth.astype(np.float64) * 0.002
    mapper = occmap.Mapper(occmap.MapConfig(resolution=0.05))
    mapper.insert_depth(metres, K, pose)
    mapper.map().save(tmp_path / "f64.occ")
    exact(tmp_path / "f64.occ", tmp_path / "cli.occ")
    m32 = occmap.Mapper(occmap.MapConfig(resolution=0.05))
    m32.insert_depth(metres.astype(np.float32), K, pose)
    assert m32.stats["rays"] == mapper.stats["rays"] > 2000


def test_gpu_backend_equals_cpu_backend():
    """The Python surface reaches both engines; they agree exactly."""
    scans = list(read_flaser(INTEL))[:64]
    maps = []
    for backend in ("cpu", "gpu"):
        m = occmap.Mapper(occmap.MapConfig(resolution=0.1, dims="2d"), backend=backend)
        for r, pose in scans:
            m.insert_laser_scan(r, FLASER_ANGLE_MIN, FLASER_INCREMENT, pose, range_max=NO_RETURN)
        maps.append(m.map())
    assert occmap.compare(*maps)["exact"]
