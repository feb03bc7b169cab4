"""Batched ray casts and `to_numpy` on the RGB-D study room at 2 cm.

Maps the five RGB-D frames (tests/data/3d/rgbd_studyroom, up y) at 2 cm on
the CPU, then times, in the same run
  - `Map.cast_ray` of (N, 3) origins and directions (rays/s), with unknown
    cells passed and stopping rays, against a Python loop of one-ray casts;
    and the cells those walks visited per second (its `cells`: a cell a
    ray walks is the unit of work one `occupancy` lookup is);
  - `Map.occupancy` of (N, 3) points (points/s), the same points as the
    cells the rays visit would be: uniform in the map's bounds;
  - `Map.to_numpy()`: seconds and the peak memory it adds (VmHWM, reset
    before the call), against the grid's own size and against the .npy
    round trip (`save` + `numpy.load`).

    python python/bench/rays_grid.py [--rays 1000000] [--resolution 0.02]
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import occmap

ROOT = Path(__file__).resolve().parents[2]
RGBD = ROOT / "tests" / "data" / "3d" / "rgbd_studyroom"


def rss_kib(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(field)


def peak_added(f):
    """(result, seconds, MiB the peak resident memory rose above the start)."""
    Path("/proc/self/clear_refs").write_text("5")  # resets VmHWM to VmRSS
    start = rss_kib("VmRSS")
    t = time.perf_counter()
    out = f()
    seconds = time.perf_counter() - t
    return out, seconds, (rss_kib("VmHWM") - start) / 1024


def grid_rows(path):
    """`to_numpy` and the `.npy` round trip of the map at `path`."""
    room = occmap.load(path)
    (grid, _, _), secs, added = peak_added(lambda: room.to_numpy())
    mib = grid.nbytes / 2**20
    print(f"  to_numpy()                      {secs:.3f} s, grid {grid.shape} {mib:.0f} MiB, "
          f"peak memory +{added:.0f} MiB")
    del grid
    with tempfile.TemporaryDirectory() as tmp:
        def npy_round_trip():
            room.save(Path(tmp) / "g.npy")
            return np.load(Path(tmp) / "g.npy")

        _, secs, added = peak_added(npy_round_trip)
        print(f"  .npy save + numpy.load          {secs:.3f} s, peak memory +{added:.0f} MiB")
    return 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--grid", help=argparse.SUPPRESS)
    ap.add_argument("--rays", type=int, default=1_000_000)
    ap.add_argument("--resolution", type=float, default=0.02)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    if a.grid:
        return grid_rows(a.grid)

    t = time.perf_counter()
    config = occmap.MapConfig(resolution=a.resolution, max_range=8.0)
    room = occmap.map_files(RGBD, config, backend="cpu", up="y")
    print(f"RGB-D room at {a.resolution} m: {room} (mapped in {time.perf_counter() - t:.1f} s); "
          f"load average {os.getloadavg()[0]:.1f}, best of {a.runs}")

    lo, hi = room.bounds()
    centre = (np.array(lo) + np.array(hi)) / 2
    rng = np.random.default_rng(1)
    origins = centre + rng.uniform(-0.5, 0.5, (a.rays, 3))
    dirs = rng.normal(size=(a.rays, 3))
    points = rng.uniform(lo, hi, (a.rays, 3))
    # Interleaved, so that load on the machine hits all alike.
    times = {True: [], False: [], "occupancy": []}
    for _ in range(a.runs):
        for ignore in (True, False):
            times[ignore].append(_timed(lambda: room.cast_ray(origins, dirs, ignore_unknown=ignore)))
        times["occupancy"].append(_timed(lambda: room.occupancy(points)))
    for ignore in (True, False):
        out = room.cast_ray(origins, dirs, ignore_unknown=ignore)
        best = min(times[ignore])
        cells = int(out["cells"].sum())
        what = "unknown passed " if ignore else "unknown stops  "
        print(f"  cast_ray, {a.rays:,} rays, {what} {a.rays / best / 1e6:.2f} M rays/s, "
              f"{cells / best / 1e6:.0f} M cells walked/s ({cells / a.rays:.0f} a ray, "
              f"{out['hit'].mean():.0%} hit)")
    print(f"  occupancy, {a.rays:,} points          {a.rays / min(times['occupancy']) / 1e6:.2f} M points/s")
    out = room.cast_ray(origins, dirs)
    n_loop = min(a.rays, 20_000)
    t = time.perf_counter()
    for i in range(n_loop):
        room.cast_ray(origins[i], dirs[i])
    loop = n_loop / (time.perf_counter() - t)
    print(f"  cast_ray, one ray a call        {loop / 1e6:.3f} M rays/s")

    # The grid rows run in a fresh process with a fixed mmap threshold:
    # here the casts' freed buffers would be reused and hide the peak.
    with tempfile.TemporaryDirectory() as tmp:
        room.save(Path(tmp) / "room.occ")
        env = dict(os.environ, MALLOC_MMAP_THRESHOLD_="131072")
        subprocess.run([sys.executable, __file__, "--grid", str(Path(tmp) / "room.occ")],
                       env=env, check=True)
    return 0


def _timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


if __name__ == "__main__":
    sys.exit(main())
