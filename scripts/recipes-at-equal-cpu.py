#!/usr/bin/env python3
"""The best validation ATCR each training path had reached by a given CPU time, from the
committed metrics of its stages (docs/TRAINING.md, *Recipes at equal CPU time*).

Usage: python3 scripts/recipes-at-equal-cpu.py        (prints a Markdown table)

Every path starts from the same 100,000 labelled plans (stage 10, about 1.9 CPU-hours, not
counted here) and every stage of them used seed 148, so they share one validation set (a
stage with another seed, such as stage 16's 149, validates on another set and cannot be a
row here). A stage's
CPU time is its epochs' wall-clock seconds times its two workers, so epochs that shared the
cores with other work count more than they cost.
"""
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Each path: its stages in order, as (stage, metrics file, epochs of it the path used).
PATHS = [
    ("labelled imitation (stage 14, 11 epochs), then REINFORCE (stage 15)", [
        ("14", "models/experiments/labels-long-c2t-ja.metrics.jsonl", 11),
        ("15", "models/cpu-labels-long-rl-c2t-ja/metrics.jsonl", None),
    ]),
    ("masked glimpse: labelled imitation (stage 20, 8 epochs), then REINFORCE (stage 21)", [
        ("20", "models/experiments/labels-glimpse-c2t-ja.metrics.jsonl", 8),
        ("21", "models/cpu-glimpse-rl-c2t-ja/metrics.jsonl", None),
    ]),
    ("masked glimpse: labelled imitation (stage 20, 8 epochs), own states (stage 22, 14 epochs), then REINFORCE (stage 23, 30 epochs)", [
        ("20", "models/experiments/labels-glimpse-c2t-ja.metrics.jsonl", 8),
        ("22", "models/experiments/glimpse-dagger-c2t-ja.metrics.jsonl", 14),
        ("23", "models/cpu-glimpse-dagger-rl-c2t-ja/metrics.jsonl", 30),
    ]),
]

BUDGETS = [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5]


def curve(stages):
    """(cumulative CPU-hours, validation ATCR) after each epoch of the path."""
    hours, points = 0.0, []
    for _, path, epochs in stages:
        rows = [json.loads(line) for line in open(ROOT / path)]
        for row in rows[:epochs]:
            hours += 2 * row["seconds"] / 3600
            points.append((hours, row["validation_atcr"]))
    return points


def main():
    print("| path | " + " | ".join(f"{b:g} h" for b in BUDGETS) + " | in all |")
    print("|---" * (len(BUDGETS) + 2) + "|")
    for name, stages in PATHS:
        points = curve(stages)
        cells = []
        for budget in BUDGETS:
            reached = [v for h, v in points if h <= budget]
            cells.append(f"{max(reached):.2f}" if reached and points[-1][0] >= budget else "")
        total, best = points[-1][0], max(v for _, v in points)
        print(f"| {name} | " + " | ".join(cells) + f" | {best:.2f} in {total:.2f} h |")


if __name__ == "__main__":
    main()
