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


def wide_table(data, reference="greedy heuristic", model="C2T-JA"):
    """Families as rows, methods as columns (ATCR mean ± 95% CI, the best of each row in
    bold), and whether `model` is above `reference` with the intervals apart."""
    machine = data["machine"]
    methods = []
    for row in data["rows"]:
        if row["method"] not in methods:
            methods.append(row["method"])
    families = {}
    for row in data["rows"]:
        families.setdefault(row["family"], {})[row["method"]] = row
    lines = [
        f"{data['count']} instances per family from seed {data['seed']}; {machine['cpu']}, {machine['threads']} threads, "
        f"backend {machine['backend']}. The last column: {model} minus the {reference}, and whether their "
        "intervals are apart.",
        "",
        "| family | " + " | ".join(methods) + f" | {model} − {reference} |",
        "|---|" + "---|" * (len(methods) + 1),
    ]
    for family, rows in families.items():
        cells = []
        for method in methods:
            row = rows.get(method)
            if row is None or row.get("failed"):
                cells.append("—")
                continue
            cell = f"{row['atcr']['mean']:.2f} ± {row['atcr']['ci95']:.2f}"
            cells.append(f"**{cell}**" if row["gap"] == 0 else cell)
        a, b = rows.get(model), rows.get(reference)
        if a and b and not a.get("failed") and not b.get("failed"):
            diff = a["atcr"]["mean"] - b["atcr"]["mean"]
            apart = abs(diff) > a["atcr"]["ci95"] + b["atcr"]["ci95"]
            verdict = ("above" if diff > 0 else "below") + (", apart" if apart else ", overlapping")
            cells.append(f"{diff:+.2f} ({verdict})")
        else:
            cells.append("—")
        lines.append(f"| `{family}` | " + " | ".join(cells) + " |")
    return "\n".join(lines)


results = Path(sys.argv[1])
for name in ["scale", "structures", "observability"]:
    path = results / f"{name}.json"
    if path.exists():
        print(f"### Suite `{name}`\n")
        print(table(json.loads(path.read_text())))
        print()
path = results / "robustness.json"
if path.exists():
    print("### Suite `robustness`\n")
    print(wide_table(json.loads(path.read_text())))
    print()
