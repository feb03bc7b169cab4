"""occmap.dask on a LocalCluster of two worker processes: the tile store it
makes is the single-process store file for file (so its merge is the
untiled map byte for byte), also when a worker dies mid-run; and map_many
makes one map per scan set, each the CLI's."""

import filecmp
import os
from pathlib import Path

import pytest
from dask.distributed import Client, LocalCluster

import occmap.dask as odask

from conftest import DATA, target_dir

STREET = DATA / "tiles" / "street.toml"
CONFIG = {"resolution": 0.2, "max_range": 8, "backend": "cpu"}
FLAGS = ["--resolution", "0.2", "--max-range", "8", "--backend", "cpu"]
BIN = os.environ.get("OCCMAP_BIN", str(target_dir() / "release" / "occmap"))


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def files(store):
    return sorted(
        p.relative_to(store).as_posix() for p in Path(store).rglob("*") if p.is_file()
    )


def assert_same_store(a, b):
    assert files(a) == files(b)
    for f in files(a):
        assert filecmp.cmp(Path(a) / f, Path(b) / f, shallow=False), f


@pytest.fixture(scope="module")
def single(tmp_path_factory, cli):
    """The single-process store and the untiled map."""
    d = tmp_path_factory.mktemp("single")
    cli("map", STREET, *FLAGS, "--tiles", d / "store", "--tile-size", "3.2",
        "--group-tiles", "4")
    cli("map", STREET, *FLAGS, "-o", d / "full.occ")
    return d


def check_store(store, single, cli, exact):
    assert_same_store(store, single / "store")
    merged = Path(store).parent / "merged.occ"
    cli("merge", store, "-o", merged)
    assert merged.read_bytes() == (single / "full.occ").read_bytes()
    exact(merged, single / "full.occ")


def test_local_cluster_makes_the_identical_store(client, single, tmp_path, cli, exact):
    manifest = odask.map_tiled([STREET], CONFIG, tile_size=3.2, client=client,
                               out=tmp_path / "store", group_tiles=4, binary=BIN)
    assert len(manifest["tiles"]) > 10
    check_store(tmp_path / "store", single, cli, exact)


def test_a_worker_killed_mid_run_leaves_the_store_exact(client, single, tmp_path, cli, exact):
    marker = tmp_path / "killed"
    odask.map_tiled([STREET], CONFIG, tile_size=3.2, client=client,
                    out=tmp_path / "store", group_tiles=4, binary=BIN,
                    _kill_marker=str(marker))
    assert marker.exists(), "no worker was killed"
    check_store(tmp_path / "store", single, cli, exact)


