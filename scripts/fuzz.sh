#!/usr/bin/env bash
# Fuzzes occmap's readers and flags on the stable toolchain.
#   scripts/fuzz.sh TARGET SECONDS [SEED]
# TARGET: carmen graph graphlog bt pcd ply depth scene occ flags bag cdr, or all
# (SECONDS each). Prints executions and crashes per target and exits 1 if
# any crashed; a crash is saved to fuzz/corpus/TARGET/crash-HASH, where
# `cargo test --test fuzz_regressions` replays it from then on.
set -uo pipefail
cd "$(dirname "$0")/.."
target=${1:-all}
seconds=${2:-60}
seed=${3:-$(date +%s)}
log=$(mktemp)
NODEVICE_SELECT=1 FUZZ_TARGET=$target FUZZ_SECONDS=$seconds FUZZ_SEED=$seed \
    cargo test --release --test fuzz_regressions -- --ignored --exact fuzz --nocapture >"$log" 2>&1
status=$?
grep -E '^(fuzz |  |error)' "$log" || tail -20 "$log"
rm -f "$log"
exit $status
