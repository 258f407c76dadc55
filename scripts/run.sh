#!/usr/bin/env bash
# The main job, for now: the command line's generate -> solve -> validate -> eval round
# trip on the paper's T100U4 setting. (The web planner will take this place.)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
out="${C2T_OUT:-out}"

bash scripts/install-deps.sh
cargo build --release --locked -p c2t --bin c2t --features exact
c2t="$CARGO_TARGET_DIR/release/c2t"

"$c2t" generate --preset T100U4 --seed 126 --count 32 --out "$out/instances"
first="$out/instances/T100U4-mixed-126-0.json"
"$c2t" solve "$first" --solver greedy --out "$out/plan.json"
"$c2t" solve "$first" --solver greedy --trace --out "$out/trace.json"
"$c2t" validate "$first" "$out/plan.json"
for solver in greedy random; do
  "$c2t" eval "$out/instances" --solver "$solver"
done
echo "instances, plan and trace are in $out/"
