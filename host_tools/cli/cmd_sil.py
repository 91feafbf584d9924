"""lnoc sil: software-in-the-loop report (equivalence and closed loop); with --vs nmpc,
the comparison with PID and the receding-horizon optimum (host_tools/sil/comparison.py)."""
from __future__ import annotations

import math

from host_tools.cli.common import (add_example, add_json, check_output_file, info, load_model, positive_float,
                                   print_json)

VS = ("nmpc",)


def register(sub) -> None:
    p = sub.add_parser("sil", help="build the C with gcc, prove it matches the reference, close the loop")
    add_example(p)
    p.add_argument("--seconds", type=positive_float, default=None, help="simulated time (default: the example's)")
    p.add_argument("--real", choices=("float", "double"), default="float",
                   help="the build the closed loop runs: float (default, the chip's arithmetic) or double")
    p.add_argument("--plot", default=None, help="write a PNG of the closed loop")
    p.add_argument("--no-variants", action="store_true", help="skip the variants shown beside the example")
    p.add_argument("--vs", choices=VS, default=None,
                   help="nmpc: also compare with PID (thesis and tuned gains) and the receding-horizon optimum "
                        "(3.3) solved by CasADi/Ipopt at every step (slow: minutes); default: no comparison")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import importlib

    from host_tools.sil.report import sil_report

    plot = check_output_file("--plot", args.plot, ".png") if args.plot else None
    if args.vs:
        from host_tools.sil.comparison import supported

        supported(load_model(args))  # refuse before anything runs
    r, traj = sil_report(args.example, args.seconds, args.seed, variants=not args.no_variants, sets=args.sets,
                         real=args.real)
    if args.vs:
        from host_tools.sil.comparison import comparison

        r["comparison"] = comparison(args.example, args.seconds, args.seed, sets=args.sets, real=args.real,
                                     progress=lambda label: info(f"comparison: {label}"))
    # a SystemModel's report names its family, whose module formats and plots it
    sil_module = importlib.import_module(f"host_tools.sil.{r.get('system_family') or 'report'}")
    format_report, plot_png = sil_module.format_report, sil_module.plot
    if plot:
        plot_png(traj, r, str(plot))
        info(f"plot written to {plot}")
    if args.json:
        print_json(r)
    else:
        print(format_report(r))
        if args.vs:
            print(format_comparison(r["comparison"]))
    eq = r["equivalence"]
    if not eq["ok"]:
        info(f"equivalence {eq['verdict']}")
    moved = (r.get("law") or {}).get("moved", True)
    if not moved:
        info(f"law {r['law']['verdict']}")
    return 0 if eq["ok"] and moved else 1


def format_comparison(rows: list[dict]) -> str:
    """The comparison as a table, one controller a line."""
    T, Q = rows[0]["J_T"], rows[0]["J_Q"]
    width = max(len(r["controller"]) for r in rows)
    head = (f"  {'controller':<{width}}  {'mean |e|':>9} {'std e':>9} {'final max':>9} {'J_final':>10} "
            f"{'J_mean':>10} {'saturated':>9} {'solve ms':>15} {'J/NMPC run':>10} {'final':>7}")
    lines = [f"  comparison (J of (3.3) with T = {T:g} s, Q = {Q:g} for every row; 'J/NMPC': an LNOC's mean J(t) "
             "over the NMPC's of the same T and Q, J at that T, over the run and over the final window):", head]
    for r in rows:
        solve = f"{r['solve_ms']['mean']:.3g} / {r['solve_ms']['max']:.3g}" if "solve_ms" in r else ""
        near = r.get("near_optimal")
        ratio = f"{_g(near['ratio']):>10} {_g(near['ratio_final_window'], 3):>7}" if near else f"{'':>10} {'':>7}"
        lines.append(f"  {r['controller']:<{width}}  {_g(r['mean_abs_error']):>9} {_g(r['std_error']):>9} "
                     f"{_g(r['final_window_max_abs_error']):>9} {_g(r['J_final']):>10} {_g(r['J_mean']):>10} "
                     f"{_g(r['saturation_fraction']):>9} {solve:>15} {ratio}")
    failed = sum(r["solve_ms"]["failed"] for r in rows if "solve_ms" in r)
    lines.append(f"  solve ms: the NMPC's Ipopt time per step, mean / max ({failed} solves not converged); "
                 "the NMPC is given the true state")
    return "\n".join(lines)


def _g(v, digits: int = 4) -> str:
    return "diverged" if not math.isfinite(v) else f"{v:.{digits}g}"
