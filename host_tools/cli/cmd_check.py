"""lnoc check: the design-time checks (poles, sampling, differentiator bound) and the board's budget
(the step and its I/O in the period, the worst case)."""
from __future__ import annotations

from host_tools.cli.common import add_example, add_json, budget_lines, load_model, print_json
from lnoc_codegen import tick
from lnoc_codegen.model import LnocModel


def register(sub) -> None:
    p = sub.add_parser("check", help="validate a model and print its design-time poles, warnings and cycle budget")
    add_example(p)
    p.add_argument("--design", action="store_true",
                   help="also choose T, C and the learning gains for the sampled loop (host_tools/sil/sampled_design.py) "
                        "and run the model and the designed model side by side")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.api import check_budget
    from lnoc_codegen import api

    model = load_model(args)
    budget = None
    if isinstance(model, LnocModel):
        tick.plan(model.h)   # an h the board's control tick cannot make: one line, exit 2
        budget = check_budget(model)
    rep = api.check(model)
    if args.design:
        from host_tools.sil.sampled_design import design, format_design

        d = design(args.example, seed=args.seed, sets=args.sets)
        if args.json:
            print_json({**rep.to_dict(), "budget": budget, "design": d})
        else:
            print(format_design(d))
        return 0 if rep.ok else 1
    if args.json:
        print_json({**rep.to_dict(), "budget": budget})
    else:
        print(f"design check of {args.example} ({model.name}):")
        print(rep.text())
        if budget is not None:
            print(f"budget on the ATmega328P at 16 MHz ({budget['tick']}):")
            print("\n".join(budget_lines(budget)))
            if not budget["fits"]:
                print(f"  DOES NOT FIT: lnoc build refuses it ({budget['share']:.0%} of the period)")
            for note in budget["notes"]:
                print(f"  NOTE: {note}")
    return 0 if rep.ok else 1
