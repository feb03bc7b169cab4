"""Every error path raises TypeError or ValueError (or OSError for files)
with a message naming what is wrong: never a panic, never a crash."""

import numpy as np
import pytest
from conftest import INTEL

import occmap

M3 = occmap.MapConfig(resolution=0.1, dims="3d")


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"resolution": 0.0}, "resolution"),
        ({"resolution": -1.0}, "resolution"),
        ({"resolution": float("nan")}, "resolution"),
        ({"max_range": -1.0}, "max_range"),
        ({"p_hit": 1.5}, "p_hit"),
        ({"p_hit": 0.3}, "p_hit"),
        ({"p_miss": 0.6}, "p_miss"),
        ({"clamp_min": 0.0}, "clamp_min"),
        ({"clamp_max": 2.0}, "clamp_max"),
        ({"min_range": -1.0}, "min_range"),
        ({"batch_scans": 0}, "batch_scans"),
        ({"batch_scans": -1}, "batch_scans must be a positive integer, got -1"),
        ({"sigma": -0.1, "model": "gaussian", "policy": "per-ray"}, "sigma"),
        ({"model": "gaussian"}, "model"),
        ({"policy": "sometimes"}, "policy"),
        ({"model": "laser"}, "model"),
        ({"dims": "4d"}, "dims"),
    ],
)
def test_bad_config_values(kwargs, field):
    with pytest.raises(ValueError, match=field):
        occmap.MapConfig(**kwargs)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"resolution": "fine"}, "resolution"),
        ({"max_range": [1]}, "max_range"),
        ({"policy": 3}, "policy"),
        ({"counts": "yes"}, "counts"),
        ({"batch_scans": 2.5}, "batch_scans"),
    ],
)
def test_bad_config_types(kwargs, field):
    with pytest.raises(TypeError, match=field):
        occmap.MapConfig(**kwargs)


def test_unknown_keyword_is_a_type_error():
    with pytest.raises(TypeError):
        occmap.MapConfig(resolutoin=0.1)
    with pytest.raises(TypeError):
        occmap.map_files(INTEL, depth_scael=0.001)


def test_defaults_are_the_clis():
    c = occmap.MapConfig()
    assert (c.resolution, c.max_range, c.policy, c.model) == (0.05, 30.0, "per-scan", "constant")
    assert (c.p_hit, c.p_miss, c.clamp_min, c.clamp_max) == (0.7, 0.4, 0.1192, 0.971)
    assert (c.counts, c.min_range, c.batch_scans, c.sigma, c.ignore_no_return) == (False, 0.0, 32, 0.05, False)
    assert "resolution=0.05" in repr(c)


def test_bad_backend():
    with pytest.raises(ValueError, match="backend"):
        occmap.Mapper(backend="tpu")


def test_bad_point_clouds():
    m = occmap.Mapper(M3)
    with pytest.raises(TypeError, match="points.*float32 or float64.*int64"):
        m.insert_pointcloud(np.zeros((4, 3), dtype=np.int64), (0, 0, 0))
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\), got \(4, 2\)"):
        m.insert_pointcloud(np.zeros((4, 2)), (0, 0, 0))
    with pytest.raises(ValueError, match="points must have 2 dimension"):
        m.insert_pointcloud(np.zeros(12), (0, 0, 0))
    with pytest.raises(ValueError, match=r"origin must have shape \(3,\)"):
        m.insert_pointcloud(np.zeros((4, 3)), (0, 0))
    with pytest.raises(TypeError, match="origin"):
        m.insert_pointcloud(np.zeros((4, 3)), ("a", 0, 0))
    with pytest.raises(TypeError, match="points"):
        m.insert_pointcloud("points", (0, 0, 0))
    with pytest.raises(ValueError, match="origin"):
        m.insert_pointcloud(np.zeros((4, 3)), (np.nan, 0, 0))
    with pytest.raises(ValueError, match="cells from the map origin"):
        m.insert_pointcloud(np.array([[1e9, 0, 0]]), (1e9 - 1, 0, 0))
    # Lists of numbers are converted; non-finite points are dropped and counted.
    m.insert_pointcloud([[1.0, 0, 0], [np.nan, 0, 0]], [0, 0, 0])
    assert m.stats["rays"] == 1 and m.stats["dropped"] == 1


