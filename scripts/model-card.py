#!/usr/bin/env python3
"""Writes a model card (CARD.md) for a training run folder from its own files.

Usage: python3 scripts/model-card.py RUN_DIR BENCH_JSON "MACHINE" > RUN_DIR/CARD.md

RUN_DIR holds config.toml, metrics.jsonl and model.c2t as `c2t train` wrote them; BENCH_JSON
is the output of `scripts/bench-models.sh ... --json`-style `c2t bench --json`; the card
shows the rows for this model's label (the folder's name) and for the greedy heuristic.

       python3 scripts/model-card.py --held-out RUN_DIR BENCH_JSON

rewrites only the card's held-out section (its last) from BENCH_JSON, in place, keeping
everything above it as it is.
"""
import json
import sys
from pathlib import Path

def held_out(label, bench):
    """The card's held-out section, as text."""
    lines = ["## Held-out results\n"]
    lines.append(f"Greedy decoding, {bench['count']} instances per family generated from seed {bench['seed']} (training never")
    lines.append("draws from it), every plan checked by the validator; ATCR mean ± 95% CI and time per instance")
    lines.append("on the same machine, next to the greedy heuristic. Reproduce with")
    lines.append("`scripts/bench-models.sh models/" + label + " [other model folders]`.\n")
    lines.append("| Instance | Method | ATCR (%) | Time (s) | Gap (%) |")
    lines.append("|---|---|---|---|---|")
    last = None
    for row in bench["rows"]:
        if row["method"] not in (label, "greedy"):
            continue
        family = row["family"] if row["family"] != last else ""
        last = row["family"]
        atcr = f"{row['atcr']['mean']:.3f} ± {row['atcr']['ci95']:.3f}"
        lines.append(f"| {family} | {row['method']} | {atcr} | {row['seconds']['mean']:.5f} | {row['gap']:.2f} |")
    return "\n".join(lines) + "\n"


if sys.argv[1] == "--held-out":
    run, bench = Path(sys.argv[2]), json.loads(Path(sys.argv[3]).read_text())
    card = (run / "CARD.md").read_text()
    above = card[: card.index("## Held-out results\n")]
    (run / "CARD.md").write_text(above + held_out(run.name, bench))
    sys.exit(0)

run, bench_path, machine = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
label = run.name
config = (run / "config.toml").read_text()
history = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
bench = json.loads(bench_path.read_text())
seconds = sum(r["seconds"] for r in history)
instances = sum(r["instances"] for r in history)
updates = [r["epoch"] for r in history if r["baseline_updated"]]
final_baseline = history[-1]["validation_atcr"] if history[-1]["baseline_updated"] else history[-1]["baseline_validation_atcr"]

print(f"# Model card: {label}\n")
print(f"`model.c2t` is the baseline network at the end of the run: the last policy that a one-sided")
print(f"paired t-test (p < 0.05) on the validation set accepted as better than the one before.\n")
print("## Training\n")
print(f"- Machine and backend: {machine}.")
print(f"- Budget: {len(history)} epochs, {instances:,} training instances, {seconds / 3600:.2f} hours of training")
print(f"  (the sum of the epochs' wall times in `metrics.jsonl`).")
print(f"- Baseline updates after epochs {', '.join(map(str, updates)) or 'none'}; greedy validation ATCR of the")
print(f"  shipped baseline: {final_baseline:.3f}% (validation set: the run's own mix, seed-fixed).")
print(f"- Command: `c2t train --config CONFIG --out runs/{label}` (CONFIG: the file in `configs/` whose header names this model),")
print(f"  continued with `--resume` where a stretch was cut; `checkpoint.c2tckpt` resumes it.\n")
print("Configuration (`config.toml`, as saved by the run):\n")
print("```toml\n" + config.strip() + "\n```\n")
print("## Validation curve\n")
print("![Training curves](curves.svg)\n")
print("Under REINFORCE the train columns are the policy's sampled episodes and the greedy baseline's;")
print("under imitation they are the teacher's plans (the search) and the greedy heuristic's, where the search starts.\n")
print("| epoch | phase | train ATCR % | reference on train % | validation ATCR % | baseline validation % | p | baseline updated | grad norm | seconds |")
print("|---|---|---|---|---|---|---|---|---|---|")
for r in history:
    print(f"| {r['epoch']} | {r.get('phase', 'reinforce')} | {r['train_atcr']:.2f} | {r['baseline_train_atcr']:.2f} | {r['validation_atcr']:.2f} | {r['baseline_validation_atcr']:.2f} | {r['p_value']:.4f} | {'yes' if r['baseline_updated'] else ''} | {r['mean_grad_norm']:.2f} | {r['seconds']:.0f} |")
print()
print(held_out(label, bench), end="")
