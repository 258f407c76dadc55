#!/usr/bin/env bash
# Runs the fuzz targets for a while each, starting from the committed seeds.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
#
# SECONDS is the time per target (default 120); the targets default to all of them.
# New inputs go to fuzz/corpus/TARGET and crashes to fuzz/artifacts/TARGET (both
# git-ignored). fuzz/c2t.dict gives libFuzzer the formats' JSON tokens. cargo-fuzz needs nightly features; RUSTC_BOOTSTRAP=1 lets the stable
# toolchain provide them.
set -euo pipefail

cd "$(dirname "$0")/.."
secs="${1:-120}"
shift || true
targets=("$@")
if [ "${#targets[@]}" -eq 0 ]; then
    targets=(instance_loader plan_loader)
fi

for target in "${targets[@]}"; do
    mkdir -p "fuzz/corpus/$target"
    echo "== $target: ${secs}s"
    RUSTC_BOOTSTRAP=1 cargo fuzz run "$target" "fuzz/corpus/$target" "fuzz/seeds/$target" -- \
        -max_total_time="$secs" -max_len=4096 -dict=fuzz/c2t.dict -print_final_stats=1
done