def test_bad_laser_scans():
    m = occmap.Mapper()
    with pytest.raises(TypeError, match="ranges"):
        m.insert_laser_scan(np.ones(10, dtype=np.int32), 0.0, 0.1, (0, 0, 0))
    with pytest.raises(ValueError, match="ranges must have 1 dimension"):
        m.insert_laser_scan(np.ones((2, 5)), 0.0, 0.1, (0, 0, 0))
    with pytest.raises(ValueError, match="pose"):
        m.insert_laser_scan(np.ones(10), 0.0, 0.1, (0, 0))
    with pytest.raises(ValueError, match="pose"):
        m.insert_laser_scan(np.ones(10), 0.0, 0.1, (0, np.inf, 0))
    with pytest.raises(ValueError, match="laser geometry"):
        m.insert_laser_scan(np.ones(10), np.nan, 0.1, (0, 0, 0))
    with pytest.raises(ValueError, match="range_max"):
        m.insert_laser_scan(np.ones(10), 0.0, 0.1, (0, 0, 0), range_max=-1.0)
    with pytest.raises(TypeError):
        m.insert_laser_scan(np.ones(10), "zero", 0.1, (0, 0, 0))


def test_bad_depth_images():
    m = occmap.Mapper(M3)
    K = np.array([[50.0, 0, 8], [0, 50.0, 6], [0, 0, 1]])
    pose = np.eye(4)
    depth = np.full((12, 16), 1000, dtype=np.uint16)
    with pytest.raises(TypeError, match="depth.*uint16 or float32 or float64.*int32"):
        m.insert_depth(depth.astype(np.int32), K, pose)
    with pytest.raises(ValueError, match="depth must have 2 dimension"):
        m.insert_depth(np.zeros((2, 3, 4), dtype=np.uint16), K, pose)
    with pytest.raises(ValueError, match=r"K must have shape \(3, 3\)"):
        m.insert_depth(depth, np.eye(4), pose)
    with pytest.raises(ValueError, match="K: invalid camera.fx"):
        m.insert_depth(depth, np.diag([0.0, 50.0, 1.0]), pose)
    with pytest.raises(ValueError, match=r"pose must be a 4x4 matrix.*got shape \(3, 3\)"):
        m.insert_depth(depth, K, np.eye(3))
    with pytest.raises(ValueError, match="pose: the 3x3 block is not a rotation"):
        m.insert_depth(depth, K, np.diag([2.0, 1.0, 1.0, 1.0]))
    bad_row = np.eye(4)
    bad_row[3, 0] = 1.0
    with pytest.raises(ValueError, match="last row"):
        m.insert_depth(depth, K, bad_row)
    with pytest.raises(ValueError, match="depth_scale"):
        m.insert_depth(depth, K, pose, depth_scale=0.0)
    with pytest.raises(ValueError, match="stride"):
        m.insert_depth(depth, K, pose, depth_stride=0)
    with pytest.raises(ValueError, match="trunc"):
        m.insert_depth(depth, K, pose, depth_trunc=-1.0)
    m.insert_depth(depth, K, pose)
    assert m.stats["rays"] == 12 * 16


def test_bad_inputs_to_map_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothing.log"):
        occmap.map_files(tmp_path / "nothing.log")
    with pytest.raises(TypeError, match="paths"):
        occmap.map_files(42)
    for kw, field in [({"format": "tiff"}, "format"), ({"pose": "gps"}, "pose"), ({"up": "w"}, "up"),
                      ({"backend": "tpu"}, "backend")]:
        with pytest.raises(ValueError, match=field):
            occmap.map_files(INTEL, **kw)
    bad = tmp_path / "bad.log"
    bad.write_text("FLASER 3 1.0 1.0 1.0 0 0 0 0 0 0 1.0 host 1.0\nFLASER 3 1.0 x 1.0 0 0 0 0 0 0 2.0 host 2.0\n")
    # The message names the file, the line and the field.
    with pytest.raises(ValueError, match=r"bad.log:2: field"):
        occmap.map_files(bad)
    with pytest.warns(UserWarning, match="skipped 1 bad reading"):
        m = occmap.map_files(bad, skip_bad=True)
    assert m.info()["known_cells"] > 0
    empty = tmp_path / "empty.log"
    empty.write_text("")
    with pytest.raises(ValueError, match="empty"):
        occmap.map_files(empty)


