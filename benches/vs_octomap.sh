#!/usr/bin/env bash
# occmap against OctoMap on the same scan graph, in one run on one machine.
#
#   benches/vs_octomap.sh                      # the lidar workload, 0.1 m, 20 m
#   RES=0.2 MAX_RANGE=30 benches/vs_octomap.sh
#   GRAPH=my.graph benches/vs_octomap.sh       # any OctoMap scan graph
#   BONXAI_DIR=~/Bonxai benches/vs_octomap.sh  # adds Bonxai's row (a Bonxai
#       checkout; needs Eigen, libeigen3-dev): benches/bonxai_baseline.cpp
#
# Installs OctoMap (Debian's liboctomap-dev, octomap-tools) when missing,
# writes the workload (scenes/building-lidar-10.toml: 10 scans of a 64 x 1024
# lidar in a 40 x 40 x 6 m building) as an OctoMap .graph, maps it with
# OctoMap's graph2tree and with occmap on each backend, at the same
# resolution, max range and hit/miss/clamp values, and prints for each:
# mapping time, end-to-end wall time (read, map, write), rays/s, the ratio to
# OctoMap, peak RSS, and the occupied / free / unknown confusion matrix
# against OctoMap's map. Outputs stay in target/vs_octomap/.
set -euo pipefail
cd "$(dirname "$0")/.."

RES=${RES:-0.1}
MAX_RANGE=${MAX_RANGE:-20}
SCENE=${SCENE:-scenes/building-lidar-10.toml}
# backend[:threads]; no threads = every core. "gpu" runs on lavapipe when
# there is no hardware GPU.
BACKENDS=${BACKENDS:-cpu:1 cpu gpu}
# OctoMap's defaults, which occmap's also are.
P_HIT=0.7 P_MISS=0.4 CLAMP_MIN=0.1192 CLAMP_MAX=0.971

command -v graph2tree >/dev/null || ./scripts/install-test-deps.sh
cargo build --release --quiet
bin=target/release/occmap
work=target/vs_octomap
mkdir -p "$work"
if [ -z "${GRAPH:-}" ]; then
    GRAPH=$work/scans.graph
    "$bin" simulate "$SCENE" -o "$GRAPH" >&2
fi

# `timed NAME CMD...`: runs CMD, keeping its output in $work/NAME.out and its
# wall time (s) and peak RSS (KiB) in $work/NAME.time.
timed() {
    local name=$1
    shift
    /usr/bin/time -f "%e %M" -o "$work/$name.time" "$@" >"$work/$name.out" 2>&1
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)" >&2
# Each tool writes a new file: replacing last run's (freeing its 44 MB) is
# not part of the job measured.
rm -f "$work"/octomap.bt "$work"/octomap.bt.ot "$work"/occmap-*.occ
echo "OctoMap graph2tree, 1 thread ..." >&2
timed octomap graph2tree -i "$GRAPH" -o "$work/octomap.bt" -res "$RES" -m "$MAX_RANGE" \
    -sensor "$P_MISS" "$P_HIT" -clamping "$CLAMP_MIN" "$CLAMP_MAX"
rm -f "$work/bonxai.out"
if [ -n "${BONXAI_DIR:-}" ]; then
    echo "Bonxai ProbabilisticMap, 1 thread ..." >&2
    g++ -O3 -march=native -DNDEBUG -std=c++17 -I "$BONXAI_DIR/bonxai_core/include" \
        -I "$BONXAI_DIR/bonxai_map/include" -I /usr/include/eigen3 benches/bonxai_baseline.cpp \
        "$BONXAI_DIR/bonxai_map/src/probabilistic_map.cpp" -loctomap -loctomath -o "$work/bonxai_baseline"
    timed bonxai "$work/bonxai_baseline" "$GRAPH" "$RES" "$MAX_RANGE" "$P_HIT" "$P_MISS" "$CLAMP_MIN" "$CLAMP_MAX"
