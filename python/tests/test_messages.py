"""Errors speak Python: no Rust type names (DVec3, DQuat, DepthOptions),
no command-line flags (--slice, --log-odds), and a backend="auto" probe on
a machine without a display prints nothing."""

import os
import re
import subprocess
import sys

import numpy as np
import pytest

import occmap

M3 = occmap.MapConfig(resolution=0.1, dims="3d")
RUST = re.compile(r"DVec3|DQuat|Pose2|DepthOptions|Some\(|\{ ")
FLAGS = re.compile(r"--[a-z]")


def message(f):
    with pytest.raises(ValueError) as e:
        f()
    text = str(e.value)
    assert not RUST.search(text), text
    assert not FLAGS.search(text), text
    return text


def test_bad_inputs_name_the_keyword_not_the_library_type():
    m = occmap.Mapper(M3, backend="cpu")
    pts = np.ones((3, 3))
    assert message(lambda: m.insert_pointcloud(pts, (np.nan, 0.0, 0.0))).startswith("origin must be finite")
    depth, K = np.full((4, 4), 1000, np.uint16), np.array([[5.0, 0, 2], [0, 5.0, 2], [0, 0, 1]])
    assert "depth_trunc" in message(lambda: m.insert_depth(depth, K, np.eye(4), depth_trunc=-1.0))
    assert "depth_trunc" in message(lambda: m.insert_depth(depth, K, np.eye(4), depth_trunc=np.nan))
    assert "depth_scale" in message(lambda: m.insert_depth(depth, K, np.eye(4), depth_scale=0.0))
    flat = occmap.Mapper(occmap.MapConfig(resolution=0.1), backend="cpu")
    message(lambda: flat.insert_laser_scan(np.ones(5), 0.0, 0.1, (np.nan, 0.0, 0.0)))
    message(lambda: m.insert_pointcloud(pts, pose=((np.nan, 0, 0), (0, 0, 0, 1))))


def test_save_speaks_of_its_keywords(tmp_path):
    m = occmap.Mapper(M3, backend="cpu")
    m.insert_pointcloud(np.array([[1.0, 1.0, 1.05]]), (0.0, 0.0, 1.05))
    grid = m.map()
    assert "give slice" in message(lambda: grid.save(tmp_path / "a.pgm"))
    assert "slice applies" in message(lambda: grid.save(tmp_path / "a.bt", slice=1.0))
    assert "log_odds applies" in message(lambda: grid.save(tmp_path / "a.bt", log_odds=True))
    assert "no known cells" in message(lambda: grid.save(tmp_path / "a.pgm", slice=30.0))
    assert not any((tmp_path / n).exists() for n in ["a.pgm", "a.yaml", "a.bt"])
    # What is right still writes.
    assert [p.name for p in grid.save(tmp_path / "b.pgm", slice=1.05)] == ["b.pgm", "b.yaml"]
    grid.save(tmp_path / "b.npy", slice=1.05, log_odds=True)


def test_auto_backend_probe_is_quiet_without_a_display():
    env = {k: v for k, v in os.environ.items() if k not in ("NODEVICE_SELECT", "XDG_RUNTIME_DIR", "WAYLAND_DISPLAY", "DISPLAY")}
    code = (
        "import occmap\n"
        "for _ in range(2):\n"
        "    m = occmap.Mapper(occmap.MapConfig(dims='3d'), backend='auto')\n"
        "    m.insert_pointcloud([[1.0, 1.0, 1.0]], (0.0, 0.0, 0.0))\n"
        "print(m.stats['rays'])\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "1"
    assert "XDG_RUNTIME_DIR" not in p.stderr, p.stderr
