"""examples/python/intel_lab.py runs and writes its picture."""

import subprocess
import sys

from conftest import ROOT


def test_intel_lab_example(tmp_path):
    out = tmp_path / "lab.png"
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "intel_lab.py"), "-o", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert p.returncode == 0, p.stderr
    assert "910 scans" in p.stdout and "wall" in p.stdout
    assert "corridor  (-7.625, -16.975): free" in p.stdout
    assert "hits cell [-153, -324, 0] at 0.80 m" in p.stdout
    assert out.read_bytes()[:4] == b"\x89PNG"
