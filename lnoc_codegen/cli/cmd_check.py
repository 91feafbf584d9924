"""lnoc check: the design-time checks (poles, sampling, differentiator bound)."""
from __future__ import annotations

from lnoc_codegen.cli.common import add_example, add_json, print_json
from lnoc_codegen.design import check
from lnoc_codegen.examples import load
from lnoc_codegen.validate import validate


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a model and print its design-time poles and warnings")
    add_example(p)
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    model = load(args.example, seed=args.seed)
    validate(model)
    rep = check(model)
    if args.json:
        print_json(rep.to_dict())
    else:
        print(f"design check of {args.example}:")
        print(rep.text())
    return 0 if rep.ok else 1
