#!/usr/bin/env bash
# Training memory: the peak resident memory of `c2t train` for one short REINFORCE epoch of
# each shipped REINFORCE config (the paper's greedy-rollout baseline at 64 instances a step,
# the shared baseline at 8 instances x 8 views), started from the models those configs start
# from. Each epoch is 2 steps (128 or 16 instances), 16 calibration batches before and after
# it (as the configs say) and 64 validation instances: calibration and the steps are what
# hold memory, and they do not grow with the epoch's length. Both runs take
# configs/cpu-pomo-lowlr.toml; the rollout run drops its shared baseline and takes batches
# of 64. The parent models come from the commit that keeps them.
#
#   scripts/bench-training-memory.sh        (C2T=path/to/c2t to pick the binary)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
c2t="${C2T:-$CARGO_TARGET_DIR/release/c2t}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
parents=03d970d
for variant in c2t-ja am-joint; do
  git show "$parents:models/cpu-frozen-avg-$variant/model.c2t" > "$work/parent-$variant.c2t"
done
echo "| network | baseline | episodes a step | peak resident memory (GB) | seconds |"
echo "|---|---|---|---|---|"
for variant in c2t-ja am-joint; do
  for kind in rollout pomo; do
    instances=128
    [ "$kind" = pomo ] && instances=16
    rollout=()
    [ "$kind" = rollout ] && rollout=(-e '/^baseline = /d' -e '/^shared_views = /d' -e 's/^batch_size = .*/batch_size = 64/')
    sed "${rollout[@]}" -e 's/^epochs = .*/epochs = 1/' \
        -e 's/^validation_instances = .*/validation_instances = 64/' \
        -e "s/^instances_per_epoch = .*/instances_per_epoch = $instances/" \
        -e "s/^variant = .*/variant = \"$variant\"/" \
        configs/cpu-pomo-lowlr.toml > "$work/config.toml"
    rm -rf "$work/run"
    python3 - "$c2t" "$work" "$variant" "$kind" <<'PY'
import resource, subprocess, sys, time
c2t, work, variant, kind = sys.argv[1:]
started = time.monotonic()
subprocess.run([c2t, "train", "--config", f"{work}/config.toml", "--out", f"{work}/run",
                "--init", f"{work}/parent-{variant}.c2t"],
               check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
seconds = time.monotonic() - started
# ru_maxrss is in kilobytes on Linux: the largest resident set of any waited-for child.
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1e6
baseline = "greedy rollout (the paper's)" if kind == "rollout" else "shared (8 views)"
print(f"| {variant} | {baseline} | 64 | {peak:.2f} | {seconds:.0f} |")
PY
  done
done
