"""``occmap.view(map)``: the map in the browser, through ``occmap view``.

The page is the command's: this starts it on a free port of 127.0.0.1 (the
map saved to a temporary .occ first when it is a :class:`Map`) and returns a
:class:`Viewer`. In Jupyter the viewer shows inline, in an IFrame; elsewhere
``open=True`` opens the default browser. The server runs until
``Viewer.close()`` or the end of the Python process.
"""

import atexit
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["Viewer", "view"]


def _cli():
    exe = os.environ.get("OCCMAP_BIN") or shutil.which("occmap")
    if not exe or not Path(exe).is_file():
        raise FileNotFoundError(
            "occmap.view needs the occmap command: put it on PATH "
            "(cargo install --path .) or set OCCMAP_BIN to its path"
        )
    return exe


class Viewer:
    """A running ``occmap view``: its ``url``, and ``close()``."""

    def __init__(self, process, url, tmpdir=None):
        self.process, self.url, self._tmpdir = process, url, tmpdir
        atexit.register(self.close)

    def close(self):
        if self.process.poll() is None:
            self.process.terminate()
            self.process.wait(timeout=10)
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def _repr_html_(self):
        return f'<iframe src="{self.url}" width="100%" height="600" style="border:0"></iframe>'

    def __repr__(self):
        return f"Viewer({self.url!r})"


def view(map, port=0, open=False, budget=None):
    """Serves ``map`` (a :class:`occmap.Map` or a map file's path) to the
    browser and returns the :class:`Viewer`."""
    tmpdir = None
    if isinstance(map, (str, os.PathLike)):
        path = Path(map)
    else:
        tmpdir = tempfile.TemporaryDirectory(prefix="occmap-view-")
        path = Path(tmpdir.name) / "map.occ"
        map.save(path)
    args = [_cli(), "view", str(path), "--port", str(port)]
    if open:
        args.append("--open")
    if budget is not None:
        args += ["--budget", str(budget)]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    m = re.search(r"http://\S+/", line)
    if not m:
        err = p.stderr.read() if p.wait(timeout=10) is not None else ""
        if tmpdir is not None:
            tmpdir.cleanup()
        raise RuntimeError(f"occmap view did not start: {err.strip() or line.strip()}")
    return Viewer(p, m.group(0), tmpdir)
