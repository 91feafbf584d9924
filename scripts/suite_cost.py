#!/usr/bin/env python3
"""Sums the per-test costs that `pytest --cost-out FILE` (tests/conftest.py) wrote: per test file
(wall, CPU = own + waited-for children), the top tests, and the totals.
Usage: scripts/suite_cost.py FILE [--top N]"""
from __future__ import annotations

import argparse
import collections
import json


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--top", type=int, default=30, help="how many of the costliest tests and files to list (default 30)")
    args = ap.parse_args()
    recs = [json.loads(line) for line in open(args.file) if line.strip()]
    files = collections.defaultdict(lambda: [0, 0.0, 0.0])
    for r in recs:
        f = files[r["file"]]
        f[0] += 1
        f[1] += r["wall"]
        f[2] += r["cpu"]
    print(f"{'file':<44} {'tests':>5} {'wall s':>8} {'cpu s':>8}")
    for name, (n, w, c) in sorted(files.items(), key=lambda kv: -kv[1][2])[:args.top]:
        print(f"{name:<44} {n:>5} {w:>8.1f} {c:>8.1f}")
    print(f"\n{'test':<100} {'wall s':>8} {'cpu s':>8}")
    for r in sorted(recs, key=lambda r: -r["cpu"])[:args.top]:
        print(f"{r['test'][:100]:<100} {r['wall']:>8.1f} {r['cpu']:>8.1f}")
    print(f"\ntotal: {len(recs)} tests, {sum(r['wall'] for r in recs):.1f} s wall summed over tests, "
          f"{sum(r['cpu'] for r in recs):.1f} s CPU (own + children)")


if __name__ == "__main__":
    main()
