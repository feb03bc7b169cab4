#!/bin/sh
# Tiled against untiled: the warehouse at 0.1 m (121 scans, 7.9 M rays) on
# the CPU, untiled, then into a tile store with 1, 2, 4, 8 and 16 groups of
# tiles (the first pass spills the lidar turns; each group reads back those
# that reach it); then the same
# store made by `occmap.dask` on a LocalCluster of 1 and 2 workers. Prints
# wall seconds per run. Needs target/release/occmap and, for Dask, a Python
# with dask[distributed] and occmap (PYTHON, default target/pyenv/bin/python).
set -eu
B=${OCCMAP_BIN:-target/release/occmap}
PY=${PYTHON:-target/pyenv/bin/python}
S=scenes/warehouse.toml
F="--resolution 0.1 --backend cpu"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
now() { date +%s.%N; }
secs() { echo "$2 - $1" | bc; }
t0=$(now); $B map $S $F -o "$T/full.occ" >/dev/null; t1=$(now)
echo "untiled: $(secs $t0 $t1) s"
tiles=$($B map $S $F --tiles "$T/probe" --tile-size 12.8 --tile-plan --json | sed -n 's/.*"tiles": *\([0-9]*\).*/\1/p')
rm -rf "$T/probe"
for groups in 1 2 4 8 16; do
  per=$(( (tiles + groups - 1) / groups ))
  rm -rf "$T/st"
  t0=$(now); $B map $S $F --tiles "$T/st" --tile-size 12.8 --group-tiles $per >/dev/null 2>&1; t1=$(now)
  $B merge "$T/st" -o "$T/m.occ" >/dev/null
  same=$(cmp -s "$T/full.occ" "$T/m.occ" && echo identical || echo DIFFERENT)
  echo "tiled: $tiles tiles of 12.8 m in $groups groups: $(secs $t0 $t1) s ($same)"
done
if "$PY" -c "import dask.distributed, occmap.dask" 2>/dev/null; then
  for w in 1 2; do
    rm -rf "$T/dk"
    "$PY" - "$B" "$T/dk" "$w" "$tiles" <<'PYEOF'
import sys, time
from dask.distributed import Client, LocalCluster
import occmap.dask as od
b, out, w, tiles = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, dashboard_address=None) as c, Client(c) as cl:
    t = time.time()
    od.map_tiled(["scenes/warehouse.toml"], {"resolution": 0.1, "backend": "cpu"},
                 tile_size=12.8, client=cl, out=out, group_tiles=(tiles + 3) // 4, binary=b)
    print(f"dask, {w} worker(s), 4 groups: {time.time() - t:.2f} s")
PYEOF
  done
  rm -rf "$T/st"; t0=$(now)
  $B map $S $F --tiles "$T/st" --tile-size 12.8 --group-tiles $(( (tiles + 3) / 4 )) >/dev/null 2>&1; t1=$(now)
  echo "one process, 4 groups: $(secs $t0 $t1) s"
else
  echo "dask: skipped ($PY has no dask.distributed or occmap)"
fi
