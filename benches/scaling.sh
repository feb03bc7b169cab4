#!/usr/bin/env bash
# How occmap's cost grows: the lidar workload (scenes/building-lidar-10.toml)
# with 1x, 4x and 16x the scans (the same path, scans closer together), at
# 2x finer resolution, and at max range 10, 20 and 30 m. Prints mapping time,
# peak RSS and cell updates of each run, with ratios to the base run (0.1 m,
# 20 m, 10 scans). Time should grow with the cells walked, memory with the
# volume observed.
#
#   benches/scaling.sh                 # every core
#   BACKEND=gpu benches/scaling.sh     # lavapipe when there is no GPU
#   THREADS=1 benches/scaling.sh
set -euo pipefail
cd "$(dirname "$0")/.."
BACKEND=${BACKEND:-cpu}
cargo build --release --quiet
bin=target/release/occmap
work=target/scaling
mkdir -p "$work"
scene=scenes/building-lidar-10.toml

# The scan graph with `times` x the scans: the trajectory step divided.
graph() {
    local times=$1 out=$work/scans-$1x.graph
    if [ ! -f "$out" ]; then
        local step
        step=$(awk -v t="$times" '/^step = / { print $3 / t }' "$scene")
        sed "s/^step = .*/step = $step/" "$scene" >"$work/scene-$times.toml"
        "$bin" simulate "$work/scene-$times.toml" -o "$out" >&2
    fi
    echo "$out"
}

run() { # name graph resolution max_range
    rm -f "$work/$1.occ"
    /usr/bin/time -f "%M" -o "$work/$1.rss" env ${THREADS:+RAYON_NUM_THREADS=$THREADS} \
        "$bin" map "$2" --resolution "$3" --max-range "$4" --backend "$BACKEND" \
        -o "$work/$1.occ" --json >"$work/$1.json"
    echo "$1 $3 $4"
}

{
    run base "$(graph 1)" 0.1 20
    run scans-4x "$(graph 4)" 0.1 20
    run scans-16x "$(graph 16)" 0.1 20
    run resolution-0.05 "$(graph 1)" 0.05 20
    run range-10 "$(graph 1)" 0.1 10
    run range-30 "$(graph 1)" 0.1 30
} >"$work/runs.txt"

WORK=$work python3 - <<'EOF'
import json, os
work = os.environ["WORK"]
rows = []
for line in open(f"{work}/runs.txt"):
    name, res, rng = line.split()
    s = json.load(open(f"{work}/{name}.json"))
    rss = int(open(f"{work}/{name}.rss").read().split()[-1]) * 1024
    rows.append((name, res, rng, s, rss))
b = rows[0]
print(f"backend: {b[3]['backend']}")
print()
print("| run | resolution | max range | rays | cell updates | mapping | peak RSS | known cells | time ratio | updates ratio | RSS ratio | known ratio |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for name, res, rng, s, rss in rows:
    st, bs = s["stats"], b[3]["stats"]
    known, bknown = s["map"]["known_cells"], b[3]["map"]["known_cells"]
    print(f"| {name} | {res} m | {rng} m | {st['rays']:,} | {st['cell_updates']:,} | {s['seconds']:.2f} s | "
          f"{rss / 1e6:.0f} MB | {known:,} | {s['seconds'] / b[3]['seconds']:.2f} | "
          f"{st['cell_updates'] / bs['cell_updates']:.2f} | {rss / b[4]:.2f} | {known / bknown:.2f} |")
EOF
