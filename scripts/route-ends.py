#!/usr/bin/env python3
"""How each model's greedy routes end on a family's instances. A UAV cannot wait (every UAV
still flying moves to a node each round, docs/FORMAT.md), so when no task is available to it
it goes home. For each model this prints the mean ATCR and, over all routes: the returns
that left a task the UAV could still have done (available, its prerequisites done in earlier
rounds, reachable and back within the range left) and that no UAV does, and the returns with
at least `--slack` of range left on instances that end with tasks undone. Few of the first
and many of the second say that the tasks lost are lost to prerequisites done too late, not
to UAVs turning home early.

    scripts/route-ends.py --family "T100U4@3.0" NAME=MODEL.c2t [NAME=MODEL.c2t ...]
                          [--count 100] [--seed 2026] [--slack 0.3]
"""
import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import c2tcli  # noqa: E402


def route_ends(instance, plan, slack):
    """(returns leaving a feasible task no UAV does, returns with `slack` range left on an
    instance that ends with tasks undone) for one plan."""
    base = instance["base"]
    pos = [None] + [t["pos"] for t in instance["tasks"]]
    prerequisites = {}
    for a, b in instance.get("dependencies", []):
        prerequisites.setdefault(b, []).append(a)
    done_in = {task: p + 1 for route in plan["routes"] for p, task in enumerate(route)}
    never = [t for t in range(1, len(pos)) if t not in done_in]
    left_feasible = with_range_left = 0
    for uav, route in zip(instance["uavs"], plan["routes"]):
        home_round = len(route) + 1
        points = [base] + [pos[t] for t in route]
        left = uav["range"] - sum(math.dist(a, b) for a, b in zip(points, points[1:]))
        here = points[-1]
        feasible = [
            t for t in never
            if all(done_in.get(a, math.inf) < home_round for a in prerequisites.get(t, []))
            and math.dist(here, pos[t]) + math.dist(pos[t], base) <= left + 1e-9
        ]
        left_feasible += bool(feasible)
        with_range_left += bool(never) and left >= slack
    return left_feasible, with_range_left


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", required=True)
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--slack", type=float, default=0.3)
    parser.add_argument("models", nargs="+", metavar="NAME=MODEL.c2t")
    args = parser.parse_args()
    models = [m.split("=", 1) for m in args.models]
    if any(len(m) != 2 for m in models):
        sys.exit("error: each model is NAME=MODEL.c2t")
    c2t = c2tcli.binary()
    with tempfile.TemporaryDirectory() as folder:
        instances = list(c2tcli.generate(c2t, args.family, args.count, args.seed, folder))
        for name, model in models:
            atcr, left_feasible, with_range_left, routes = 0.0, 0, 0, 0
            for path in instances:
                command = [c2t, "solve", str(path), "--solver", "model", "--model", model, "--trace"]
                out = subprocess.run(command, capture_output=True, text=True)
                if out.returncode != 0:
                    sys.exit(f"error: {' '.join(command)}: {out.stderr.strip()}")
                trace, instance = json.loads(out.stdout), json.loads(Path(path).read_text())
                atcr += 100 * trace["reward"] / sum(t["reward"] for t in instance["tasks"])
                a, b = route_ends(instance, trace["plan"], args.slack)
                left_feasible, with_range_left, routes = left_feasible + a, with_range_left + b, routes + len(instance["uavs"])
            print(f"{args.family} {name}: ATCR {atcr / len(instances):.2f}; of {routes} routes, {left_feasible} went home "
                  f"leaving a feasible task no UAV does, {with_range_left} with {args.slack} of range left on an "
                  f"instance that ends with tasks undone")


if __name__ == "__main__":
    main()
