"""lnoc check: the design-time checks (poles, sampling, differentiator bound, cycle budget)."""
from __future__ import annotations

from host_tools.cli.common import add_example, add_json, load_model, print_json
from lnoc_codegen import tick
from lnoc_codegen.model import LnocModel


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a model and print its design-time poles and warnings")
    add_example(p)
    p.add_argument("--design", action="store_true",
                   help="also choose T, C and the learning gains for the sampled loop (host_tools/sil/sampled_design.py) "
                        "and run the model and the designed model side by side")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from lnoc_codegen import api

    model = load_model(args)
    if isinstance(model, LnocModel):
        tick.plan(model.h)   # an h the board's control tick cannot make: one line, exit 2
    rep = api.check(model)
    if args.design:
        from host_tools.sil.sampled_design import design, format_design

        d = design(args.example, seed=args.seed, sets=args.sets)
        if args.json:
            print_json({**rep.to_dict(), "design": d})
        else:
            print(format_design(d))
        return 0 if rep.ok else 1
    if args.json:
        print_json(rep.to_dict())
    else:
        print(f"design check of {args.example} ({model.name}):")
        print(rep.text())
    return 0 if rep.ok else 1