def test_bad_maps_and_queries(tmp_path):
    m = occmap.map_files(INTEL, occmap.MapConfig(resolution=0.2))
    notmap = tmp_path / "x.occ"
    notmap.write_text("hello")
    with pytest.raises(ValueError, match="x.occ"):
        occmap.load(notmap)
    with pytest.raises(FileNotFoundError):
        occmap.load(tmp_path / "none.occ")
    with pytest.raises(ValueError, match="extension"):
        m.save(tmp_path / "map.tiff")
    with pytest.raises(ValueError, match="layer"):
        m.to_numpy("counts")
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        m.occupancy(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="point"):
        m.occupancy([np.inf, 0, 0])
    with pytest.raises(ValueError, match="one point"):
        m.query(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="direction"):
        m.cast_ray((0, 0, 0), (0, 0, 1))  # no direction in the plane of a 2D map
    with pytest.raises(ValueError, match="max_range"):
        m.cast_ray((0, 0, 0), (1, 0, 0), max_range=-1.0)
    with pytest.raises(ValueError, match="which"):
        m.cells("walls")
    with pytest.raises(ValueError, match="box"):
        m.cells("known", box=((1, 1, 0), (0, 0, 0)))
    with pytest.raises(ValueError, match="style"):
        m.render_png(tmp_path / "a.png", style="neon")
    with pytest.raises(ValueError, match="estimate"):
        m.render_png(tmp_path / "a.png", estimate="guess")
    with pytest.raises(ValueError, match="counts"):
        m.render_png(tmp_path / "a.png", estimate="ml")
    m3 = occmap.Mapper(M3)
    m3.insert_pointcloud(np.array([[1.0, 1.0, 1.0]]), (0.0, 0.0, 0.05))
    with pytest.raises(ValueError, match="layer"):
        m3.map().render_png(tmp_path / "b.png", slice=25.0)
    with pytest.raises(ValueError, match="view"):
        m3.map().render_png(tmp_path / "b.png", slice=0.05, heightmap=True)
    with pytest.raises(ValueError, match="project"):
        m3.map().render_png(tmp_path / "b.png", project="w")
    with pytest.raises(ValueError, match="slice"):
        m3.map().render_png(tmp_path / "b.png", slice="q=1")
    with pytest.raises(TypeError, match="slice"):
        m3.map().render_png(tmp_path / "b.png", slice=[1])
    with pytest.raises(TypeError):
        occmap.compare(m, "not a map")


def test_messages_speak_python(tmp_path):
    m = occmap.Mapper(M3)
    K = np.array([[50.0, 0, 8], [0, 50.0, 6], [0, 0, 1]])
    depth = np.full((12, 16), 1000, dtype=np.uint16)
    with pytest.raises(ValueError, match="depth_stride must be a positive integer, got -1"):
        m.insert_depth(depth, K, np.eye(4), depth_stride=-1)
    with pytest.raises(ValueError, match="depth_stride must be a positive integer, got -1"):
        occmap.map_files(INTEL, depth_stride=-1)
    with pytest.raises(TypeError, match="points must be an array of numbers, got None"):
        m.insert_pointcloud(None, (0, 0, 0))
    m.insert_pointcloud(np.array([[1.0, 1.0, 1.0]]), (0.0, 0.0, 1.05))
    grid = m.map()
    with pytest.raises(ValueError, match="PNG"):
        grid.render_png(tmp_path / "x.jpg")
    assert not (tmp_path / "x.jpg").exists()
    # save takes the slice forms render_png takes.
    assert [p.name for p in grid.save(tmp_path / "a.pgm", slice="z=1.05")] == ["a.pgm", "a.yaml"]
    assert (tmp_path / "a.pgm").read_bytes() == (grid.save(tmp_path / "b.pgm", slice=1.05) and (tmp_path / "b.pgm").read_bytes())
    with pytest.raises(ValueError, match="horizontal"):
        grid.save(tmp_path / "c.pgm", slice="x=1")
    # help() shows the defaults.
    assert "resolution=0.05" in occmap.MapConfig.__text_signature__
    assert "units" not in occmap.MapConfig.__doc__ and "(m, 0.05)" in occmap.MapConfig.__doc__


def test_a_cloud_into_a_2d_map_warns():
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1, dims="2d"))
    with pytest.warns(UserWarning, match="2D map"):
        m.insert_pointcloud(np.array([[1.0, 1.0, 1.0]]), (0.0, 0.0, 0.0))
    laser_first = occmap.Mapper(occmap.MapConfig(resolution=0.1))
    laser_first.insert_laser_scan(np.ones(10), 0.0, 0.1, (0, 0, 0))
    with pytest.warns(UserWarning, match="z is dropped"):
        laser_first.insert_pointcloud(np.array([[1.0, 1.0, 1.0]]), (0.0, 0.0, 0.0))