def test_load_reads_a_store_as_the_untiled_map(single, tmp_path):
    """occmap.load(DIR) joins the store's tiles into the untiled map: saved,
    it is the untiled .occ byte for byte, and it answers queries as that
    map does; a damaged tile is an error naming it."""
    import shutil

    import numpy as np

    import occmap

    store = occmap.load(single / "store")
    full = occmap.load(single / "full.occ")
    assert occmap.compare(store, full, exact=True)["exact"]
    store.save(tmp_path / "loaded.occ")
    assert (tmp_path / "loaded.occ").read_bytes() == (single / "full.occ").read_bytes()
    pts = np.array([[x, y, 1.0] for x in np.arange(1, 47, 1.3) for y in np.arange(0.5, 9.5, 0.7)])
    assert np.array_equal(store.occupancy(pts), full.occupancy(pts))
    assert (full.occupancy(pts) != occmap.UNKNOWN).any()

    broken = tmp_path / "broken"
    shutil.copytree(single / "store", broken)
    tile = sorted((broken / "tiles").glob("t_*.occ.zst"))[0]
    data = bytearray(tile.read_bytes())
    data[len(data) // 2] ^= 0x40
    tile.write_bytes(bytes(data))
    with pytest.raises(Exception, match=tile.name):
        occmap.load(broken)


def test_map_many_one_map_per_scan_set(client, tmp_path, cli):
    sets = [STREET, DATA / "2d" / "intel.gfs.log"]
    paths = odask.map_many(sets, {"resolution": 0.2, "backend": "cpu"}, client=client,
                           out_dir=tmp_path / "maps", binary=BIN)
    assert [Path(p).name for p in paths] == ["map-0000.occ", "map-0001.occ"]
    for s, p in zip(sets, paths):
        cli("map", s, "--resolution", "0.2", "--backend", "cpu", "-o", tmp_path / "one.occ")
        assert Path(p).read_bytes() == (tmp_path / "one.occ").read_bytes()


def test_cli_flags():
    assert odask.cli_flags({"resolution": 0.1, "counts": True, "skip_bad": False,
                            "policy": "per-ray"}) == [
        "--resolution", "0.1", "--counts", "--policy", "per-ray"]


def test_a_file_url_store_is_the_local_store_also_with_a_worker_killed(
        client, single, tmp_path, cli, exact):
    """out= an fsspec URL: each worker maps its group in a folder of its own
    and uploads the tiles; with a worker killed mid-run (its task retried,
    its group uploaded again) the store at the URL is the local store file
    for file, with no half-uploaded file left."""
    url = (tmp_path / "store").as_uri()
    assert url.startswith("file:///")
    marker = tmp_path / "killed"
    manifest = odask.map_tiled([STREET], CONFIG, tile_size=3.2, client=client, out=url,
                               group_tiles=4, binary=BIN, _kill_marker=str(marker))
    assert marker.exists(), "no worker was killed"
    assert len(manifest["tiles"]) > 10
    check_store(tmp_path / "store", single, cli, exact)
    assert not list(Path(tmp_path / "store").rglob("*.part-*"))


def test_a_url_holding_another_maps_plan_is_refused(client, single, tmp_path):
    """The plan already at the URL is taken only if it is this map's: the
    plan run checks it, and nothing is mapped or written."""
    store = tmp_path / "store"
    store.mkdir()
    (store / "plan.json").write_bytes((single / "store" / "plan.json").read_bytes())
    other = dict(CONFIG, resolution=0.1)
    with pytest.raises(odask.OccmapError, match="resolution 0.2 m, this run asks 0.1 m"):
        odask.map_tiled([STREET], other, tile_size=3.2, client=client, out=store.as_uri(),
                        group_tiles=4, binary=BIN)
    assert sorted(p.name for p in store.iterdir()) == ["plan.json"]


def test_a_url_without_fsspec_or_its_file_system_is_a_clear_error(
        client, tmp_path, monkeypatch):
    def tiled(out):
        odask.map_tiled([STREET], CONFIG, tile_size=3.2, client=client, out=out, binary=BIN)

    with pytest.raises(ValueError, match="cannot open the file system of 'nosuchfs://a/b'"):
        tiled("nosuchfs://a/b")
    with pytest.raises(ValueError, match="memory:// file system is each process's own"):
        tiled("memory://store")
    monkeypatch.setitem(__import__("sys").modules, "fsspec", None)
    with pytest.raises(ImportError, match="needs fsspec"):
        tiled((tmp_path / "store").as_uri())
    assert not (tmp_path / "store").exists()


def test_the_manifest_from_the_entries_alone(single, tmp_path, cli):
    """--tile-manifest (what a URL store's client runs on its plan and the
    groups' entries, without the tiles) writes the store's manifest byte for
    byte; a group without entries is an error naming its tile."""
    import shutil

    local = tmp_path / "entries"
    (local / "tiles").mkdir(parents=True)
    shutil.copy(single / "store" / "plan.json", local / "plan.json")
    done = sorted((single / "store" / "tiles").glob("done_*.json"))
    for f in done:
        shutil.copy(f, local / "tiles" / f.name)
    args = ["map", STREET, *FLAGS, "--tiles", local, "--tile-size", "3.2", "--group-tiles", "4"]
    cli(*args, "--tile-manifest")
    assert (local / "manifest.json").read_bytes() == (
        single / "store" / "manifest.json").read_bytes()
    (local / "manifest.json").unlink()
    (local / "tiles" / done[1].name).unlink()
    p = cli(*args, "--tile-manifest", check=False)
    assert p.returncode == 2, p.stderr
    assert "has no entry" in p.stderr and "tile (" in p.stderr, p.stderr
    assert not (local / "manifest.json").exists()
