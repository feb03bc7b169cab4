#!/usr/bin/env bash
# Whole runs: `occmap map` from input to written map, against the mapping
# time it reports, on the warehouse scene (simulated as it is mapped) and on
# the lidar workload read from its OctoMap scan graph. Reading (or
# simulating) runs beside the mapping, so wall time should be close to the
# mapping time.
#
#   benches/whole_run.sh                         # each workload 3 times
#   RUNS=5 benches/whole_run.sh
#   BASE=old/occmap benches/whole_run.sh         # another binary, run after each run of this one
#
# Prints, per run: wall time, mapping time (the runner's busy time),
# wall / mapping, rays per second of wall time, peak RSS, and the map's
# sha256 (with BASE, the two binaries' maps must match). Outputs stay in
# target/whole_run/.
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-3}
cargo build --release --quiet
bin=target/release/occmap
work=target/whole_run
mkdir -p "$work"
export OCCMAP_NO_PROGRESS=1
[ -f "$work/bl10.graph" ] || "$bin" simulate scenes/building-lidar-10.toml -o "$work/bl10.graph" >&2

# name|input and flags
workloads=(
    "warehouse 0.1 m|scenes/warehouse.toml --resolution 0.1"
    "building-lidar-10 .graph, 0.1 m / 20 m|$work/bl10.graph --resolution 0.1 --max-range 20"
)
bins=("$bin")
[ -n "${BASE:-}" ] && bins+=("$BASE")

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo
echo "| workload | binary | run | wall | mapping | wall / mapping | M rays/s (wall) | peak RSS | map sha256 |"
echo "|---|---|---|---|---|---|---|---|---|"
for w in "${workloads[@]}"; do
    name=${w%%|*}
    read -r -a args <<<"${w#*|}"
    for run in $(seq 1 "$RUNS"); do
        for b in "${bins[@]}"; do
            rm -f "$work/map.occ"
            /usr/bin/time -f "%e %M" -o "$work/time" "$b" map "${args[@]}" -o "$work/map.occ" --json >"$work/out.json"
            sha=$(sha256sum "$work/map.occ" | cut -c1-12)
            WORK=$work NAME="$name" BIN="$b" RUN="$run" SHA="$sha" python3 - <<'PY'
import json, os
w = os.environ["WORK"]
wall, kib = open(f"{w}/time").read().split()[-2:]
wall = float(wall)
d = json.load(open(f"{w}/out.json"))
m = d["seconds"]
print(f"| {os.environ['NAME']} | {os.environ['BIN']} | {os.environ['RUN']} | {wall:.2f} s | {m:.2f} s | "
      f"{wall / m:.2f} | {d['stats']['rays'] / wall / 1e6:.2f} | {int(kib) / 1024:.0f} MiB | {os.environ['SHA']} |")
PY
        done
    done
done
rm -f "$work/map.occ"
