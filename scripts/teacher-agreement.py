#!/usr/bin/env python3
"""How much two plans of the imitation teacher agree on one instance: the search run twice
with different seeds (the labelled set's setting: `--iterations` from the greedy heuristic's
plan), on a family's instances. For each instance it compares the two plans' first rounds
(the sets of tasks the team starts with), the tasks they complete, and their legs (ordered
pairs of consecutive tasks on one route), each as a Jaccard index, and prints the means
with the two runs' mean ATCR. Near-equal scores with little in common say that the teacher's
plan is one of many equally good ones, and that a student imitating one plan per instance is
taught each decision with the noise of that choice.

    scripts/teacher-agreement.py [--family T100U4] [--count 100] [--seed 2026]
                                 [--iterations 200] [--seeds 1 2]
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import c2tcli  # noqa: E402


def jaccard(a, b):
    return len(a & b) / len(a | b) if a | b else 1.0


def trace(c2t, instance, iterations, seed):
    command = [c2t, "solve", str(instance), "--solver", "search", "--iterations", str(iterations),
               "--seed", str(seed), "--trace"]
    out = subprocess.run(command, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: {' '.join(command)}: {out.stderr.strip()}")
    return json.loads(out.stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--family", default="T100U4")
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--iterations", type=int, default=200)
    parser.add_argument("--seeds", type=int, nargs=2, default=[1, 2])
    args = parser.parse_args()
    c2t = c2tcli.binary()
    first, done, legs, rewards = [], [], [], [[], []]
    with tempfile.TemporaryDirectory() as folder:
        for instance in c2tcli.generate(c2t, args.family, args.count, args.seed, folder):
            a, b = (trace(c2t, instance, args.iterations, seed) for seed in args.seeds)
            first.append(jaccard(*({task for _, task in t["rounds"][0]["assignments"]} for t in (a, b))))
            done.append(jaccard(*({task for route in t["plan"]["routes"] for task in route} for t in (a, b))))
            legs.append(jaccard(*({(r[i], r[i + 1]) for r in t["plan"]["routes"] for i in range(len(r) - 1)}
                                  for t in (a, b))))
            for side, t in zip(rewards, (a, b)):
                side.append(t["reward"])
    mean = lambda values: sum(values) / len(values)  # noqa: E731
    n = len(first)
    print(f"{args.family}, {n} instances from seed {args.seed}, the search with {args.iterations} iterations, "
          f"seeds {args.seeds[0]} and {args.seeds[1]}")
    print(f"ATCR {mean(rewards[0]):.2f} and {mean(rewards[1]):.2f}")
    print(f"first round's tasks in common (Jaccard) {mean(first):.2f}, the same set on "
          f"{sum(1 for x in first if x == 1.0)} of {n}")
    print(f"tasks completed in common {mean(done):.2f}; legs in common {mean(legs):.2f}")


if __name__ == "__main__":
    main()
