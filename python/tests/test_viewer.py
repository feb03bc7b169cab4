"""`occmap view` in a real browser: Debian's chromium, headless, with software
GL (SwiftShader), driven by Playwright. The page is served by the CLI
binary; what it shows is checked against the CLI's own answers (`occmap
query --point`, `occmap render`)."""

import io
import json
import re
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest
from PIL import Image

from conftest import ROOT

CHROMIUM = Path("/usr/bin/chromium")
ARGS = [
    "--headless",
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
RES = 0.5
# Cell centres of the boxes (resolution 0.5 m): three heights, so three colours.
BOXES = [(2.25, 0.25, 0.25), (0.25, 2.25, 1.25), (-1.75, -1.25, 2.25)]


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.is_file():
        pytest.fail(f"{CHROMIUM} is missing: scripts/install-test-deps.sh installs Debian's chromium")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, headless=True)
        yield b
        b.close()


@pytest.fixture(scope="module")
def boxes_map(cli, tmp_path_factory):
    """A 3D map whose occupied cells are exactly BOXES: a PLY cloud of their
    centres seen from the origin (the rays' other cells are free)."""
    d = tmp_path_factory.mktemp("view3d")
    ply = d / "boxes.ply"
    pts = "\n".join(" ".join(map(str, b)) for b in BOXES)
    ply.write_text(
        f"ply\nformat ascii 1.0\nelement vertex {len(BOXES)}\n"
        f"property float x\nproperty float y\nproperty float z\nend_header\n{pts}\n"
    )
    out = d / "boxes.occ"
    cli("map", ply, "--resolution", RES, "-o", out)
    return out


@pytest.fixture(scope="module")
def plane_map(cli, tmp_path_factory):
    """A small 2D map: the embedded floor scene's default job at 0.2 m."""
    d = tmp_path_factory.mktemp("view2d")
    log = d / "small.log"
    cli("simulate", ROOT / "scenes" / "small.toml", "-o", log)
    out = d / "small.occ"
    cli("map", log, "--resolution", "0.2", "-o", out)
    return out


@pytest.fixture(scope="module")
def floor_map(cli, tmp_path_factory):
    """3,000 occupied cells of 0.1 m: a floor 2 m below the sensor."""
    d = tmp_path_factory.mktemp("viewlod")
    pts = [(-3 + 0.1 * i + 0.05, -2.5 + 0.1 * j + 0.05, -1.95) for i in range(60) for j in range(50)]
    ply = d / "floor.ply"
    ply.write_text(
        f"ply\nformat ascii 1.0\nelement vertex {len(pts)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
        + "".join(f"{x:.3f} {y:.3f} {z:.3f}\n" for x, y, z in pts)
    )
    out = d / "floor.occ"
    cli("map", ply, "--resolution", "0.1", "-o", out)
    return out


