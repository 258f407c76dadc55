"""What the scripts that drive the c2t binary share: finding it, and generating a family's
instances with it, so that they agree on where the binary is and on which instances a
family and seed mean."""

import os
import subprocess
import sys
from pathlib import Path


def binary():
    """The c2t binary: $C2T, or the release build under $CARGO_TARGET_DIR (by default
    ~/.cache/c2t/target, where the README's commands build it)."""
    target = os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/c2t/target"))
    c2t = os.environ.get("C2T", os.path.join(target, "release", "c2t"))
    if not os.access(c2t, os.X_OK):
        sys.exit(f"no c2t binary at {c2t}: build it (cargo build --release -p c2t-cli --features exact) or set C2T")
    return c2t


def generate(c2t, family, count, seed, folder):
    """Instances 0..count of `family` (a preset or T<m>U<n>[-<structure>][@<range>]) from
    `seed`, written to `folder`, as `c2t bench --family FAMILY --seed SEED` draws them;
    their paths, in order."""
    command = [c2t, "generate", "--family", family, "--count", str(count), "--seed", str(seed), "--out", str(folder)]
    out = subprocess.run(command, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"error: {' '.join(command)}: {out.stderr.strip()}")
    instances = sorted(Path(folder).glob("*.json"))
    if len(instances) != count:
        sys.exit(f"expected {count} instances in {folder}, found {len(instances)}")
    return instances
