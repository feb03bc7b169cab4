#!/usr/bin/env bash
# The GPU path on whatever adapter is there, in one call: a hardware GPU
# when there is one, lavapipe otherwise (`occmap info --gpu` says which).
#
#   benches/gpu.sh                       # lidar workload, warehouse, 2D floor, RGB-D
#   WORKLOADS="lidar rgbd-1cm" benches/gpu.sh   # a subset (rgbd-1cm is not in the default)
#
# For each workload it maps with --backend gpu and --backend cpu, and prints
# rays/s and cell updates/s of both, the GPU time per stage (timestamp
# queries, where the adapter has them; host time otherwise, as `map --json`
# reports it), the times the host waited for the device per batch, and
# parity: `compare --exact` of the two maps, which must find no cell that
# differs. Exit status 1 when any pair differs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/occmap
work=target/gpu-bench
mkdir -p "$work"
export OCCMAP_NO_PROGRESS=1
WORKLOADS=${WORKLOADS:-lidar warehouse floor rgbd-2cm}

"$bin" info --gpu --json >"$work/adapter.json"
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
python3 -c "import json,sys; print('adapters:', json.dumps(json.load(open(sys.argv[1]))))" "$work/adapter.json"

args_for() {
    case $1 in
    lidar)
        [ -f "$work/lidar.graph" ] || "$bin" simulate scenes/building-lidar-10.toml -o "$work/lidar.graph" >&2
        echo "$work/lidar.graph --resolution 0.1 --max-range 20" ;;
    warehouse) echo "scenes/warehouse.toml --resolution 0.1" ;;
    floor) echo "scenes/floor.toml --resolution 0.05" ;;
    # Five depth frames (640 x 480, every pixel) of a study room, one batch.
    rgbd-2cm) echo "tests/data/3d/rgbd_studyroom --resolution 0.02" ;;
    rgbd-1cm) echo "tests/data/3d/rgbd_studyroom --resolution 0.01" ;;
    *) echo "unknown workload $1" >&2; exit 2 ;;
    esac
}

status=0
for w in $WORKLOADS; do
    # shellcheck disable=SC2046
    set -- $(args_for "$w")
    for b in gpu cpu; do
        rm -f "$work/$w-$b.occ"
        "$bin" map "$@" --backend "$b" -o "$work/$w-$b.occ" --json >"$work/$w-$b.json"
    done
    if "$bin" compare "$work/$w-gpu.occ" "$work/$w-cpu.occ" --exact --json >"$work/$w-parity.json"; then :; else status=1; fi
done

WORK=$work WORKLOADS=$WORKLOADS python3 - <<'PY'
import json, os
w = os.environ["WORK"]
print()
print("| workload | backend | rays | rays/s | cell updates/s | mapping | host waits / batch | parity (compare --exact) |")
print("|---|---|---|---|---|---|---|---|")
stages = {}
for name in os.environ["WORKLOADS"].split():
    p = json.load(open(f"{w}/{name}-parity.json"))
    for b in ("gpu", "cpu"):
        s = json.load(open(f"{w}/{name}-{b}.json"))
        st, t = s["stats"], s["seconds"]
        parity = "identical" if p["exact"] else f"{p['exact_cells']} differ"
        waits = s.get("host_waits")
        per_batch = "-" if waits is None else f"{waits / max(st['batches'], 1):.2f} ({waits} in {st['batches']})"
        print(f"| {name} | {s['backend']} | {st['rays']:,} | {st['rays'] / t / 1e6:.2f} M | "
              f"{st['cell_updates'] / t / 1e6:.1f} M | {t:.2f} s | {per_batch} | {parity} |")
        if b == "gpu":
            stages[name] = s.get("stage_seconds", {})
print()
print("GPU time per stage (s):")
print()
names = sorted({k for v in stages.values() for k in v})
print("| workload | " + " | ".join(names) + " |")
print("|---|" + "---|" * len(names))
for name, v in stages.items():
    print(f"| {name} | " + " | ".join(f"{v.get(k, 0):.3f}" for k in names) + " |")
PY
exit $status
