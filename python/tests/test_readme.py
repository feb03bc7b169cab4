"""The README's Python examples run as written (from a folder where
tests/data is where the README says)."""

import re
import subprocess
import sys

from conftest import ROOT


def python_blocks():
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```python\n(.*?)```", section, re.S)


def test_readme_python_examples_run(tmp_path):
    blocks = python_blocks()
    assert len(blocks) == 2
    (tmp_path / "tests").symlink_to(ROOT / "tests")
    for i, code in enumerate(blocks):
        script = tmp_path / f"readme_{i}.py"
        script.write_text(code)
        p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, f"README block {i}:\n{p.stderr}"
    assert "of the rays hit" in p.stdout
