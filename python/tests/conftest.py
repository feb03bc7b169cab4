"""Shared fixtures: the repository's test data and the CLI built beside the
package (`cargo build --release`, in $CARGO_TARGET_DIR when that is set;
`make test-python` builds it first)."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
INTEL = DATA / "2d" / "intel.gfs.log"
RGBD = DATA / "3d" / "rgbd_studyroom"


def target_dir():
    """Cargo's target directory: $CARGO_TARGET_DIR when set (relative to the
    clone, as cargo run from it reads it), else target/ in the clone."""
    t = os.environ.get("CARGO_TARGET_DIR")
    return ROOT / t if t else ROOT / "target"


@pytest.fixture(scope="session")
def cli():
    """Runs the occmap binary; returns the completed process (text)."""
    exe = Path(os.environ.get("OCCMAP_BIN", target_dir() / "release" / "occmap"))
    if not exe.is_file():
        pytest.fail(f"{exe} is missing: run `cargo build --release` first (make test-python does)")

    def run(*args, check=True):
        p = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and p.returncode != 0:
            raise AssertionError(f"occmap {' '.join(map(str, args))} failed:\n{p.stderr}")
        return p

    return run


@pytest.fixture(scope="session")
def exact(cli):
    """Asserts `occmap compare --exact` finds two map files equal (both directions)."""

    def check(a, b):
        p = cli("compare", a, b, "--exact", "--json", check=False)
        d = json.loads(p.stdout)
        assert p.returncode == 0 and d["exact"], d
        assert d["agree"] > 0, d
        return d

    return check


def read_flaser(path):
    """(ranges, (x, y, theta)) of each FLASER line of a CARMEN log."""
    for line in open(path):
        f = line.split()
        if f and f[0] == "FLASER":
            n = int(f[1])
            yield np.array(f[2 : 2 + n], dtype=np.float64), tuple(map(float, f[2 + n : 5 + n]))


# FLASER lines of 180 beams: -90 degrees to +89, one degree apart; 81.83 m
# (the SICK's saturation reading, which intel.gfs.log uses) is a no-return.
FLASER_ANGLE_MIN = -math.pi / 2
FLASER_INCREMENT = math.pi / 180
NO_RETURN = 81.83


def write_pcd(path, points, viewpoint=(0.0, 0.0, 0.0)):
    """An ASCII PCD file (x y z float), its VIEWPOINT a translation."""
    pts = np.asarray(points, dtype=np.float64)
    vx, vy, vz = viewpoint
    head = (
        "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
        f"WIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT {vx!r} {vy!r} {vz!r} 1 0 0 0\n"
        f"POINTS {len(pts)}\nDATA ascii\n"
    )
    body = "\n".join(" ".join(repr(float(v)) for v in p) for p in pts)
    Path(path).write_text(head + body + "\n")


def write_png16(path, depth):
    """A 16-bit greyscale PNG of a (H, W) uint16 array (no dependencies)."""
    import struct
    import zlib

    depth = np.asarray(depth, dtype=">u2")
    h, w = depth.shape
    raw = b"".join(b"\x00" + depth[r].tobytes() for r in range(h))

    def chunk(kind, data):
        c = kind + data
        return struct.pack(">I", len(data)) + c + struct.pack(">I", zlib.crc32(c) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)
