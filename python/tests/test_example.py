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


def test_the_cli_is_found_in_cargo_target_dir(monkeypatch, tmp_path):
    from conftest import target_dir

    monkeypatch.setenv("CARGO_TARGET_DIR", str(tmp_path))
    assert target_dir() == tmp_path
    monkeypatch.setenv("CARGO_TARGET_DIR", "build/elsewhere")
    assert target_dir() == ROOT / "build" / "elsewhere"
    monkeypatch.delenv("CARGO_TARGET_DIR")
    assert target_dir() == ROOT / "target"
