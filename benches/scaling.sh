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
#   THREADS_LIST="1 2 4 8 16" benches/scaling.sh   # the base run at each thread count
#
# The base run is also made at each count of THREADS_LIST (default: 1 and
# every core), with its speed-up over one thread.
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

THREADS_LIST=${THREADS_LIST:-1 $(nproc)}

run() { # name graph resolution max_range [threads]
    rm -f "$work/$1.occ"
    local threads=${5:-${THREADS:-}}
    /usr/bin/time -f "%M" -o "$work/$1.rss" env ${threads:+RAYON_NUM_THREADS=$threads} \
        "$bin" map "$2" --resolution "$3" --max-range "$4" --backend "$BACKEND" \
        -o "$work/$1.occ" --json >"$work/$1.json"
    echo "$1 $3 $4 ${threads:-$(nproc)}"
}

{
    run base "$(graph 1)" 0.1 20
    run scans-4x "$(graph 4)" 0.1 20
    run scans-16x "$(graph 16)" 0.1 20
    run resolution-0.05 "$(graph 1)" 0.05 20
    run range-10 "$(graph 1)" 0.1 10
    run range-30 "$(graph 1)" 0.1 30
    for t in $THREADS_LIST; do
        run "threads-$t" "$(graph 1)" 0.1 20 "$t"
    done
} >"$work/runs.txt"

WORK=$work python3 - <<'EOF'
import json, os
work = os.environ["WORK"]
rows = []
for line in open(f"{work}/runs.txt"):
    name, res, rng, threads = line.split()
    s = json.load(open(f"{work}/{name}.json"))
    rss = int(open(f"{work}/{name}.rss").read().split()[-1]) * 1024
    rows.append((name, res, rng, threads, s, rss))
b = rows[0]
print(f"backend: {b[4]['backend']}")
print()
one = next((r for r in rows if r[0] == "threads-1"), None)
print("| run | threads | resolution | max range | rays | cell updates | mapping | peak RSS | known cells | time ratio | updates ratio | RSS ratio | known ratio | speed-up over 1 thread |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for name, res, rng, threads, s, rss in rows:
    st, bs = s["stats"], b[4]["stats"]
    known, bknown = s["map"]["known_cells"], b[4]["map"]["known_cells"]
    speedup = f"{one[4]['seconds'] / s['seconds']:.2f}" if one and name.startswith("threads-") else ""
    print(f"| {name} | {threads} | {res} m | {rng} m | {st['rays']:,} | {st['cell_updates']:,} | {s['seconds']:.2f} s | "
          f"{rss / 1e6:.0f} MB | {known:,} | {s['seconds'] / b[4]['seconds']:.2f} | "
          f"{st['cell_updates'] / bs['cell_updates']:.2f} | {rss / b[5]:.2f} | {known / bknown:.2f} | {speedup} |")
EOF