fi
for b in $BACKENDS; do
    backend=${b%%:*}
    threads=""
    [ "$b" != "$backend" ] && threads=${b#*:}
    echo "occmap --backend $backend ${threads:+($threads thread(s))} ..." >&2
    timed "occmap-$b" env ${threads:+RAYON_NUM_THREADS=$threads} "$bin" map "$GRAPH" --resolution "$RES" \
        --max-range "$MAX_RANGE" --backend "$backend" --p-hit "$P_HIT" --p-miss "$P_MISS" \
        --clamp-min "$CLAMP_MIN" --clamp-max "$CLAMP_MAX" -o "$work/occmap-$b.occ" --json
    "$bin" compare "$work/occmap-$b.occ" "$work/octomap.bt.ot" --json >"$work/compare-$b.json"
done

WORK=$work RES=$RES MAX_RANGE=$MAX_RANGE GRAPH=$GRAPH BACKENDS=$BACKENDS python3 - <<'EOF'
import json, os, re
work, backends = os.environ["WORK"], os.environ["BACKENDS"].split()
def timing(name):
    wall, kib = open(f"{work}/{name}.time").read().split()[-2:]
    return float(wall), int(kib) * 1024
om_log = open(f"{work}/octomap.out").read()
om_map = float(re.search(r"time to insert scans: ([0-9.]+)", om_log).group(1))
om_wall, om_rss = timing("octomap")
rows = []
for b in backends:
    s = json.loads(open(f"{work}/occmap-{b}.out").read())
    wall, rss = timing(f"occmap-{b}")
    c = json.load(open(f"{work}/compare-{b}.json"))
    rows.append((b, s, wall, rss, c))
rays = rows[0][1]["stats"]["rays"] if rows else 0
print(f"# {os.environ['GRAPH']}: {rays:,} rays, {os.environ['RES']} m, max range {os.environ['MAX_RANGE']} m")
print()
print("| tool | mapping | wall | rays/s | vs OctoMap | peak RSS | bytes/known cell | agreement |")
print("|---|---|---|---|---|---|---|---|")
print(f"| OctoMap graph2tree, 1 thread | {om_map:.2f} s | {om_wall:.2f} s | {rays / om_map / 1e6:.3f} M | 1x | {om_rss / 1e6:.0f} MB | | |")
if os.path.exists(f"{work}/bonxai.out"):
    bx = re.search(r"bonxai seconds ([0-9.]+) rays \d+ occupied (\d+) free (\d+)", open(f"{work}/bonxai.out").read())
    bx_map = float(bx.group(1))
    bx_wall, bx_rss = timing("bonxai")
    print(f"| Bonxai ProbabilisticMap, 1 thread | {bx_map:.2f} s | {bx_wall:.2f} s | {rays / bx_map / 1e6:.2f} M | "
          f"{om_map / bx_map:.1f}x | {bx_rss / 1e6:.0f} MB | | ({int(bx.group(2)):,} occupied, {int(bx.group(3)):,} free) |")
for b, s, wall, rss, c in rows:
    t = s["seconds"]
    print(f"| occmap {s['backend']} | {t:.2f} s | {wall:.2f} s | {rays / t / 1e6:.2f} M | "
          f"{om_map / t:.1f}x | {rss / 1e6:.0f} MB | {s['map']['bytes_per_known_cell']:.2f} | "
          f"{100 * c['agreement']:.2f} % |")
if os.path.exists(f"{work}/bonxai.out"):
    print()
    for b, s, wall, rss, c in rows:
        print(f"occmap {s['backend']} against Bonxai: {bx_map / s['seconds']:.2f}x (mapping time)")
for b, s, wall, rss, c in rows:
    print()
    print(f"occmap {s['backend']} (rows) vs OctoMap (columns), cells known in either map:")
    print()
    classes = ["occupied", "free", "unknown"]
    print("| | " + " | ".join(classes) + " |")
    print("|---|---|---|---|")
    for a in classes:
        print(f"| {a} | " + " | ".join(f"{c['confusion'][a][o]:,}" for o in classes) + " |")
EOF
