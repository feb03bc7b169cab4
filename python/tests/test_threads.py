"""Ctrl-C during a long insert, one Mapper shared by threads, and batch
queries with bad rows."""

import _thread
import threading
import time

import numpy as np
import pytest

import occmap


def shell(n, seed=1, r=(2.0, 8.0)):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * rng.uniform(*r, (n, 1))


def test_ctrl_c_stops_a_long_insert_and_leaves_the_map_as_it_was():
    M3 = occmap.MapConfig(resolution=0.1, dims="3d")
    m = occmap.Mapper(M3, backend="cpu")
    m.insert_pointcloud(shell(5000, seed=2), (0.0, 0.0, 0.0))
    before, stats = m.map(), m.stats
    # Long enough that the insert is still running when the signal comes,
    # on an idle machine too.
    big = shell(2_000_000)
    timer = threading.Timer(0.2, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        m.insert_pointcloud(big, (0.0, 0.0, 0.0))
    waited = time.perf_counter() - t0
    timer.join()
    # Raised soon after the signal (0.2 s in), not when the insert would end.
    assert waited < 1.5, waited
    # The map and the counts are those before the call...
    assert occmap.compare(m.map(), before, exact=True)["exact"]
    assert m.stats == stats
    # ...and the mapper goes on as if the call had not been made.
    small = shell(3000, seed=3)
    m.insert_pointcloud(small, (0.0, 0.0, 0.0))
    fresh = occmap.Mapper(M3, backend="cpu")
    fresh.insert_pointcloud(shell(5000, seed=2), (0.0, 0.0, 0.0))
    fresh.insert_pointcloud(small, (0.0, 0.0, 0.0))
    assert occmap.compare(m.map(), fresh.map(), exact=True)["exact"]
    # An insert that is not interrupted takes the same path and keeps its
    # scan; it lasts longer than the interrupted call did.
    t0 = time.perf_counter()
    m.insert_pointcloud(big, (0.0, 0.0, 0.0))
    assert time.perf_counter() - t0 > waited
    fresh.insert_pointcloud(big, (0.0, 0.0, 0.0))
    assert occmap.compare(m.map(), fresh.map())["exact"]
    assert m.stats == fresh.stats


def test_an_interrupted_insert_stops_its_worker():
    # The worker gives the mapper back soon after the signal, not when the
    # cloud's rays are all made (they are made a part at a time, the
    # signal looked at between parts): a call right after the
    # KeyboardInterrupt (it waits for the mapper's lock) is answered in a
    # small fraction of the insert's time.
    M3 = occmap.MapConfig(resolution=0.1, dims="3d")
    m = occmap.Mapper(M3, backend="cpu")
    m.insert_pointcloud(shell(5000, seed=2), (0.0, 0.0, 0.0))
    before, stats = m.map(), m.stats
    big = shell(3_000_000, seed=5)
    timer = threading.Timer(0.05, _thread.interrupt_main)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        m.insert_pointcloud(big, (0.0, 0.0, 0.0))
    t0 = time.perf_counter()
    assert m.stats == stats
    stopped = time.perf_counter() - t0
    timer.join()
    assert occmap.compare(m.map(), before, exact=True)["exact"]
    t0 = time.perf_counter()
    m.insert_pointcloud(big, (0.0, 0.0, 0.0))
    full = time.perf_counter() - t0
    assert stopped < 0.1 * full, (stopped, full)
    assert m.stats["scans"] == stats["scans"] + 1


def test_ctrl_c_inside_the_engine_batch_stops_its_worker_soon():
    # Most of a big insert is one engine batch (the CPU engine's walks of
    # the scan); the mapper's cancel flag stops it there, not when the batch
    # ends: the mapper's lock is free again after a small part of the
    # insert's time, and the map is as before, bit for bit.
    M3 = occmap.MapConfig(resolution=0.05, dims="3d")
    big = shell(2_000_000, seed=7)
    t0 = time.perf_counter()
    occmap.Mapper(M3, backend="cpu").insert_pointcloud(big, (0.0, 0.0, 0.0))
    full = time.perf_counter() - t0
    for at in (0.5,):
        m = occmap.Mapper(M3, backend="cpu")
        m.insert_pointcloud(shell(5000, seed=2), (0.0, 0.0, 0.0))
        before, stats = m.map(), m.stats
        timer = threading.Timer(at * full, _thread.interrupt_main)
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            m.insert_pointcloud(big, (0.0, 0.0, 0.0))
        raised = time.perf_counter() - t0 - at * full
        t1 = time.perf_counter()
        assert m.stats == stats
        stopped = time.perf_counter() - t1
        timer.join()
        assert raised < 0.2 + 0.05 * full, (raised, full)
        # Left to run, the batch would go on for about a third of the insert.
        assert stopped < 0.25 * full, (at, stopped, full)
        assert occmap.compare(m.map(), before, exact=True)["exact"]


def test_ctrl_c_stops_occmap_map_and_leaves_its_output(tmp_path):
    # The command line ends at SIGINT (the default action: nothing to flush,
    # outputs are written whole or not at all), and the map already at the
    # output path is untouched; nothing else is left in its folder.
    import os
    import signal
    import subprocess

    from conftest import ROOT, target_dir

    exe = os.environ.get("OCCMAP_BIN", target_dir() / "release" / "occmap")
    out = tmp_path / "map.occ"
    out.write_bytes(b"the old map")
    scene = ROOT / "scenes" / "warehouse.toml"
    p = subprocess.Popen([str(exe), "map", str(scene), "-o", str(out), "--backend", "cpu"],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    assert p.poll() is None, "the run ended before the signal: make the scene larger"
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    code = p.wait(timeout=30)
    assert time.perf_counter() - t0 < 1.0
    assert code == -signal.SIGINT
    assert out.read_bytes() == b"the old map"
    assert [x.name for x in tmp_path.iterdir()] == ["map.occ"]


def test_one_mapper_from_several_threads():
    M3 = occmap.MapConfig(resolution=0.1, dims="3d")
    m = occmap.Mapper(M3, backend="cpu")
    # Two long inserts (on workers) and two short ones.
    clouds = [shell(n, seed=s, r=(1.0, 3.0)) + 10.0 * s for s, n in enumerate([140_000, 140_000, 5000, 5000])]
    errors, snapshots = [], []

    def insert(c):
        try:
            m.insert_pointcloud(c, c.mean(axis=0))
        except Exception as e:  # noqa: BLE001 - any error fails the test below
            errors.append(e)

    def watch():
        try:
            for _ in range(5):
                snapshots.append(m.map())
                m.stats
        except Exception as e:  # noqa: BLE001
            errors.append(e)

    threads = [threading.Thread(target=insert, args=(c,)) for c in clouds] + [threading.Thread(target=watch)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert m.stats["scans"] == 4 and len(snapshots) == 5
    # Far-apart clouds: the map is that of the four in any order.
    one = occmap.Mapper(M3, backend="cpu")
    for c in clouds:
        one.insert_pointcloud(c, c.mean(axis=0))
    assert occmap.compare(m.map(), one.map())["exact"]


def test_bad_rows_answer_unknown():
    m = occmap.Mapper(occmap.MapConfig(resolution=0.1, dims="3d"), backend="cpu")
    m.insert_pointcloud(shell(20000, r=(1.0, 3.0)), (0.0, 0.0, 0.0))
    room = m.map()
    pts = shell(1000, seed=5, r=(0.0, 3.5))
    good_states, good_p = room.occupancy(pts), room.occupancy(pts, probability=True)
    bad = pts.copy()
    bad[7] = (np.nan, 0.0, 0.0)
    bad[500] = (3e5, 0.0, 0.0)  # 3,000,000 cells out: past the map's reach
    bad[999] = (0.0, np.inf, 0.0)
    states, p, lo = room.occupancy(bad), room.occupancy(bad, probability=True), room.log_odds(bad)
    rows = [7, 500, 999]
    assert (states[rows] == occmap.UNKNOWN).all() and np.isnan(p[rows]).all() and np.isnan(lo[rows]).all()
    keep = np.setdiff1d(np.arange(1000), rows)
    assert np.array_equal(states[keep], good_states[keep])
    assert np.array_equal(p[keep], good_p[keep], equal_nan=True)
    # One point still raises, naming it.
    with pytest.raises(ValueError, match="point"):
        room.occupancy((np.nan, 0.0, 0.0))
