#!/usr/bin/env python3
"""How often a model sends UAVs straight home: for each instance of a generated family, the
UAVs whose first pick (round 1) is the base, so that they do no task at all, and how many
rounds the episode lasts. A diagnostic for models whose decoder normalizes each round with
statistics measured on other instances (calibration by round; models/README.md).

    scripts/first-round-returns.py MODEL FAMILY [--count N] [--seed S] [--radius R]

MODEL is a .c2t file, FAMILY a family as `c2t bench --family` names it, such as T200U6.
It drives the c2t binary ($C2T, or the release build under $CARGO_TARGET_DIR, by default
~/.cache/c2t/target): `c2t generate`, then `c2t solve --solver model --trace` per instance.
"""

import argparse
import json
import os
import subprocess
import tempfile

import c2tcli


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("model")
    parser.add_argument("family", help="a family as c2t bench names it, for instance T200U6")
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--radius", type=float, help="perception radius (partial observability)")
    args = parser.parse_args()
    c2t = c2tcli.binary()

    with tempfile.TemporaryDirectory() as folder:
        run = lambda *command: subprocess.run([c2t, *command], check=True, capture_output=True, text=True)
        instances = c2tcli.generate(c2t, args.family, args.count, args.seed, folder)
        affected, returned, rounds = 0, 0, []
        for instance in instances:
            solve = ["solve", str(instance), "--solver", "model", "--model", args.model, "--trace", "--out", "-"]
            if args.radius is not None:
                solve += ["--perception-radius", str(args.radius)]
            trace = json.loads(run(*solve).stdout)
            home = sum(1 for _, node in trace["rounds"][0]["assignments"] if node == 0)
            affected += home > 0
            returned += home
            rounds.append(len(trace["rounds"]))
    radius = f", perception radius {args.radius}" if args.radius is not None else ""
    print(
        f"{args.family}{radius}, {args.count} instances from seed {args.seed}, {os.path.basename(os.path.dirname(os.path.abspath(args.model)))}: "
        f"{affected} with a UAV sent home in round 1 ({returned} such UAVs in all); "
        f"episodes of {min(rounds)} to {max(rounds)} rounds"
    )


if __name__ == "__main__":
    main()
