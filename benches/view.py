#!/usr/bin/env python3
"""`occmap view` in headless chromium (software GL), for pictures and numbers.

  benches/view.py shot MAP OUT.png [--clip-top Z] [--yaw DEG --pitch DEG --dist M]
      a screenshot of the page (docs/images/ are made with it);
  benches/view.py bench MAP [MAP ...] [--octovis | --octovis-only]
                 [--octovis-timeout S] [--octovis-max-rss GIB]
      per map: time to first frame (--free: with free space shown), the
      time of one more frame, boxes drawn, bytes the page received,
      the tab's JS heap and the browser's memory; with --octovis, whether
      octovis opens the map's .ot (`occmap export MAP x.ot`), in how long and
      with how much memory (--octovis-only: octovis alone).

Needs Debian's chromium and Playwright (make test-python's venv has both):
  target/pyenv/bin/python benches/view.py bench map.occ
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXE = Path(os.environ.get("OCCMAP_BIN", ROOT / "target" / "release" / "occmap"))
ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run", "--enable-precise-memory-info"]


def serve(map_path, extra=()):
    p = subprocess.Popen([str(EXE), "view", str(map_path), "--port", "0", *extra],
                         stdout=subprocess.PIPE, text=True)
    t = time.monotonic()
    line = p.stdout.readline()
    m = re.search(r"http://\S+/", line)
    if not m:
        p.kill()
        sys.exit(f"occmap view printed no URL: {line!r}")
    return p, m.group(0), time.monotonic() - t


def tree_rss_kib(pid):
    """Resident memory of a process and its descendants (KiB), from /proc."""
    total, todo = 0, [pid]
    children = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    while todo:
        q = todo.pop()
        try:
            for line in Path(f"/proc/{q}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            pass
        todo.extend(children.get(q, []))
    return total


def open_page(pw, url, size, free=False):
    b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS, headless=True)
    page = b.new_page(viewport={"width": size[0], "height": size[1]}, bypass_csp=True)
    errors = []
    page.on("console", lambda m: m.type == "error" and errors.append(m.text))
    page.on("pageerror", lambda e: errors.append(str(e)))
    t = time.monotonic()
    page.goto(url + ("?free=1" if free else ""))
    page.wait_for_function("window.__occmap && window.__occmap.stats.firstFrameMs !== null",
                           timeout=600_000)
    if free:
        page.wait_for_function("__occmap.stats.freeBoxes > 0", timeout=600_000)
    first = time.monotonic() - t
    return b, page, first, errors


def shot(a):
    from playwright.sync_api import sync_playwright
    server, url, _ = serve(a.map)
    try:
        with sync_playwright() as pw:
            b, page, _, errors = open_page(pw, url, (1280, 800))
            cam = {k: v for k, v in (("yaw", a.yaw), ("pitch", a.pitch), ("dist", a.dist)) if v is not None}
            for k in ("yaw", "pitch"):
                if k in cam:
                    cam[k] = cam[k] * 3.141592653589793 / 180
            if cam:
                page.evaluate("(c) => __occmap.setCamera(c)", cam)
            if a.clip_top is not None:
                page.evaluate("(z) => __occmap.set({clip: [null, z]})", a.clip_top)
            time.sleep(1.0)  # the detail level, where there is one
            page.evaluate("__occmap.frame()")
            page.screenshot(path=a.out)
            print(f"wrote {a.out}; {page.evaluate('__occmap.stats')}")
            if errors:
                sys.exit(f"console errors: {errors}")
            b.close()
    finally:
        server.terminate()
        server.wait()


def descendants(pid):
    kids = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                kids.setdefault(ppid, []).append(int(d.name))
            except (OSError, IndexError, ValueError):
                pass
    out, todo = [], [pid]
    while todo:
        q = todo.pop()
        out.append(q)
        todo.extend(kids.get(q, []))
    return out


def rss_of_named(pid, name):
    """RSS (KiB) of the descendants of pid whose command starts with `name`."""
    total = 0
    for q in descendants(pid):
        try:
            if not Path(f"/proc/{q}/comm").read_text().strip().startswith(name):
                continue
            for line in Path(f"/proc/{q}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
        except OSError:
            pass
    return total


def octovis(map_path, tmp, timeout_s=600, max_rss_gib=None):
    """Opens the map's .ot in octovis on a virtual X server (xvfb-run);
    seconds until its window is shown and its memory stops growing (the
    tree read and drawn) and its peak RSS, or why it did not open: it exited, it was still growing
    at `timeout_s`, or it passed `max_rss_gib` (stopped there, so that it
    cannot take a shared machine's memory)."""
    if not all(shutil.which(x) for x in ("/usr/bin/octovis", "xvfb-run", "xwininfo")):
        return {"octovis": "not installed (Debian packages octovis, xvfb, x11-utils)"}
    ot = Path(tmp) / "map.ot"
    t = time.monotonic()
    subprocess.run([str(EXE), "export", str(map_path), str(ot)], check=True, capture_output=True)
    export_s = time.monotonic() - t
    t = time.monotonic()
    display = Path(tmp) / "display"
    p = subprocess.Popen(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "sh", "-c",
                          'echo "$DISPLAY $XAUTHORITY" > "$0"; exec /usr/bin/octovis "$1"', str(display), str(ot)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    peak, last_growth, why, shown = 0, time.monotonic(), None, None
    while p.poll() is None:
        rss = rss_of_named(p.pid, "octovis")
        if rss > peak:
            peak, last_growth = rss, time.monotonic()
        if shown is None and display.exists() and octovis_window_shown(*display.read_text().split()):
            shown = time.monotonic() - t
        # Open: its window is on the screen and its memory stopped growing.
        if shown is not None and time.monotonic() - last_growth > 3.0:
            break
        if max_rss_gib is not None and peak > max_rss_gib * 2**20:
            why = f"stopped at {max_rss_gib} GiB of RSS, still reading ({time.monotonic() - t:.0f} s in)"
            break
        if time.monotonic() - t > timeout_s:
            why = f"not open after {timeout_s} s (its memory still growing)"
            break
        time.sleep(0.1)
    took = last_growth - t
    if why is None:
        why = "opened" if p.poll() is None else f"exited {p.returncode}: {p.stderr.read()[-300:]}"
    if p.poll() is None:
        os.killpg(p.pid, 15)
    p.wait()
    return {"octovis": why, "octovis_s": round(took, 2), "octovis_window_s": shown and round(shown, 2),
            "octovis_rss_mib": round(peak / 1024, 1),
            "ot_bytes": ot.stat().st_size, "ot_export_s": round(export_s, 2)}


def octovis_window_shown(display, xauthority=""):
    """True when the X server `display` shows (maps) a window of octovis."""
    env = {**os.environ, "XAUTHORITY": xauthority}
    tree = subprocess.run(["xwininfo", "-display", display, "-root", "-tree"], capture_output=True, text=True, env=env)
    for line in tree.stdout.splitlines():
        # `0x200006 "room.ot": ("octovis" "octovis")  1000x700+0+0`: its main window.
        m = re.match(r'\s*(0x[0-9a-f]+) "[^"]*": \("octovis" "octovis"\)', line)
        if m:
            one = subprocess.run(["xwininfo", "-display", display, "-id", m.group(1)],
                                 capture_output=True, text=True, env=env).stdout
            if "IsViewable" in one:
                return True
    return False


def bench(a):
    rows = []
    for m in a.maps:
        info = json.loads(subprocess.run([str(EXE), "info", m, "--json"], capture_output=True,
                                         text=True, check=True).stdout)
        row = {"map": str(m), "occupied": info["occupied_cells"]}
        if not a.octovis_only:
            row.update(in_browser(m, a.free))
        if a.octovis or a.octovis_only:
            with tempfile.TemporaryDirectory() as tmp:
                row.update(octovis(m, tmp, a.octovis_timeout, a.octovis_max_rss))
        rows.append(row)
        print(json.dumps(row), flush=True)


def in_browser(m, free=False):
    from playwright.sync_api import sync_playwright
    server, url, startup = serve(m)
    try:
        with sync_playwright() as pw:
            b, page, first, errors = open_page(pw, url, (1280, 800), free)
            time.sleep(1.5)  # let the detail level arrive
            page.evaluate("__occmap.frame()")
            page.evaluate("__occmap.finish()")
            # One more frame, drawn to its last pixel.
            t = time.monotonic()
            page.evaluate("__occmap.frame()")
            page.evaluate("__occmap.finish()")
            frame_s = time.monotonic() - t
            stats = page.evaluate("__occmap.stats")
            heap = page.evaluate("performance.memory ? performance.memory.usedJSHeapSize : null")
            # Every chromium process (browser, GPU, renderer) under this one.
            browser_rss = rss_of_named(os.getpid(), "chromium")
            b.close()
    finally:
        server_rss = tree_rss_kib(server.pid)
        server.terminate()
        server.wait()
    return {
        "server_start_s": round(startup, 2),
        "first_frame_s": round(first, 2),
        "frame_s": round(frame_s, 3),
        "boxes": stats["boxes"],
        "free_boxes": stats.get("freeBoxes"),
        "free_level": stats.get("freeLevel"),
        "base_level": stats.get("baseLevel"),
        "detail_level": stats.get("detailLevel"),
        "bytes": stats["bytes"],
        "js_heap_mib": round(heap / 2**20, 1) if heap else None,
        "server_rss_mib": round(server_rss / 1024, 1),
        "browser_rss_mib": round(browser_rss / 1024, 1) if browser_rss else None,
        "errors": errors,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("shot")
    s.add_argument("map")
    s.add_argument("out")
    s.add_argument("--clip-top", type=float)
    s.add_argument("--yaw", type=float)
    s.add_argument("--pitch", type=float)
    s.add_argument("--dist", type=float)
    s.set_defaults(f=shot)
    b = sub.add_parser("bench")
    b.add_argument("maps", nargs="+")
    b.add_argument("--free", action="store_true", help="open with free space shown (?free=1); "
                   "first frame is then the first frame with it")
    b.add_argument("--octovis", action="store_true")
    b.add_argument("--octovis-timeout", type=float, default=600, metavar="S")
    b.add_argument("--octovis-max-rss", type=float, metavar="GIB",
                   help="stop octovis past this much RSS (a shared machine)")
    b.add_argument("--octovis-only", action="store_true", help="skip the browser, run octovis alone")
    b.set_defaults(f=bench)
    a = ap.parse_args()
    a.f(a)


if __name__ == "__main__":
    main()
