#!/usr/bin/env bash
# Candidate models against the index's C2T-JA, greedy, paired instance by instance: the 12
# held-out families of scripts/bench-models.sh and the robustness suite's 16 (27 distinct:
# Mixed T100U4 is in both), 100 instances each from seed 2026, which training never draws,
# with the greedy heuristic beside them. Prints the bench JSON, then (on stderr) the means
# over the held-out and the robustness families, the robustness families on which each model
# is apart above the heuristic, and each family where a model is apart from the index.
#
#   scripts/bench-against-index.sh NAME=MODEL.c2t [NAME=MODEL.c2t ...] > result.json
#   (COUNT=N instances per family; JOBS=N threads; C2T=the binary)
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/c2t/target}"
c2t="${C2T:-$CARGO_TARGET_DIR/release/c2t}"
if [ $# -eq 0 ]; then
  echo "usage: scripts/bench-against-index.sh NAME=MODEL.c2t [NAME=MODEL.c2t ...]" >&2
  exit 2
fi
index=$(python3 -c "import json; print(next(m['file'] for m in json.load(open('models/index.json'))['models'] if m['id'] == 'c2t-ja'))")
families=()
source scripts/held-out-families.sh
# The robustness suite's families but its first (Mixed T100U4, already above), as the
# library lists them.
while read -r family; do families+=(--family "$family"); done < <(python3 -c "
import re
s = open('crate/src/bench.rs').read()
i = s.index('pub const ROBUSTNESS_FAMILIES'); j = s.index('];', i)
print('\n'.join(re.findall(r'\"([^\"]+)\"', s[i:j])[1:]))")
solvers=(--solver greedy --solver "index=model:$index")
for pair in "$@"; do
  case "$pair" in
    *=*) solvers+=(--solver "${pair%%=*}=model:${pair#*=}") ;;
    *) echo "bench-against-index: '$pair' is not NAME=MODEL.c2t" >&2; exit 2 ;;
  esac
done
out=$(mktemp)
trap 'rm -f "$out"' EXIT
"$c2t" bench "${families[@]}" "${solvers[@]}" --count "${COUNT:-100}" --seed 2026 --jobs "${JOBS:-1}" \
  --paired-against index --json > "$out"
cat "$out"
python3 - "$out" >&2 <<'PY'
import json, sys
from collections import Counter
d = json.load(open(sys.argv[1]))
families, methods = [], []
for r in d["rows"]:
    if r["family"] not in families: families.append(r["family"])
    if r["method"] not in methods: methods.append(r["method"])
atcr = {(r["family"], r["method"]): r["atcr"] for r in d["rows"]}
held, robust = families[:12], ["T100U4"] + families[12:]
def mean(fs, m): return sum(atcr[(f, m)]["mean"] for f in fs) / len(fs)
def apart_above(f, m, other):
    a, b = atcr[(f, m)], atcr[(f, other)]
    return a["mean"] - a["ci95"] > b["mean"] + b["ci95"]
for m in methods:
    line = f"{m}: held-out mean {mean(held, m):.2f}, robustness mean {mean(robust, m):.2f}, Mixed T100U4 {atcr[('T100U4', m)]['mean']:.2f}"
    if m != "greedy":
        missed = [f for f in robust if not apart_above(f, m, "greedy")]
        line += f", apart above the heuristic on {len(robust) - len(missed)}/{len(robust)} robustness families"
        line += f" (not: {', '.join(missed)})" if missed else ""
    print(line)
counts = Counter()
for p in d["paired"]:
    if p["method"] == "greedy": continue
    diff = p["difference"]
    side = "ahead" if diff["mean"] - diff["ci95"] > 0 else "behind" if diff["mean"] + diff["ci95"] < 0 else "level"
    counts[(p["method"], side)] += 1
    if side != "level":
        print(f"  {p['method']} {'ahead of' if side == 'ahead' else 'behind'} the index on {p['family']}: {diff['mean']:+.2f} ± {diff['ci95']:.2f}")
for m in methods[2:]:
    print(f"{m} against the index: ahead on {counts[(m, 'ahead')]}, level on {counts[(m, 'level')]}, behind on {counts[(m, 'behind')]} of {len(families)}")
PY
