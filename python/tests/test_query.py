"""Map queries in world coordinates, arrays, files and pictures, on the
Intel lab (intel.gfs.log at 5 cm, no-returns ignored)."""

import json
import threading

import numpy as np
import pytest
from conftest import INTEL

import occmap

WALL = (-7.625, -16.175, 0.0)  # the south wall of the lab's south corridor
CORRIDOR = (-7.625, -16.975, 0.0)  # 0.8 m south of it, in the corridor


@pytest.fixture(scope="module")
def intel():
    return occmap.map_files(INTEL, occmap.MapConfig(resolution=0.05, ignore_no_return=True))


@pytest.fixture(scope="module")
def intel_file(intel, tmp_path_factory):
    p = tmp_path_factory.mktemp("intel") / "intel.occ"
    intel.save(p)
    return p


def test_point_states_and_probabilities(intel):
    assert intel.occupancy(WALL) == occmap.OCCUPIED
    assert intel.occupancy(CORRIDOR) == occmap.FREE
    assert intel.occupancy((500.0, 500.0, 0.0)) == occmap.UNKNOWN
    states = intel.occupancy(np.array([WALL, CORRIDOR, (500.0, 500.0, 0.0)]))
    assert states.dtype == np.int8 and states.tolist() == [1, 0, -1]
    # A 2D map takes (N, 2) points too, and ignores z.
    assert intel.occupancy(np.array([WALL[:2], CORRIDOR[:2]])).tolist() == [1, 0]
    assert intel.occupancy((WALL[0], WALL[1], 7.0)) == occmap.OCCUPIED
    p = intel.occupancy(np.array([WALL, CORRIDOR, (500.0, 500.0, 0.0)]), probability=True)
    assert p[0] > 0.5 >= p[1] and np.isnan(p[2])


def test_query_matches_the_cli(intel, intel_file, cli):
    for point in (WALL, CORRIDOR, (500.0, 500.0, 0.0)):
        q = intel.query(point)
        c = json.loads(cli("query", intel_file, "--point", ",".join(map(str, point)), "--json").stdout)
        assert q == c
    assert intel.query(WALL)["state"] == "occupied"
    assert intel.query(CORRIDOR)["state"] == "free"
    assert intel.query(WALL[:2]) == intel.query(WALL)  # a 2D map: X, Y is enough


def test_cast_ray_hits_the_wall(intel, intel_file, cli):
    hit = intel.cast_ray(CORRIDOR, (0.0, 1.0, 0.0))
    assert intel.occupancy(hit["center"]) == occmap.OCCUPIED
    assert hit["center"][:2] == pytest.approx(WALL[:2])
    assert hit["distance"] == pytest.approx(0.8)
    assert intel.cast_ray(CORRIDOR, (0.0, 1.0, 0.0), max_range=0.5) is None
    # Unnormalised directions are the same ray.
    assert intel.cast_ray(CORRIDOR, (0.0, 3.0, 0.0)) == hit
    o = ",".join(map(str, CORRIDOR))
    c = json.loads(cli("query", intel_file, "--ray", o, "0,1,0", "--json").stdout)
    assert c["hit"] and c["cell"] == hit["cell"] and c["distance"] == hit["distance"]
    # Far outside the map there is nothing to hit.
    assert intel.cast_ray((500.0, 500.0, 0.0), (1.0, 0.0, 0.0)) is None


def test_to_numpy_is_the_npy_export(intel, intel_file, tmp_path, cli):
    for layer, flag in (("probability", []), ("logodds", ["--log-odds"])):
        a, origin, res = intel.to_numpy(layer)
        cli("export", intel_file, tmp_path / "e.npy", *flag)
        e = np.load(tmp_path / "e.npy")
        meta = json.loads((tmp_path / "e.npy.json").read_text())
        assert a.dtype == e.dtype == np.float32 and a.shape == e.shape
        assert np.array_equal(a, e, equal_nan=True)
        assert list(origin) == meta["origin"] and res == meta["resolution"] == 0.05
    # Indexing [y][x] from the origin finds the wall.
    a, origin, res = intel.to_numpy()
    iy, ix = int((WALL[1] - origin[1]) / res), int((WALL[0] - origin[0]) / res)
    assert a[iy, ix] > 0.5
    with pytest.raises(ValueError, match="slice"):
        intel.to_numpy(slice=0.0)


