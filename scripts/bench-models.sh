#!/usr/bin/env bash
# The held-out evaluation in the model cards: greedy decoding of each model next to the
# greedy heuristic, on T80U4, T100U4 and T120U4 of every structure (Mixed at range 1.8 for
# T80U4 and T100U4, as in the paper's scale tests; every other family at 2.0, as in its
# structure tests), 100 instances each from seed 2026, which training never draws.
#
#   scripts/bench-models.sh MODEL_DIR... > table.md     (JSON=1 for JSON; COUNT=N instances per family)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
c2t="${C2T:-$CARGO_TARGET_DIR/release/c2t}"
count="${COUNT:-100}"
families=()
source scripts/held-out-families.sh
solvers=(--solver greedy)
for dir in "$@"; do
  solvers+=(--solver "$(basename "$dir")=model:$dir/model.c2t")
done
"$c2t" bench "${families[@]}" "${solvers[@]}" --count "$count" --seed 2026 ${JSON:+--json}