@contextmanager
def serving(cli_path, map_path, *extra):
    p = subprocess.Popen(
        [str(cli_path), "view", str(map_path), "--port", "0", *map(str, extra)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = p.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:\d+/", line)
        assert m, f"no URL in {line!r}; stderr: {p.stderr.read() if p.poll() is not None else ''}"
        yield m.group(0)
    finally:
        p.terminate()
        p.wait(timeout=10)


@pytest.fixture(scope="module")
def exe():
    import os

    from conftest import target_dir

    return Path(os.environ.get("OCCMAP_BIN", target_dir() / "release" / "occmap"))


@contextmanager
def opened(browser, url, size=(960, 720), query=""):
    # bypass_csp: Playwright's evaluate() runs strings, which the page's
    # Content-Security-Policy (scripts from the server only) forbids.
    page = browser.new_page(
        viewport={"width": size[0], "height": size[1]}, device_scale_factor=1, bypass_csp=True
    )
    errors, outside = [], []
    page.on("console", lambda m: m.type in ("error", "warning") and errors.append(m.text))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: r.url.startswith(url) or r.url.startswith("data:") or outside.append(r.url))
    page.goto(url + query)
    page.wait_for_function("window.__occmap && window.__occmap.stats.firstFrameMs !== null", timeout=30000)
    try:
        yield page, errors
    finally:
        page.close()
    assert outside == [], f"the page fetched from elsewhere: {outside}"


def shot(page):
    return Image.open(io.BytesIO(page.screenshot())).convert("RGB")


def close(a, b, tol=8):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def top_view(page):
    """Looks straight down at the boxes, without the grid, and waits for the frame."""
    page.evaluate("__occmap.set({grid: false})")
    page.evaluate(
        "__occmap.setCamera({target: [0.25, 0.5, 1.0], dist: 14, yaw: -Math.PI / 2, pitch: 1.5705})"
    )
    page.evaluate("__occmap.frame()")


def inside(rects, x, y, margin=4):
    return any(l - margin <= x <= r + margin and t - margin <= y <= b + margin for l, t, r, b in rects)


def test_the_page_loads_with_no_console_errors_and_fetches_only_from_the_server(browser, exe, boxes_map):
    with serving(exe, boxes_map) as url, opened(browser, url) as (page, errors):
        page.evaluate("__occmap.frame()")
        assert page.evaluate("__occmap.stats.boxes") == len(BOXES)
        page.keyboard.press("h")
        assert page.is_visible("#help")
        page.keyboard.press("Escape")
        assert not page.is_visible("#help")
    assert errors == []


def test_each_box_shows_its_height_colour_at_its_pixels_and_the_background_elsewhere(browser, exe, boxes_map):
    with serving(exe, boxes_map) as url, opened(browser, url) as (page, errors):
        top_view(page)
        img = shot(page)
        bg = tuple(page.evaluate("__occmap.background"))
        rects = page.evaluate("__occmap.overlayRects()")
        centres = []
        colours = set()
        for b in BOXES:
            # The top face's centre: what a camera looking down sees of the box.
            x, y, _ = page.evaluate("(p) => __occmap.project(p)", [b[0], b[1], b[2] + RES / 2])
            want = tuple(page.evaluate("(z) => __occmap.colorOfHeight(z)", b[2]))
            got = img.getpixel((round(x), round(y)))
            assert close(got, want), f"box at {b}: pixel ({x:.0f}, {y:.0f}) is {got}, its colour is {want}"
            assert not close(got, bg, 20), f"box at {b} looks like the background"
            centres.append((x, y))
            colours.add(want)
        assert len(colours) == len(BOXES), "the three heights should have three colours"
        # A box of 0.5 m seen from 14 m spans some tens of pixels; far from
        # every box (and from the panels) the background shows.
        w, h = img.size
        checked = 0
        for x in range(10, w, 37):
            for y in range(10, h, 37):
                if inside(rects, x, y) or any((x - cx) ** 2 + (y - cy) ** 2 < 60**2 for cx, cy in centres):
                    continue
                assert img.getpixel((x, y)) == bg, f"({x}, {y}) is {img.getpixel((x, y))}, not the background"
                checked += 1
        assert checked > 200
    assert errors == []


def test_moving_the_clip_below_the_top_box_hides_it(browser, exe, boxes_map):
    with serving(exe, boxes_map) as url, opened(browser, url) as (page, errors):
        top_view(page)
        top = BOXES[2]
        x, y, _ = page.evaluate("(p) => __occmap.project(p)", [top[0], top[1], top[2] + RES / 2])
        bg = tuple(page.evaluate("__occmap.background"))
        assert not close(shot(page).getpixel((round(x), round(y))), bg, 20)
        # The clip's top slider, moved as a user would, to below the top box.
        page.eval_on_selector(
            "#clip-hi", "(el) => { el.value = 1.6; el.dispatchEvent(new Event('input')); }"
        )
        page.evaluate("__occmap.frame()")
        img = shot(page)
        assert img.getpixel((round(x), round(y))) == bg
        for b in BOXES[:2]:
            bx, by, _ = page.evaluate("(p) => __occmap.project(p)", [b[0], b[1], b[2] + RES / 2])
            assert not close(img.getpixel((round(bx), round(by))), bg, 20), f"box at {b} went too"
        # Clicking where the hidden box was asks nothing of it.
        page.mouse.click(x, y)
        assert page.evaluate("__occmap.lastReadout") is None
    assert errors == []


def test_free_space_shows_translucent_and_goes_with_its_toggle(browser, exe, cli, boxes_map):
    free = json.loads(cli("info", boxes_map, "--json").stdout)["free_cells"]
    assert free > 0
    # A free cell on the ray to the first box, away from the others.
    p = [0.4 * c for c in BOXES[0]]
    q = json.loads(cli("query", boxes_map, "--point", ",".join(map(str, p)), "--json").stdout)
    assert q["state"] == "free", q
    with serving(exe, boxes_map) as url, opened(browser, url, query="?free=1") as (page, errors):
        page.wait_for_function("__occmap.stats.freeBoxes > 0")
        assert page.evaluate("__occmap.stats.freeBoxes") == free
        assert page.evaluate("__occmap.stats.freeLevel") == 0
        assert page.is_checked("#free")
        top_view(page)
        bg = page.evaluate("__occmap.background")
        fc, a = page.evaluate("__occmap.free"), page.evaluate("__occmap.freeAlpha")
        x, y, _ = page.evaluate("(p) => __occmap.project(p)", q["center"])
        got = shot(page).getpixel((round(x), round(y)))
        # Under n translucent points the background has moved n times
        # towards the free colour.
        blends = [tuple(f + (b - f) * (1 - a) ** n for f, b in zip(fc, bg)) for n in range(1, 8)]
        assert any(close(got, w, 3) for w in blends), (got, blends)
        img = shot(page)
        for b in BOXES:
            bx, by, _ = page.evaluate("(p) => __occmap.project(p)", [b[0], b[1], b[2] + RES / 2])
            want = tuple(page.evaluate("(z) => __occmap.colorOfHeight(z)", b[2]))
            assert close(img.getpixel((round(bx), round(by))), want), f"box at {b} under free space"
        # The key turns it off: the background again.
        page.keyboard.press("f")
        page.evaluate("__occmap.frame()")
        assert page.evaluate("__occmap.stats.freeBoxes") == 0 and not page.is_checked("#free")
        assert shot(page).getpixel((round(x), round(y))) == tuple(bg)
        # And the checkbox turns it on again.
        page.check("#free")
        page.evaluate("__occmap.frame()")
        assert page.evaluate("__occmap.stats.freeBoxes") == free
        assert shot(page).getpixel((round(x), round(y))) != tuple(bg)
    assert errors == []


def test_a_click_on_a_box_reads_what_occmap_query_says_of_it(browser, exe, cli, boxes_map):
    with serving(exe, boxes_map) as url, opened(browser, url) as (page, errors):
        # From the default oblique view, not only from above.
        for b in BOXES:
            x, y, _ = page.evaluate("(p) => __occmap.project(p)", list(b))
            page.mouse.click(x, y)
            page.wait_for_function("__occmap.lastReadout !== null")
            got = json.loads(page.get_attribute("#readout", "data-json"))
            want = json.loads(cli("query", boxes_map, "--point", ",".join(map(str, b)), "--json").stdout)
            assert got["cell"] == want["cell"] and got["probability"] == want["probability"], (got, want)
            assert got["state"] == "occupied" == want["state"]
            assert f"({', '.join(map(str, want['cell']))})" in page.inner_text("#readout")
            page.evaluate("__occmap.lastReadout = null")
    assert errors == []


def test_a_tile_store_opens_and_reads_as_its_merged_map(browser, exe, cli, boxes_map, tmp_path):
    ply = tmp_path / "boxes.ply"
    pts = "\n".join(" ".join(map(str, b)) for b in BOXES)
    ply.write_text(
        f"ply\nformat ascii 1.0\nelement vertex {len(BOXES)}\n"
        f"property float x\nproperty float y\nproperty float z\nend_header\n{pts}\n"
    )
    store = tmp_path / "store"
    cli("map", ply, "--resolution", RES, "--tiles", store, "--tile-size", "1")
    assert len(list((store / "tiles").glob("t_*.occ.zst"))) > 1, "the boxes should lie in several tiles"
    with serving(exe, store) as url, opened(browser, url) as (page, errors):
        page.evaluate("__occmap.frame()")
        assert page.evaluate("__occmap.stats.boxes") == len(BOXES)
        for b in BOXES:
            x, y, _ = page.evaluate("(p) => __occmap.project(p)", list(b))
            page.mouse.click(x, y)
            page.wait_for_function("__occmap.lastReadout !== null")
            got = page.evaluate("__occmap.lastReadout")
            # The same as the store's `occmap query`, and as the untiled map's.
            for m in (store, boxes_map):
                want = json.loads(cli("query", m, "--point", ",".join(map(str, b)), "--json").stdout)
                assert got["cell"] == want["cell"] and got["probability"] == want["probability"], (m, got, want)
            page.evaluate("__occmap.lastReadout = null")
    assert errors == []


def test_a_2d_map_shows_its_walls_where_occmap_render_draws_them(browser, exe, cli, plane_map, tmp_path):
    png = tmp_path / "render.png"
    cli("render", plane_map, "--no-annotations", "-o", png)
    ref = Image.open(png).convert("RGB")
    with serving(exe, plane_map) as url, opened(browser, url) as (page, errors):
        # Three screen pixels a cell: each cell's middle pixel is its own.
        page.evaluate("__occmap.setZoom(3, 0, 0)")
        img = shot(page)
        rects = page.evaluate("__occmap.overlayRects()")
        # map_server's colours of occupied, free and unknown cells (src/render/colormap.rs).
        states = {(0, 0, 0): "occupied", (254, 254, 254): "free", (205, 205, 205): "unknown"}
        seen = {k: 0 for k in states.values()}
        w, h = ref.size
        for py in range(0, h, 2):
            for px in range(0, w, 2):
                c = ref.getpixel((px, py))
                x, y = page.evaluate("([a, b]) => __occmap.imageToScreen(a, b)", [px, py])
                if inside(rects, x, y) or not (0 <= x < img.size[0] and 0 <= y < img.size[1]):
                    continue
                got = img.getpixel((int(x), int(y)))
                assert close(got, c, 6), f"render's pixel ({px}, {py}) is {c}, the page shows {got}"
                seen[states[c]] += 1
        assert seen["occupied"] > 10 and seen["free"] > 200 and seen["unknown"] > 50, seen
        # The readout under the cursor is occmap query's, for a wall pixel.
        px, py = next((x, y) for y in range(h) for x in range(w) if ref.getpixel((x, y)) == (0, 0, 0)
                      and not inside(rects, *page.evaluate("([a, b]) => __occmap.imageToScreen(a, b)", [x, y])))
        x, y = page.evaluate("([a, b]) => __occmap.imageToScreen(a, b)", [px, py])
        page.mouse.move(x, y)
        page.wait_for_function("__occmap.lastReadout !== null")
        got = page.evaluate("__occmap.lastReadout")
        want = json.loads(cli("query", plane_map, "--point", ",".join(map(str, got["point"][:2])), "--json").stdout)
        assert got["cell"] == want["cell"] and got["probability"] == want["probability"]
        assert got["state"] == "occupied"
    assert errors == []


def test_an_exported_page_works_offline_with_the_same_readout(browser, cli, boxes_map, tmp_path):
    html = tmp_path / "boxes.html"
    cli("export", boxes_map, html)
    page = browser.new_page(viewport={"width": 960, "height": 720})
    errors, outside = [], []
    page.on("console", lambda m: m.type in ("error", "warning") and errors.append(m.text))
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("request", lambda r: r.url.startswith("file:") or r.url.startswith("data:") or outside.append(r.url))
    page.goto(html.as_uri())
    page.wait_for_function("window.__occmap && window.__occmap.stats.firstFrameMs !== null")
    b = BOXES[1]
    x, y, _ = page.evaluate("(p) => __occmap.project(p)", list(b))
    page.mouse.click(x, y)
    page.wait_for_function("__occmap.lastReadout !== null")
    got = page.evaluate("__occmap.lastReadout")
    want = json.loads(cli("query", boxes_map, "--point", ",".join(map(str, b)), "--json").stdout)
    assert got["cell"] == want["cell"] and got["probability"] == want["probability"]
    # Its free space comes from the known cells inside it.
    page.evaluate("__occmap.set({free: true})")
    page.wait_for_function("__occmap.stats.freeBoxes > 0")
    assert page.evaluate("__occmap.stats.freeBoxes") == json.loads(cli("info", boxes_map, "--json").stdout)["free_cells"]
    page.close()
    assert errors == [] and outside == []


def test_past_the_budget_a_coarse_level_shows_and_zooming_in_refines_it(browser, exe, cli, floor_map):
    occupied = json.loads(cli("info", floor_map, "--json").stdout)["occupied_cells"]
    assert occupied > 2500
    with serving(exe, floor_map, "--budget", 1000) as url, opened(browser, url) as (page, errors):
        stats = page.evaluate("__occmap.stats")
        assert stats["baseLevel"] >= 1 and 0 < stats["boxes"] <= 1000, stats
        # Close to one corner of the floor: the cells there come at level 0.
        page.evaluate("__occmap.setCamera({target: [-2.5, -2.0, -1.9], dist: 1.0, pitch: 1.2})")
        page.wait_for_function("__occmap.stats.detailLevel === 0", timeout=20000)
        stats = page.evaluate("__occmap.stats")
        assert stats["boxes"] <= 1000, stats
        page.evaluate("__occmap.frame()")
        # A click there reads a level-0 cell, as occmap query does.
        p = [-2.45, -1.95, -1.95]
        x, y, _ = page.evaluate("(p) => __occmap.project(p)", p)
        page.mouse.click(x, y)
        page.wait_for_function("__occmap.lastReadout !== null")
        got = page.evaluate("__occmap.lastReadout")
        want = json.loads(cli("query", floor_map, "--point", ",".join(map(str, got["center"])), "--json").stdout)
        assert got["cell"] == want["cell"] and got["probability"] == want["probability"]
        assert abs(got["center"][0] - p[0]) < 0.11 and abs(got["center"][1] - p[1]) < 0.11, got
    assert errors == []


def test_python_view_serves_the_same_page_and_shows_inline_in_jupyter(browser, exe, boxes_map, monkeypatch):
    import occmap

    monkeypatch.setenv("OCCMAP_BIN", str(exe))
    v = occmap.view(boxes_map)
    try:
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", v.url), v.url
        assert f'src="{v.url}"' in v._repr_html_() and "<iframe" in v._repr_html_()
        with opened(browser, v.url) as (page, errors):
            assert page.evaluate("__occmap.stats.boxes") == len(BOXES)
        assert errors == []
        # A Map, saved for the server first; Map.view is occmap.view.
        m = occmap.load(boxes_map)
        w = m.view()
        try:
            with opened(browser, w.url) as (page, errors):
                assert page.evaluate("__occmap.stats.boxes") == len(BOXES)
        finally:
            w.close()
    finally:
        v.close()
    assert v.process.poll() is not None


def test_the_page_shows_the_new_version_when_the_map_file_changes(browser, exe, boxes_map, floor_map, tmp_path):
    import os
    import shutil

    served = tmp_path / "served.occ"
    shutil.copy(boxes_map, served)
    with serving(exe, served) as url, opened(browser, url) as (page, errors):
        assert page.evaluate("__occmap.stats.boxes") == len(BOXES)
        beside = tmp_path / "served.occ.new"
        shutil.copy(floor_map, beside)
        os.replace(beside, served)
        page.wait_for_function("__occmap.stats.boxes > 2500", timeout=20000)
        assert "changed" in page.inner_text("#notice")
    assert errors == []
