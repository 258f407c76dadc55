#!/usr/bin/env python3
"""The paired difference of two solvers' ATCR on the same generated instances: the mean of
A's ATCR minus B's over the instances, with its 95% confidence interval (Student's t), and
on how many instances A is ahead, level and behind. Two methods scored on the same
instances share much of their spread, so the paired interval is narrower than the two
unpaired ones `c2t bench` prints and tells whether a gap between them is more than noise.

    scripts/paired-difference.py FAMILY A B [--count N] [--seed S]

FAMILY is a family as `c2t bench --family` names it, a preset such as T100U4 (Mixed at
range 1.8) or T<m>U<n>[-<structure>][@<range>] such as T120U4-long-chain@2.0, and the
instances are those bench draws for it: instances 0..N of the seed. A and B are `greedy`
or a model file (`.c2t`), decoded greedily. It drives the c2t binary ($C2T, or the
release build under $CARGO_TARGET_DIR, by default ~/.cache/c2t/target): `c2t generate`,
then `c2t solve` and `c2t validate` per instance and solver, so that each ATCR is the
validator's and an invalid plan is an error.
"""

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import c2tcli

# Two-sided 95% quantiles of Student's t by degrees of freedom; beyond the table, the
# normal quantile is within 0.01 of it.
T_QUANTILES = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
               9: 2.262, 10: 2.228, 15: 2.131, 20: 2.086, 30: 2.042, 40: 2.021, 60: 2.000,
               99: 1.984, 120: 1.980}


def t_quantile(df):
    """The table's quantile for the largest tabulated df not above `df` (conservative)."""
    return T_QUANTILES[max(k for k in T_QUANTILES if k <= df)] if df < 121 else 1.96


def solver_args(spec):
    if spec == "greedy":
        return ["--solver", "greedy"]
    if not Path(spec).is_file():
        sys.exit(f"error: solver {spec!r} is neither `greedy` nor a model file")
    return ["--solver", "model", "--model", spec]


def label(spec):
    """A solver's name in the output: a model by its folder, as in `models/NAME/model.c2t`."""
    path = Path(spec)
    return spec if spec == "greedy" else path.parent.name if path.name == "model.c2t" else path.stem


def atcr(c2t, instance, args, folder):
    """The solver's ATCR on the instance, as the validator reports it (a plan with
    violations is an error)."""
    plan = Path(folder) / "plan.json"
    out = subprocess.run([c2t, "solve", str(instance), *args, "--out", str(plan)], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: c2t solve {instance} {' '.join(args)}: {out.stderr.strip()}")
    report = subprocess.run([c2t, "validate", str(instance), str(plan), "--json"], capture_output=True, text=True)
    if report.returncode != 0:
        sys.exit(f"error: c2t validate {instance}: {report.stderr.strip()}")
    report = json.loads(report.stdout)
    if report["violations"]:
        sys.exit(f"error: {' '.join(args)} returned an invalid plan for {instance}: {report['violations']}")
    return report["metrics"]["atcr"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("family", help="a family as c2t bench names it, for instance T100U4 or T120U4-long-chain@2.0")
    parser.add_argument("a", help="`greedy` or a .c2t model file")
    parser.add_argument("b", help="`greedy` or a .c2t model file")
    parser.add_argument("--count", type=int, default=100)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args()
    if args.count < 2:
        sys.exit("error: --count must be at least 2 for an interval")
    c2t = c2tcli.binary()
    a_args, b_args = solver_args(args.a), solver_args(args.b)
    with tempfile.TemporaryDirectory() as folder:
        instances = c2tcli.generate(c2t, args.family, args.count, args.seed, Path(folder) / "instances")
        diffs = [atcr(c2t, i, a_args, folder) - atcr(c2t, i, b_args, folder) for i in instances]
    n = len(diffs)
    mean = sum(diffs) / n
    sd = math.sqrt(sum((d - mean) ** 2 for d in diffs) / (n - 1))
    half = t_quantile(n - 1) * sd / math.sqrt(n)
    ahead, level = sum(d > 0 for d in diffs), sum(d == 0 for d in diffs)
    print(f"{args.family}, {n} instances from seed {args.seed}: {label(args.a)} - {label(args.b)} "
          f"= {mean:+.3f} ± {half:.3f} ATCR points (paired, 95%); ahead on {ahead}, level on {level}, "
          f"behind on {n - ahead - level}")


if __name__ == "__main__":
    main()
