#!/usr/bin/env bash
# Two builds of `c2t` side by side on models/cpu-prior-c2t-ja (the index's C2T-JA until 2026-12-21):
#  1. the plans: every instance of seven families (20 to 60 each, seed 2026) solved greedily
#     by both builds, the plans compared byte for byte;
#  2. greedy decoding: `c2t eval --solver model` on 60 T200U6 instances (seed 3000) and 50
#     T100U4 (seed 2026), the builds in turn, REPEAT times;
#  3. training: one short epoch of the index C2T-JA's recipe (configs/cpu-prior.toml with 96
#     instances and 256 validation instances) from the index's C2T-JA, the builds in turn,
#     REPEAT times, with its seconds, validation ATCR and mean loss (same seed: what differs
#     between the builds' arithmetic shows there) and the peak resident memory (GNU time).
#
#   scripts/bench-decoding-side-by-side.sh OLD_C2T NEW_C2T [REPEAT]
set -euo pipefail
cd "$(dirname "$0")/.."
old="$1"
new="$2"
repeat="${3:-2}"
model=models/cpu-prior-c2t-ja/model.c2t
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

echo "== plans"
families=(T100U4 T200U6 "T100U4+deps=0" "T100U4+deps=1" "T100U4-long-chain+depth=7" "T120U4-convergent@2.0" T300U8)
same=0
differ=0
for family in "${families[@]}"; do
  dir="$work/plans/$family"
  "$old" generate --family "$family" --count 20 --seed 2026 --out "$dir" > /dev/null 2>&1
  for file in "$dir"/*.json; do
    if cmp -s <("$old" solve "$file" --solver model --model "$model" 2> /dev/null) \
      <("$new" solve "$file" --solver model --model "$model" 2> /dev/null); then
      same=$((same + 1))
    else
      differ=$((differ + 1))
      echo "differs: $family $(basename "$file")"
    fi
  done
done
echo "plans: $same the same, $differ different"

echo "== greedy decoding, seconds per instance"
"$old" generate --preset T200U6 --count 60 --seed 3000 --out "$work/t200" > /dev/null 2>&1
"$old" generate --preset T100U4 --count 50 --seed 2026 --out "$work/t100" > /dev/null 2>&1
for pass in $(seq "$repeat"); do
  for build in old new; do
    c2t="$old"
    [ "$build" = new ] && c2t="$new"
    for set in t200 t100; do
      echo "pass $pass $build $set: $("$c2t" eval "$work/$set" --solver model --model "$model" | grep -o 'ATCR [0-9.]*\|[0-9.]* s per instance' | tr '\n' ' ')"
    done
  done
done

echo "== one training epoch"
sed -e 's/^epochs = .*/epochs = 1/' -e 's/^instances_per_epoch = .*/instances_per_epoch = 96/' \
  -e 's/^validation_instances = .*/validation_instances = 256/' configs/cpu-prior.toml > "$work/config.toml"
for pass in $(seq "$repeat"); do
  for build in old new; do
    c2t="$old"
    [ "$build" = new ] && c2t="$new"
    out="$work/train-$build-$pass"
    /usr/bin/time -f "%M" -o "$work/peak" "$c2t" train --config "$work/config.toml" --out "$out" --init "$model" > /dev/null 2>&1
    python3 - "$out/metrics.jsonl" "$build" "$pass" "$(cat "$work/peak")" <<'PY'
import json, sys
m = json.loads(open(sys.argv[1]).readlines()[-1])
print(f"pass {sys.argv[3]} {sys.argv[2]}: {m['seconds']:.1f} s, validation ATCR {m['validation_atcr']!r}, "
      f"mean loss {m['mean_loss']!r}, peak {int(sys.argv[4]) / 1e6:.2f} GB")
PY
  done
done
