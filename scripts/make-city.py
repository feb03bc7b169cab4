#!/usr/bin/env python3
"""Writes scenes/city.toml: a seeded city of 1,016 m x 1,016 m, streets
16 m wide every 100 m, each block of 84 m x 84 m cut into 3 x 3 buildings
of varied heights (6 to 60 m) with gaps between them, and a 64 x 1024 lidar
on a vehicle (2 m up) driving every east-west street in turn (a serpentine
through the north-south streets at the ends): 12 km, a scan every 5 m,
2,401 scans (one at each end), 157,351,936 rays. The simulator makes it a
scan at a time.

    python3 scripts/make-city.py > scenes/city.toml
    python3 scripts/make-city.py --part > city-part.toml   # the first street: 200 scans
"""
import random
import sys

SEED = 2026
STREETS = 11  # per axis, 100 m apart
WIDTH = 16.0
r = random.Random(SEED)
out = [__doc__.replace('"""', "").strip().replace("\n", "\n# ").join(["# ", ""]), ""]
out += [
    'name = "city"',
    f"seed = {SEED}",
    "",
    "[lidar]",
    "beams = 64",
    "fov_up_deg = 16.6",
    "fov_down_deg = -16.6",
    "azimuth_steps = 1024",
    "range_min = 0.5",
    "range_max = 60.0",
    "sigma = 0.02",
    "",
    "[trajectory]",
]
waypoints = []
PART = "--part" in sys.argv[1:]
for j in range(1 if PART else STREETS):
    y = 100.0 * j + WIDTH / 2
    xs = [WIDTH / 2, 100.0 * (STREETS - 1) + WIDTH / 2]
    if j % 2:
        xs.reverse()
    waypoints += [[xs[0], y, 2.0], [xs[1], y, 2.0]]
if PART:
    waypoints[-1][0] -= 5.0  # 995 m: 200 scans
out.append("waypoints = [" + ", ".join(f"[{x}, {y}, {z}]" for x, y, z in waypoints) + "]")
out += ["step = 5.0", "", "[[plane]]", "point = [0.0, 0.0, 0.0]", "normal = [0.0, 0.0, 1.0]", ""]
for bi in range(STREETS - 1):
    for bj in range(STREETS - 1):
        x0, y0 = 100.0 * bi + WIDTH, 100.0 * bj + WIDTH
        cut = [0.0, 28.0, 56.0, 84.0]
        for i in range(3):
            for j in range(3):
                if r.random() < 0.08:
                    continue  # a square
                gap = r.uniform(1.0, 4.0)
                h = r.choice([6, 9, 12, 15, 20, 25, 30, 40, 60]) + r.uniform(-2, 2)
                bx0 = x0 + cut[i] + (gap if i else 0.0)
                by0 = y0 + cut[j] + (gap if j else 0.0)
                bx1 = x0 + cut[i + 1] - (gap if i < 2 else 0.0)
                by1 = y0 + cut[j + 1] - (gap if j < 2 else 0.0)
                out += [
                    "[[box]]",
                    f"min = [{bx0:.2f}, {by0:.2f}, 0.0]",
                    f"max = [{bx1:.2f}, {by1:.2f}, {h:.2f}]",
                    "",
                ]
print("\n".join(out))
