#!/usr/bin/env python3
"""Plots the suites' JSON (`c2t bench --suite ... --json`) as SVG line charts for docs/RESULTS.md.

Usage: python3 scripts/plot-results.py RESULTS_DIR OUT_DIR

Reads RESULTS_DIR/{scale,observability}.json where present and writes
OUT_DIR/scale-atcr.svg (ATCR against size, per method), OUT_DIR/scale-time.svg (time per
instance against size, log scale) and OUT_DIR/observability.svg (ATCR against perception
radius). Standard library only.
"""
import json
import math
import sys
from pathlib import Path

COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#7f7f7f"]


def chart(title, x_label, y_label, series, x_ticks, log_y=False):
    """series: [(name, [(x, y, ci)])]; x_ticks: [(x, label)]."""
    width, height, left, right, top, bottom = 760, 420, 70, 220, 40, 60
    points = [p for _, ps in series for p in ps if p[1] is not None and (not log_y or p[1] > 0)]
    if not points:
        return None
    xs = [x for x, _ in x_ticks]
    x0, x1 = min(xs), max(xs)
    if x0 == x1:
        x1 = x0 + 1
    ys = [math.log10(p[1]) if log_y else p[1] for p in points]
    lows = [math.log10(p[1]) if log_y else p[1] - p[2] for p in points]
    highs = [math.log10(p[1]) if log_y else p[1] + p[2] for p in points]
    y0, y1 = min(lows + ys), max(highs + ys)
    if log_y:
        y0, y1 = math.floor(y0), math.ceil(y1)
    else:
        y0, y1 = max(0.0, math.floor(y0 / 10) * 10), min(100.0, math.ceil(y1 / 10) * 10)
    if y0 == y1:
        y1 = y0 + 1
    sx = lambda x: left + (x - x0) / (x1 - x0) * (width - left - right)
    sy = lambda y: height - bottom - ((math.log10(y) if log_y else y) - y0) / (y1 - y0) * (height - top - bottom)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif" font-size="12">',
           f'<rect width="{width}" height="{height}" fill="white"/>',
           f'<text x="{width / 2 - right / 2}" y="22" text-anchor="middle" font-size="15">{title}</text>',
           f'<text x="{(left + width - right) / 2}" y="{height - 15}" text-anchor="middle">{x_label}</text>',
           f'<text x="18" y="{(top + height - bottom) / 2}" text-anchor="middle" transform="rotate(-90 18 {(top + height - bottom) / 2})">{y_label}</text>']
    ticks = [10 ** k for k in range(int(y0), int(y1) + 1)] if log_y else [y0 + k * (y1 - y0) / 5 for k in range(6)]
    for t in ticks:
        y = sy(t)
        out.append(f'<line x1="{left}" x2="{width - right}" y1="{y:.1f}" y2="{y:.1f}" stroke="#eee"/>')
        label = (f"{t:g}" if t >= 0.01 else f"{t:.0e}") if log_y else f"{t:.0f}"
        out.append(f'<text x="{left - 6}" y="{y + 4:.1f}" text-anchor="end">{label}</text>')
    for x, label in x_ticks:
        out.append(f'<text x="{sx(x):.1f}" y="{height - bottom + 18}" text-anchor="middle">{label}</text>')
    out.append(f'<rect x="{left}" y="{top}" width="{width - left - right}" height="{height - top - bottom}" fill="none" stroke="#999"/>')
    for k, (name, ps) in enumerate(series):
        colour = COLOURS[k % len(COLOURS)]
        ps = [p for p in ps if p[1] is not None and (not log_y or p[1] > 0)]
        if not ps:
            continue
        path = " ".join(f"{'M' if i == 0 else 'L'}{sx(x):.1f},{sy(y):.1f}" for i, (x, y, _) in enumerate(ps))
        out.append(f'<path d="{path}" fill="none" stroke="{colour}" stroke-width="2"/>')
        for x, y, ci in ps:
            if not log_y and ci > 0:
                out.append(f'<line x1="{sx(x):.1f}" x2="{sx(x):.1f}" y1="{sy(max(y0, y - ci)):.1f}" y2="{sy(min(y1, y + ci)):.1f}" stroke="{colour}"/>')
            out.append(f'<circle cx="{sx(x):.1f}" cy="{sy(y):.1f}" r="3" fill="{colour}"/>')
        ly = top + 16 * k + 8
        out.append(f'<line x1="{width - right + 12}" x2="{width - right + 32}" y1="{ly}" y2="{ly}" stroke="{colour}" stroke-width="2"/>')
        out.append(f'<text x="{width - right + 38}" y="{ly + 4}">{name}</text>')
    out.append("</svg>")
    return "\n".join(out)


def rows_by_method(data):
    methods = {}
    for row in data["rows"]:
        if row.get("failed"):
            continue
        methods.setdefault(row["method"], {})[row["family"]] = row
    return methods


def main():
    results, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    scale = results / "scale.json"
    if scale.exists():
        data = json.loads(scale.read_text())
        families = list(dict.fromkeys(r["family"] for r in data["rows"]))
        ticks = [(i, f) for i, f in enumerate(families)]
        methods = rows_by_method(data)
        atcr = [(m, [(i, fam[f]["atcr"]["mean"], fam[f]["atcr"]["ci95"]) for i, f in enumerate(families) if f in fam]) for m, fam in methods.items()]
        time = [(m, [(i, fam[f]["seconds"]["mean"], 0.0) for i, f in enumerate(families) if f in fam]) for m, fam in methods.items()]
        (out / "scale-atcr.svg").write_text(chart("ATCR against size (Mixed, range 1.8)", "instance family", "ATCR (%), mean and 95% CI", atcr, ticks))
        (out / "scale-time.svg").write_text(chart("Time per instance against size", "instance family", "seconds (log scale)", time, ticks, log_y=True))
    observability = results / "observability.json"
    if observability.exists():
        data = json.loads(observability.read_text())
        points = []
        for row in data["rows"]:
            if row.get("failed"):
                continue
            label = row["method"]
            radius = 0.6 if label.endswith("static") else float(label.rsplit(" ", 1)[1])
            points.append((radius, row["atcr"]["mean"], row["atcr"]["ci95"]))
        points.sort()
        ticks = [(r, "static" if r == 0.6 else f"{r:g}") for r, _, _ in points]
        (out / "observability.svg").write_text(chart("C2T-JA under partial observability (T150U6 Mixed)", "perception radius", "ATCR (%), mean and 95% CI", [("C2T-JA", points)], ticks))


main()