def test_cells_bounds_info(intel, intel_file, cli):
    info = json.loads(cli("info", intel_file, "--json").stdout)
    assert intel.info() == info
    centers, probs = intel.cells("occupied")
    assert centers.shape == (info["occupied_cells"], 3) and (probs > 0.5).all()
    free, fp = intel.cells("free")
    assert len(free) == info["free_cells"] and (fp <= 0.5).all()
    assert len(intel.cells("known")[0]) == info["known_cells"]
    lo, hi = intel.bounds()
    # info rounds its bounds to a nanometre; bounds() is the exact arithmetic.
    assert list(lo) == pytest.approx(info["bounds_min"], abs=1e-9)
    assert list(hi) == pytest.approx(info["bounds_max"], abs=1e-9)
    # A box: only cells inside it, and all of them.
    box = ((-8.0, -17.0, 0.0), (-7.0, -16.0, 0.0))
    inside, _ = intel.cells("known", box=box)
    assert len(inside) > 300
    # The box holds the cells of its corner points and those between.
    every, _ = intel.cells("known")
    cell = np.floor(every[:, :2] / 0.05)
    lo_c, hi_c = np.floor(np.array(box[0][:2]) / 0.05), np.floor(np.array(box[1][:2]) / 0.05)
    expect = every[((cell >= lo_c) & (cell <= hi_c)).all(axis=1)]
    assert sorted(map(tuple, inside)) == sorted(map(tuple, expect))
    assert occmap.Mapper().map().bounds() is None


def test_files_round_trip(intel, tmp_path, exact, cli):
    written = intel.save(tmp_path / "a.bt")
    assert [p.name for p in written] == ["a.bt"]
    back = occmap.load(tmp_path / "a.bt")
    assert back.info()["format"] == "bt" and back.info()["map"]["occupied_cells"] == intel.info()["occupied_cells"]
    intel.save(tmp_path / "a.occ")
    exact(tmp_path / "a.occ", tmp_path / "a.occ")
    assert occmap.compare(occmap.load(tmp_path / "a.occ"), intel)["exact"]
    assert [p.name for p in intel.save(tmp_path / "m.pgm")] == ["m.pgm", "m.yaml"]
    assert [p.name for p in intel.save(tmp_path / "m.npy", log_odds=True)] == ["m.npy", "m.npy.json"]
    w, h = intel.render_png(tmp_path / "m.png", style="probability")
    assert (tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG" and w > 100 and h > 100
    # The same picture as `occmap render`.
    intel.render_png(tmp_path / "py.png")
    cli("render", tmp_path / "a.occ", "-o", tmp_path / "cli.png")
    assert (tmp_path / "py.png").read_bytes() == (tmp_path / "cli.png").read_bytes()
    intel.render_png(tmp_path / "bare.png", annotations=False)
    assert (tmp_path / "bare.png").read_bytes() != (tmp_path / "py.png").read_bytes()


def test_mapping_releases_the_gil():
    """Another Python thread runs while a million points are mapped."""
    points = np.random.default_rng(5).uniform(-10, 10, (1_000_000, 3))
    mapper = occmap.Mapper(occmap.MapConfig(resolution=0.2, dims="3d"), backend="cpu")
    count, stop = [0], threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    t = threading.Thread(target=spin)
    t.start()
    try:
        before = count[0]
        mapper.insert_pointcloud(points, (0.0, 0.0, 0.0))
        during = count[0] - before
    finally:
        stop.set()
        t.join()
    assert mapper.stats["rays"] == 1_000_000
    assert during > 1000, during
