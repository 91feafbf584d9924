"""lnoc check: the design-time checks (poles, sampling, differentiator bound) and the board's budget
(the step and its I/O in the period, the worst case)."""
from __future__ import annotations

from host_tools.cli.common import add_example, add_json, budget_lines, load_model, print_json
from lnoc_codegen import budget as cycle_budget
from lnoc_codegen import tick
from lnoc_codegen.compose import programs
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
    progs = programs(model)
    rep = api.check(model, progs)
    steps = [step_estimate(prog) for prog in progs]
    if args.design:
        from host_tools.sil.sampled_design import design, format_design

        d = design(args.example, seed=args.seed, sets=args.sets)
        if args.json:
            print_json({**rep.to_dict(), "budget": budget, "design": d})
        else:
            print(format_design(d))
        return 0 if rep.ok else 1
    if args.json:
        print_json({**rep.to_dict(), "budget": budget, "step_estimates": steps})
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
        else:
            print("\n".join(unmapped_lines(model, steps)))
    return 0 if rep.ok else 1


def step_estimate(prog) -> dict:
    """The estimated cycles of one controller's step against its period (lnoc_codegen.budget)."""
    est = cycle_budget.estimate_cycles(prog)
    name = est["costliest"]
    return {"controller": prog.name, "cycles_estimate": int(est["step"]), "period_cycles": est["period_cycles"],
            "share": round(est["load"], 4), "h_seconds": float(prog.h),
            "costliest_block": {"name": name, "cycles": est["blocks"][name]} if name else None}


def unmapped_lines(model, steps: list[dict]) -> list[str]:
    """The step's estimate when there is no board budget: a SystemModel (one board per controller)
    or a model without an I/O map the firmware takes, whose I/O cannot be counted."""
    why = ("a consensus or manipulator model, whose boards lnoc pil runs" if not isinstance(model, LnocModel)
           else "no I/O map the firmware takes; lnoc build names the field")
    lines = [f"cycles on the ATmega328P at 16 MHz (the step only; the I/O is not counted: {why}):"]
    width = max(len(s["controller"]) for s in steps) if len(steps) > 1 else 0
    for s in steps:
        cb = s["costliest_block"]
        who = f"{s['controller']:<{width}} " if width else ""
        lines.append(f"  step  {who}{s['cycles_estimate']:9,d} / {s['period_cycles']:,} cycles ({s['share']:.0%} of "
                     f"the period at h = {s['h_seconds']:g} s, estimated"
                     + (f"; costliest {cb['name']} {cb['cycles']:,}" if cb else "") + ")")
    return lines
