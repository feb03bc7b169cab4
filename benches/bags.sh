#!/usr/bin/env bash
# ROS 2 bag input, measured (a benchmark, not a test):
#  1. building-lidar-10 mapped from its bag (`occmap simulate -o .mcap`)
#     against the same scans from its OctoMap scan graph (`.graph`): wall
#     time, best of N runs each, and the ratio (target: at most 1.3x);
#  2. a bag of 2 GB or more (written by the `rosbags` package: many
#     PointCloud2 messages, 1 MiB each, one point in 20 a return and the
#     rest NaN, so the run is the reading of the bag more than the mapping)
#     mapped, its peak RSS from /usr/bin/time (target: under 300 MB).
#   benches/bags.sh [RUNS] [BIG_GB]   (BIG_GB 0: the first part only)
# Needs target/release/occmap (cargo build --release) and a Python with
# rosbags and numpy ($PYTHON, default target/pyenv/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
big_gb=${2:-2}
bin=target/release/occmap
py=${PYTHON:-target/pyenv/bin/python}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

best() { # best wall seconds of $runs runs of "$@"
    local b=
    for _ in $(seq "$runs"); do
        local t0 t1
        t0=$(date +%s.%N)
        "$@" >/dev/null 2>&1
        t1=$(date +%s.%N)
        b=$(python3 -c "t=$t1-$t0; b='$b'; print(t if not b else min(t, float(b)))")
    done
    echo "$b"
}

scene=scenes/building-lidar-10.toml
"$bin" simulate "$scene" -o "$work/b.graph" >/dev/null
"$bin" simulate "$scene" -o "$work/b.mcap" >/dev/null
flags=(--backend cpu --resolution 0.1)
g=$(best "$bin" map "$work/b.graph" "${flags[@]}" -o "$work/g.occ")
b=$(best "$bin" map "$work/b.mcap" "${flags[@]}" -o "$work/b.occ")
echo "building-lidar-10, --backend cpu --resolution 0.1, best of $runs:"
printf '  from .graph %.2f s, from .mcap %.2f s: %.2fx (bag %s MB)\n' "$g" "$b" \
    "$(python3 -c "print($b/$g)")" "$(($(stat -c %s "$work/b.mcap") / 1000000))"

[ "$big_gb" = 0 ] && exit 0
"$py" - "$work/big" "$big_gb" <<'PY'
import sys
from pathlib import Path
import numpy as np
sys.path.insert(0, "python/tests")
import test_bags as tb
out, gb = Path(sys.argv[1]), float(sys.argv[2])
rng = np.random.default_rng(0)
n = 87_000  # 12-byte points: ~1 MiB per message
count = int(gb * 1e9 / (n * 12)) + 1
pts = tb.random_points(rng, n, scale=3.0)
pts[np.arange(n) % 20 != 0] = np.nan
layout = (12, ((0, tb.FLOAT32), (4, tb.FLOAT32), (8, tb.FLOAT32)))
from rosbags.rosbag2 import StoragePlugin, Writer
with Writer(out, version=8, storage_plugin=StoragePlugin.MCAP) as w:
    tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=tb.TS)
    pc = w.add_connection("/points", "sensor_msgs/msg/PointCloud2", typestore=tb.TS)
    base = tb.cloud2(tb.T0, "lidar", pts, layout)
    data = bytes(tb.TS.serialize_cdr(base, "sensor_msgs/msg/PointCloud2"))
    for k in range(count):
        ns = tb.T0 + k * 10**8
        m = tb.tf_message([("map", "lidar", ns, (0.001 * (k % 100), 0, 1), (0, 0, 0, 1))])
        w.write(tf, ns, bytes(tb.TS.serialize_cdr(m, "tf2_msgs/msg/TFMessage")))
        # The same cloud each time, its stamp rewritten in place (bytes 4..12).
        b = bytearray(data)
        b[4:8] = (ns // 10**9).to_bytes(4, "little")
        b[8:12] = (ns % 10**9).to_bytes(4, "little")
        w.write(pc, ns, bytes(b))
PY
size=$(du -sb "$work/big" | cut -f1)
/usr/bin/time -v "$bin" map "$work/big" --topic /points "${flags[@]}" --max-range 8 -o "$work/big.occ" \
    2>"$work/time.txt" >/dev/null
rss_kb=$(grep "Maximum resident set size" "$work/time.txt" | awk '{print $NF}')
wall=$(grep "Elapsed (wall clock)" "$work/time.txt" | awk '{print $NF}')
printf 'a %.2f GB bag (%s): mapped in %s, peak RSS %d MB\n' "$(python3 -c "print($size/1e9)")" \
    "$(ls "$work/big")" "$wall" "$((rss_kb / 1024))"
