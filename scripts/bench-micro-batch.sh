#!/usr/bin/env bash
# Time and peak memory of one short REINFORCE epoch at four batch shapes: 8 instances whole,
# 32 whole, and 32 in chunks of 8 or of 4 (`micro_batch`, gradient accumulation). Each is stage 23's
# REINFORCE (the shared baseline over the 8 views, the index's network) cut to 64 Mixed T100U4
# instances, 16 validation instances, one calibration batch and one worker, started from the
# index's C2T-JA. Usage: bash scripts/bench-micro-batch.sh [C2T_BINARY]
set -euo pipefail
cd "$(dirname "$0")/.."
C2T="${1:-${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}/release/c2t}"
MODEL=models/cpu-glimpse-dagger-rl-c2t-ja/model.c2t
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for shape in "8 0" "32 0" "32 8" "32 4"; do
  set -- $shape
  cat > "$work/config.toml" <<TOML
variant = "c2t-ja"
seed = 154
epochs = 1
instances_per_epoch = 64
batch_size = $1
micro_batch = $2
validation_instances = 16
learning_rate = 1e-4
baseline = "shared"
shared_views = 8
calibration_batches = 1
workers = 1
average_decay = 0.99

[model]
frozen_decoder_statistics = true
distance_prior = true
return_when_stuck = true
masked_glimpse = true

[[data]]
structure = "mixed"
tasks = 100
uavs = 4
range = 1.8
TOML
  rm -rf "$work/run"
  /usr/bin/time -f "batch_size $1, micro_batch $2: %e s, peak %M KB" \
    "$C2T" train --config "$work/config.toml" --out "$work/run" --init "$MODEL" 2>&1 >/dev/null | grep "peak"
done
