#!/usr/bin/env bash
# Training throughput: one epoch of 640 Mixed T100U4 instances (batch 64, the paper-sized
# network), imitation and REINFORCE, with 1 and 2 data-parallel workers, on the CPU.
# Prints instances per second over each epoch (validation on 64 instances included).
#
#   scripts/bench-training.sh            (DEVICE=gpu for wgpu, in a build with --features wgpu)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
c2t="${C2T:-$CARGO_TARGET_DIR/release/c2t}"
device="${DEVICE:-cpu}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "| phase | workers | instances per second |"
echo "|---|---|---|"
for phase in imitation reinforce; do
  for workers in 1 2; do
    imitation=0
    [ "$phase" = imitation ] && imitation=1
    cat > "$work/config.toml" <<TOML
seed = 7
epochs = 1
instances_per_epoch = 640
batch_size = 64
validation_instances = 64
imitation_epochs = $imitation
workers = $workers

[[data]]
structure = "mixed"
tasks = 100
uavs = 4
range = 1.8
TOML
    rm -rf "$work/run"
    "$c2t" train --device "$device" --config "$work/config.toml" --out "$work/run" 2> /dev/null
    python3 -c "import json,sys; r=json.loads(open(sys.argv[1]).readline()); print(f\"| {sys.argv[2]} | {sys.argv[3]} | {r['instances']/r['seconds']:.1f} |\")" \
      "$work/run/metrics.jsonl" "$phase" "$workers"
  done
done
