#!/usr/bin/env python3
"""A synthetic 3D .occ of about N occupied voxels, for benches/view.py.

  benches/synthetic_map.py OUT.occ [--voxels 50000000] [--resolution 0.05]

The map is a block of full 8 x 8 x 8 bricks (64 x 64 bricks across, as
many layers as N needs) whose cells all hold the value of an occupied cell
that `occmap map` made at the same resolution, so the header (the config)
and the cell value are the command's own. See src/io/occ.rs for the layout.
"""

import argparse
import os
import struct
import subprocess
import tempfile
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXE = Path(os.environ.get("OCCMAP_BIN", ROOT / "target" / "release" / "occmap"))
UNKNOWN = -(2**31)


def template(resolution):
    """Header bytes and an occupied cell's value of a one-point map."""
    with tempfile.TemporaryDirectory() as d:
        ply = Path(d) / "p.ply"
        ply.write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                       "property float y\nproperty float z\nend_header\n1 0 0\n")
        occ = Path(d) / "p.occ"
        subprocess.run([str(EXE), "map", str(ply), "--resolution", str(resolution), "-o", str(occ)],
                       check=True, capture_output=True)
        b = occ.read_bytes()
    assert b[:8] == b"OCCMAP\0\0"
    h = struct.unpack_from("<I", b, 12)[0]
    header = b[16:16 + h]
    cells = np.frombuffer(b, dtype="<i4", offset=16 + h + 8, count=(len(b) - 16 - h - 8 - 4) // 4)
    per = 512 + 3
    values = cells.reshape(-1, per)[:, 3:]
    occupied = values[values != UNKNOWN].max()
    return header, int(occupied)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--voxels", type=int, default=50_000_000)
    ap.add_argument("--resolution", type=float, default=0.05)
    a = ap.parse_args()
    header, value = template(a.resolution)
    side = 64
    layers = -(-a.voxels // (side * side * 512))
    n = side * side * layers
    crc = 0
    cells = np.full(512, value, dtype="<i4").tobytes()
    with open(a.out, "wb") as f:
        def put(b):
            nonlocal crc
            crc = zlib.crc32(b, crc)
            f.write(b)
        put(b"OCCMAP\0\0" + struct.pack("<II", 1, len(header)) + header + struct.pack("<Q", n))
        for z in range(layers):
            for y in range(side):
                row = b"".join(struct.pack("<iii", x, y, z) + cells for x in range(side))
                put(row)
        f.write(struct.pack("<I", crc))
    print(f"wrote {a.out}: {n} bricks, {n * 512:,} occupied voxels of {a.resolution} m")


if __name__ == "__main__":
    main()
