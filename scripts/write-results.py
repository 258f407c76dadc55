#!/usr/bin/env python3
"""Writes the measured tables of docs/RESULTS.md from the suites' JSON in docs/results/.

Usage: python3 scripts/write-results.py docs/results > docs/results/tables.md

Each table is in the paper's layout (ATCR mean ± 95% CI, time per instance, gap to the best
method of the family, the best in bold), with the run's instance count, seed and machine.
"""
import json
import sys
from pathlib import Path


def table(data, first_column="Instance"):
    machine = data["machine"]
    lines = [
        f"{data['count']} instances per family from seed {data['seed']}; {machine['cpu']}, {machine['threads']} threads, "
        f"backend {machine['backend']}.",
        "",
        f"| {first_column} | Method | ATCR (%) | Time (s) | Gap (%) |",
        "|---|---|---|---|---|",
    ]
    last = None
    for row in data["rows"]:
        family = "" if row["family"] == last else row["family"]
        last = row["family"]
        if row.get("failed"):
            lines.append(f"| {family} | {row['method']} | — ({row['failed']}) | — | — |")
            continue
        atcr = f"{row['atcr']['mean']:.3f} ± {row['atcr']['ci95']:.3f}"
        if row["gap"] == 0:
            atcr = f"**{atcr}**"
        lines.append(f"| {family} | {row['method']} | {atcr} | {row['seconds']['mean']:.4f} | {row['gap']:.2f} |")
    return "\n".join(lines)


results = Path(sys.argv[1])
for name in ["scale", "structures", "observability"]:
    path = results / f"{name}.json"
    if path.exists():
        print(f"### Suite `{name}`\n")
        print(table(json.loads(path.read_text())))
        print()
