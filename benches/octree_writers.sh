#!/usr/bin/env bash
# occmap's .bt and .ot writers beside OctoMap's own (convert_octree), on the
# same trees, in one run on one machine.
#
#   benches/octree_writers.sh              # RGB-D room 2 cm, building-lidar-10 0.1 m, warehouse 0.1 m, Intel 2D
#   MAPS="my.occ" benches/octree_writers.sh
#
# For each map: `occmap export MAP X.bt` and `X.ot` (read the .occ, write the
# tree), and OctoMap's `convert_octree X.bt Y.bt` and `X.bt Y.ot` (read the
# tree, write it): wall time and peak RSS of each, and occmap's RSS against
# `occmap info MAP` (reading the map alone), which is what "memory of the
# map" means here. convert_octree reading occmap's files is the check that
# OctoMap reads them. Outputs stay in target/octree_writers/.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v convert_octree >/dev/null || ./scripts/install-test-deps.sh
cargo build --release --quiet
bin=${BIN:-target/release/occmap}
work=target/octree_writers
mkdir -p "$work"
export OCCMAP_NO_PROGRESS=1

if [ -z "${MAPS:-}" ]; then
    MAPS=""
    make_map() { # NAME ARGS...
        local name=$1
        shift
        [ -f "$work/$name.occ" ] || "$bin" map "$@" -o "$work/$name.occ" >&2
        MAPS="$MAPS $work/$name.occ"
    }
    make_map rgbd-2cm tests/data/3d/rgbd_studyroom --resolution 0.02
    make_map building-lidar-10 scenes/building-lidar-10.toml --resolution 0.1 --max-range 20
    make_map warehouse scenes/warehouse.toml --resolution 0.1
    make_map intel-2d tests/data/2d/intel.gfs.log
fi

timed() { # NAME CMD...: wall (s), peak RSS (KiB), user and system CPU (s) into $work/NAME.time
    local name=$1
    shift
    /usr/bin/time -f "%e %M %U %S" -o "$work/$name.time" "$@" >"$work/$name.out" 2>&1
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
echo "each cell: wall time (CPU time, user + system: what to compare on a loaded machine), peak RSS"
echo
echo "| map | known cells | tree nodes | occmap .bt | OctoMap .bt | occmap .ot | OctoMap .ot | occmap RSS / map's |"
echo "|---|---|---|---|---|---|---|---|"
for m in $MAPS; do
    n=$(basename "$m" .occ)
    rm -f "$work/$n".{bt,ot} "$work/$n-octomap".{bt,ot}
    timed "$n-info" "$bin" info "$m" --json
    timed "$n-occmap-bt" "$bin" export "$m" "$work/$n.bt"
    timed "$n-occmap-ot" "$bin" export "$m" "$work/$n.ot"
    timed "$n-octomap-bt" convert_octree "$work/$n.bt" "$work/$n-octomap.bt"
    timed "$n-octomap-ot" convert_octree "$work/$n.bt" "$work/$n-octomap.ot"
    # OctoMap reads occmap's .ot too.
    convert_octree "$work/$n.ot" "$work/$n-check.ot" >/dev/null
    WORK=$work N=$n python3 - <<'PY'
import json, os
w, n = os.environ["WORK"], os.environ["N"]
def t(k):
    s, kib, user, system = open(f"{w}/{n}-{k}.time").read().split()[-4:]
    return float(s), int(kib) * 1024, float(user) + float(system)
info = json.load(open(f"{w}/{n}-info.out"))
nodes = int(next(l for l in open(f"{w}/{n}.bt", "rb").read(4096).decode("latin-1").splitlines() if l.startswith("size ")).split()[1])
base = t("info")[1]
cell = lambda k: f"{t(k)[0]:.2f} s ({t(k)[2]:.2f} s), {t(k)[1] / 1e6:.0f} MB"
worst = max(t("occmap-bt")[1], t("occmap-ot")[1])
print(f"| {n} | {info['known_cells']:,} | {nodes:,} | {cell('occmap-bt')} | {cell('octomap-bt')} | "
      f"{cell('occmap-ot')} | {cell('octomap-ot')} | {worst / base:.2f} |")
PY
done
