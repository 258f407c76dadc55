#!/usr/bin/env bash
# Training throughput of two builds side by side, on the recipes of the index's models:
# imitation as configs/cpu-frozen-avg.toml trains it (the teacher's search from the
# policy's own states, scored as a set, the decoder's statistics frozen, weight averaging)
# and REINFORCE as configs/cpu-pomo-lowlr.toml does (the shared baseline over 8 symmetries),
# each from the index's C2T-JA, one epoch of 320 Mixed T100U4 instances on one worker.
# The two builds run one after the other, REPEAT times in turn, so that a noisy machine
# slows both alike. Prints instances per second of each epoch (validation included) and
# the process's peak resident memory (GNU time).
#
#   scripts/bench-training-side-by-side.sh OLD_C2T NEW_C2T [REPEAT]   (PHASES="reinforce" for one phase)
set -euo pipefail
cd "$(dirname "$0")/.."
old="$1"
new="$2"
repeat="${3:-2}"
model=models/cpu-pomo-lowlr-c2t-ja/model.c2t
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
common='seed = 7
epochs = 1
instances_per_epoch = 320
validation_instances = 64
learning_rate = 1e-4
calibration_batches = 0
average_decay = 0.99

[model]
frozen_decoder_statistics = true

[[data]]
structure = "mixed"
tasks = 100
uavs = 4
range = 1.8'
printf '%s\n' 'imitation_epochs = 1' 'batch_size = 64' 'teacher_iterations = 200' 'teacher_order = "policy"' \
  'teacher_start = "policy-prefix"' "$common" > "$work/imitation.toml"
printf '%s\n' 'imitation_epochs = 0' 'batch_size = 8' 'baseline = "shared"' 'shared_views = 8' "$common" \
  > "$work/reinforce.toml"
echo "| phase | build | run | instances per second | peak memory (MB) |"
echo "|---|---|---|---|---|"
for phase in ${PHASES:-imitation reinforce}; do
  for run in $(seq "$repeat"); do
    for build in old new; do
      binary="$old"
      [ "$build" = new ] && binary="$new"
      rm -rf "$work/run"
      /usr/bin/time -f %M -o "$work/peak" "$binary" train --config "$work/$phase.toml" --out "$work/run" \
        --init "$model" 2> /dev/null
      python3 -c "import json,sys; r=json.loads(open(sys.argv[1]).readline()); print(f\"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {r['instances']/r['seconds']:.1f} | {int(sys.argv[5]) // 1024} |\")" \
        "$work/run/metrics.jsonl" "$phase" "$build" "$run" "$(cat "$work/peak")"
    done
  done
done
