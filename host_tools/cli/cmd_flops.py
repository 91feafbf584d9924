"""lnoc flops: FLOPs per step and per block (section 2.4.4), math calls by name."""
from __future__ import annotations

from host_tools.cli.common import add_example, add_json, load_model, print_json


def register(sub) -> None:
    p = sub.add_parser("flops", help="count FLOPs per step of the generated code")
    add_example(p)
    add_json(p)
    p.set_defaults(func=run)


def thesis_comparison(model, counts: dict) -> dict | None:
    """Side by side with a bound the thesis states (THESIS_FLOPS beside the model's builder)."""
    bound = getattr(model.source.module, "THESIS_FLOPS", None) if model.source is not None else None
    if bound is None:
        return None
    calls = counts["functions"]
    as_thesis = counts["total"] + sum(bound.get(f, 0) * n for f, n in calls.items())
    return {"thesis": {k: bound[k] for k in ("aux", "law", "total")},
            "lnoc": {"aux": counts["blocks"].get("aux", 0),
                     "law": counts["blocks"].get("law", 0) + counts["blocks"].get("saturation", 0),
                     "reference": counts["blocks"].get("reference", 0), "total": counts["total"]},
            "lnoc_total_with_thesis_sin_cos": as_thesis}


def run(args) -> int:
    from lnoc_codegen import api

    model = load_model(args)
    counts = api.flops(model)
    if "controllers" in counts:   # one controller per agent
        if args.json:
            print_json(counts)
            return 0
        print(f"FLOPs per step of each controller of {args.example} (one +, -, * or / = one FLOP)")
        for name, c in counts["controllers"].items():
            calls = ", ".join(f"{k} x{v}" for k, v in c["functions"].items()) or "none"
            blocks = ", ".join(f"{b} {n}" for b, n in c["blocks"].items())
            print(f"  {name:<18}{c['total']:>6}  ({blocks}; math calls: {calls})")
        return 0
    cmp = thesis_comparison(model, counts)
    if args.json:
        print_json(counts | ({"thesis_comparison": cmp} if cmp else {}))
        return 0
    print(f"FLOPs per step of {args.example} (one +, -, * or / = one FLOP; math calls listed apart)")
    for block, n in counts["blocks"].items():
        print(f"  {block:<16}{n:>8}")
    print(f"  {'total':<16}{counts['total']:>8}")
    calls = ", ".join(f"{k} x{v}" for k, v in counts["functions"].items()) or "none"
    print(f"  math calls: {calls}; comparisons: {counts['comparisons']}")
    if cmp:
        print(f"\n  {'':<22}{'lnoc':>8}{'thesis bound':>14}")
        print(f"  {'auxiliary system':<22}{cmp['lnoc']['aux']:>8}{cmp['thesis']['aux']:>14}")
        print(f"  {'law (+ saturation)':<22}{cmp['lnoc']['law']:>8}{cmp['thesis']['law']:>14}")
        print(f"  {'reference':<22}{cmp['lnoc']['reference']:>8}{'(beforehand)':>14}")
        print(f"  {'total':<22}{cmp['lnoc']['total']:>8}{cmp['thesis']['total']:>14}")
        print(f"  total with sin/cos as the thesis's Taylor series: {cmp['lnoc_total_with_thesis_sin_cos']}")
    return 0
