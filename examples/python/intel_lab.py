"""The Intel Research Lab from Python: intel.gfs.log read into NumPy arrays
with a few lines of Python, mapped with occmap, queried, and pictured.

    pip install ./python            # from the repository root
    python examples/python/intel_lab.py [tests/data/2d/intel.gfs.log] [-o intel-lab.png]

Writes the picture with matplotlib when it is installed, else with occmap's
own PNG renderer.
"""

import argparse
import math
from pathlib import Path

import numpy as np

import occmap

ROOT = Path(__file__).resolve().parents[2]


def read_flaser(path):
    """Each FLASER line as (ranges, (x, y, theta)): `FLASER n r1 .. rn x y theta ...`."""
    scans = []
    for line in open(path):
        f = line.split()
        if f and f[0] == "FLASER":
            n = int(f[1])
            scans.append((np.array(f[2 : 2 + n], dtype=np.float64), tuple(map(float, f[2 + n : 5 + n]))))
    return scans


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", nargs="?", default=ROOT / "tests" / "data" / "2d" / "intel.gfs.log")
    ap.add_argument("-o", "--output", default="intel-lab.png")
    a = ap.parse_args()

    scans = read_flaser(a.log)
    # 180 beams from -90 degrees, one degree apart; 81.83 m readings saw nothing.
    mapper = occmap.Mapper(occmap.MapConfig(resolution=0.05, ignore_no_return=True))
    for ranges, pose in scans:
        mapper.insert_laser_scan(ranges, -math.pi / 2, math.pi / 180, pose, range_max=81.83)
    m = mapper.map()
    print(f"{len(scans)} scans -> {m}")

    wall, corridor = (-7.625, -16.175, 0.0), (-7.625, -16.975, 0.0)
    for name, p in (("wall", wall), ("corridor", corridor), ("outside", (60.0, 60.0, 0.0))):
        q = m.query(p)
        print(f"  {name:9} {p[:2]}: {q['state']}, p = {q['probability']}")
    hit = m.cast_ray(corridor, (0.0, 1.0, 0.0))
    print(f"  a ray north from the corridor hits cell {hit['cell']} at {hit['distance']:.2f} m")
    lo, hi = m.bounds()
    print(f"  bounds {lo[:2]} .. {hi[:2]} m, {len(m.cells('occupied')[0]):,} occupied cells")

    grid, origin, res = m.to_numpy()
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        size = m.render_png(a.output, style="probability")
        print(f"wrote {a.output} ({size[0]} x {size[1]} pixels, occmap's renderer; matplotlib is not installed)")
        return
    h, w = grid.shape
    extent = (origin[0], origin[0] + w * res, origin[1], origin[1] + h * res)
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.imshow(np.nan_to_num(1.0 - grid, nan=0.5), cmap="gray", origin="lower", extent=extent, vmin=0, vmax=1)
    ax.plot(*corridor[:2], "o", color="tab:blue", label="corridor (free)")
    ax.plot(*hit["center"][:2], "x", color="tab:red", label=f"ray hit at {hit['distance']:.2f} m")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Intel Research Lab, intel.gfs.log, 5 cm")
    ax.legend(loc="upper right")
    fig.savefig(a.output, dpi=120, bbox_inches="tight")
    print(f"wrote {a.output} (matplotlib)")


if __name__ == "__main__":
    main()
