"""1 M points per call from NumPy against `occmap map` on the same points.

Writes the points as a binary PCD (float64, so both read the same numbers),
maps them with the CLI (its `rays_per_second`: sensor to rays, the stages,
the map read back, without file reading) and with `Mapper.insert_pointcloud`
+ `Mapper.map()` from float64 and float32 arrays, on the CPU backend, best
of a few runs each, interleaved so that load on the machine hits both alike.

    python python/bench/points_1m.py [--runs 3] [--resolution 0.1]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import occmap

ROOT = Path(__file__).resolve().parents[2]


def write_pcd_binary(path, points):
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(points)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(points)}\nDATA binary\n"
    )
    Path(path).write_bytes(head.encode() + np.ascontiguousarray(points, dtype="<f8").tobytes())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--resolution", type=float, default=0.1)
    ap.add_argument("--points", type=int, default=1_000_000)
    target = ROOT / os.environ.get("CARGO_TARGET_DIR", "target")
    ap.add_argument("--bin", default=str(target / "release" / "occmap"))
    a = ap.parse_args()

    rng = np.random.default_rng(1)
    d = rng.normal(size=(a.points, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    points = d * rng.uniform(2.0, 5.0, (a.points, 1))  # a shell 2-5 m around the sensor
    config = occmap.MapConfig(resolution=a.resolution, dims="3d")

    cli, py64, py32 = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        pcd, out = Path(tmp) / "cloud.pcd", Path(tmp) / "cli.occ"
        write_pcd_binary(pcd, points)
        for _ in range(a.runs):
            p = subprocess.run(
                [a.bin, "map", str(pcd), "--resolution", str(a.resolution), "--backend", "cpu",
                 "--json", "-o", str(out)],
                capture_output=True, text=True, check=True,
            )
            cli.append(json.loads(p.stdout)["rays_per_second"])
            for arr, rates in ((points, py64), (points.astype(np.float32), py32)):
                mapper = occmap.Mapper(config, backend="cpu")
                t = time.perf_counter()
                mapper.insert_pointcloud(arr, (0.0, 0.0, 0.0))
                m = mapper.map()
                rates.append(a.points / (time.perf_counter() - t))
        same = occmap.compare(occmap.load(out), _map64(points, config))["exact"]

    best = max(cli)
    print(f"{a.points:,} points, resolution {a.resolution} m, CPU backend, best of {a.runs}:")
    print(f"  occmap map (CLI)         {best / 1e6:.3f} M rays/s")
    for name, r in (("NumPy float64", py64), ("NumPy float32", py32)):
        print(f"  Mapper from {name}  {max(r) / 1e6:.3f} M rays/s  ({100 * max(r) / best:.0f} % of the CLI)")
    print(f"  Python map equals the CLI's (compare --exact): {same}")
    return 0 if same else 1


def _map64(points, config):
    mapper = occmap.Mapper(config, backend="cpu")
    mapper.insert_pointcloud(points, (0.0, 0.0, 0.0))
    return mapper.map()


if __name__ == "__main__":
    sys.exit(main())
