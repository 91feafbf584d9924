"""`lnoc report`: Table 3.1 measures, J(t) of (3.3), saturation, status and plots of logged runs."""
from __future__ import annotations

import json
import sys

from host_tools.cli.common import positive_float, shipped_help, stdout


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "report", help="tracking measures, J(t) and plots of logged runs",
        description="Report on one or more telemetry CSVs (lnoc log, SIL or PIL); several runs are compared "
                    "side by side, one column per run.")
    p.add_argument("csv", nargs="+", metavar="RUN.csv", help="CSV logs (header `name [unit]`)")
    p.add_argument("--plot", metavar="RUN.png", help="write the panels of Figs. 3.11/3.14 to this PNG")
    p.add_argument("--json", action="store_true", help="print the measures as JSON on stdout instead of a table")
    p.add_argument("--model", metavar="MODEL",
                   help=f"take T, Q, u_max, the tick period and the estimates' true values from this model "
                        f"({shipped_help('report')} or path/to/model.py): the law's T and Q (or its scenario's "
                        "performance), its saturation and h.  Without it they come from the log's schema beside the "
                        "CSV (RUN.schema.json, written by lnoc log); with neither, placeholders (0.001 s, 1000, 7) "
                        "and a warning.  --json: under `settings`, with their source")
    p.add_argument("--T", dest="T", type=positive_float, default=None,
                   help="window T of the performance index (3.3), seconds (default: the model's, else the log's schema's)")
    p.add_argument("--Q", dest="Q", type=positive_float, default=None,
                   help="weight Q of the performance index (3.3) (default: the model's, else the log's schema's)")
    p.add_argument("--u-max", type=positive_float, default=None,
                   help="saturation limit, in u's unit (default: the model's, else the log's schema's)")
    p.add_argument("--tick-period", type=positive_float, default=None,
                   help="seconds per tick when a CSV has no t column (default: the model's h, else the log's schema's)")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.report import format_table, report
    from host_tools.report.settings import resolve

    model = None
    if args.model:
        from lnoc_codegen.loader import load

        model = load(args.model)
    settings = resolve(args.csv, model, args.model, {"T": args.T, "Q": args.Q, "u_max": args.u_max,
                                                      "tick_period_s": args.tick_period})
    result = report(args.csv, T=settings["T"], Q=settings["Q"], u_max=settings["u_max"], plot=args.plot,
                    tick_period_s=settings["tick_period_s"], settings=settings)
    for w in settings["warnings"]:
        print(f"lnoc report: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(result, indent=2), file=stdout())
        for r in result["runs"]:                  # the table carries them; with --json, stderr too
            for w in r["measures"].get("warnings", []):
                print(f"lnoc report: warning: {r['name']}: {w}", file=sys.stderr)
    else:
        print(format_table(result))
    return 0
