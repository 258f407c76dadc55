#!/usr/bin/env python3
"""Draws docs/generator-structures.png: one generated T120U4 instance per structure with
its dependencies and the greedy policy's routes. Needs Pillow (pip install pillow).

Usage: python3 scripts/plot-structures.py PATH/TO/c2t [OUT.png]
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image, ImageDraw

c2t = sys.argv[1]
out = sys.argv[2] if len(sys.argv) > 2 else "docs/generator-structures.png"
SIZE = 400
COLOURS = [(220, 50, 50), (50, 120, 220), (40, 160, 60), (200, 140, 0)]
STRUCTURES = ["mixed", "long-chain", "convergent", "divergent"]

image = Image.new("RGB", (SIZE * len(STRUCTURES), SIZE), "white")
draw = ImageDraw.Draw(image)
with tempfile.TemporaryDirectory() as scratch:
    for k, structure in enumerate(STRUCTURES):
        file = Path(scratch) / f"{structure}.json"
        generated = subprocess.run(
            [c2t, "generate", "--structure", structure, "--tasks", "120", "--uavs", "4", "--range", "2.0", "--seed", "3"],
            check=True, capture_output=True, text=True)
        file.write_text(generated.stdout)
        solved = subprocess.run([c2t, "solve", str(file), "--solver", "greedy"], check=True, capture_output=True, text=True)
        instance, plan = json.loads(generated.stdout), json.loads(solved.stdout)

        def at(p, left=k * SIZE):
            return (left + p[0] * SIZE, (1 - p[1]) * SIZE)

        points = [instance["base"]] + [t["pos"] for t in instance["tasks"]]
        for u, route in enumerate(plan["routes"]):
            draw.line([at(points[i]) for i in [0] + route + [0]], fill=COLOURS[u % len(COLOURS)], width=1)
        for a, b in instance["dependencies"]:
            draw.line([at(points[a]), at(points[b])], fill=(0, 0, 0), width=2)
        done = {task for route in plan["routes"] for task in route}
        for i, p in enumerate(points[1:], 1):
            x, y = at(p)
            colour = (0, 0, 0) if i in done else (170, 170, 170)
            draw.ellipse([x - 3, y - 3, x + 3, y + 3], outline=colour, fill=colour if i in done else (255, 255, 255))
        x, y = at(points[0])
        draw.rectangle([x - 6, y - 6, x + 6, y + 6], fill=(0, 0, 0))
        draw.text((k * SIZE + 5, 5), structure, fill=(0, 0, 0))
image.save(out)
print(f"wrote {out}")
