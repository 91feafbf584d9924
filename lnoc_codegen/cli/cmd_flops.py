"""lnoc flops: FLOPs per step and per block (section 2.4.4), math calls by name."""
from __future__ import annotations

from lnoc_codegen.cli.common import add_example, add_json, print_json
from lnoc_codegen.compose import compose
from lnoc_codegen.examples import load
from lnoc_codegen.flops import count_program


def register(sub) -> None:
    p = sub.add_parser("flops", help="count FLOPs per step of the generated code")
    add_example(p)
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    counts = count_program(compose(load(args.example, seed=args.seed)))
    if args.json:
        print_json(counts)
        return 0
    print(f"FLOPs per step of {args.example} (one +, -, * or / = one FLOP; math calls listed apart)")
    for block, n in counts["blocks"].items():
        print(f"  {block:<16}{n:>8}")
    print(f"  {'total':<16}{counts['total']:>8}")
    calls = ", ".join(f"{k} x{v}" for k, v in counts["functions"].items()) or "none"
    print(f"  math calls: {calls}; comparisons: {counts['comparisons']}")
    return 0
