"""`lnoc fuzz`: the firmware's wire code (COBS, CRC, frame assembly, the parameter frame, the
boards' network frames, the telemetry packer) fuzzed on the host with libFuzzer under
AddressSanitizer and UndefinedBehaviorSanitizer (host_tools/fuzz, docs/telemetry.md)."""
from __future__ import annotations

import dataclasses
import pathlib
import sys

from host_tools.cli.common import add_json, non_negative_int, positive, print_json

DEFAULT_RUNS = 1_000_000


def register(subparsers) -> None:
    from host_tools.fuzz.build import TARGETS

    p = subparsers.add_parser(
        "fuzz", help="fuzz the firmware's receive and frame code under ASan + UBSan (libFuzzer)",
        description="Build each fuzz target with clang (-fsanitize=fuzzer,address,undefined) and run it for --runs "
                    "inputs from --seed.  Prints, per target, the inputs run, crashes and sanitizer reports, and what "
                    "the inputs reached.  Exit 1 when any target crashed or a sanitizer reported.  Targets: "
                    + "; ".join(f"{t.name} ({t.what})" for t in TARGETS) + ".")
    p.add_argument("--runs", type=positive(int), default=DEFAULT_RUNS,
                   help=f"inputs per target, an integer > 0 (default {DEFAULT_RUNS:,})")
    p.add_argument("--seed", type=non_negative_int, default=1, help="libFuzzer's seed, 0 <= S < 2^31 (default 1)")
    p.add_argument("--target", dest="targets", action="append", default=None, metavar="NAME",
                   help="fuzz only this target (repeatable; default all)")
    p.add_argument("--work", type=pathlib.Path, default=pathlib.Path("build/fuzz"),
                   help="binaries, corpora, logs and crash inputs (default build/fuzz)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.fuzz.build import TARGETS
    from host_tools.fuzz.run import fuzz

    targets = args.targets or [t.name for t in TARGETS]
    results = fuzz(targets, args.runs, args.seed, args.work, progress=lambda m: print(m, file=sys.stderr))
    bad = [r for r in results if not r.ok]
    if args.json:
        print_json({"runs": args.runs, "seed": args.seed, "targets": [dataclasses.asdict(r) for r in results],
                    "inputs": sum(r.inputs for r in results), "crashes": sum(r.crashes for r in results),
                    "sanitizer_reports": sum(r.sanitizer_reports for r in results), "ok": not bad})
    else:
        print(f"lnoc fuzz: libFuzzer + AddressSanitizer + UndefinedBehaviorSanitizer, seed {args.seed}")
        print(f"  {'target':<24}{'inputs':>12}{'crashes':>9}{'sanitizer reports':>19}  reached")
        for r in results:
            reached = " ".join(f"{k}={v}" for k, v in r.reached.items())
            print(f"  {r.target:<24}{r.inputs:>12,}{r.crashes:>9}{r.sanitizer_reports:>19}  {reached}")
        print(f"  {'total':<24}{sum(r.inputs for r in results):>12,}{sum(r.crashes for r in results):>9}"
              f"{sum(r.sanitizer_reports for r in results):>19}")
        for r in bad:
            print(f"  {r.target}: {r.first_report or f'exit {r.exit_code}'}; input kept in {r.artifact}")
    return 1 if bad else 0
