"""lnoc replay: run the generated step on a CSV of controller inputs.

IN.csv columns: t, then every controller input (see the example's <name>.h).
OUT.csv: t, every output, status (the step's status bits: 1 saturated, 2 nonfinite,
4 bad_input -- the step refused a NaN, inf or out-of-range input, held its state and
output u = 0), on avr-sim cycles, then every state after the step.  Steps with a
non-finite input, and every refused step, are counted in a warning on stderr.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

from host_tools.cli.common import add_example, check_output_file, info, load_model
from lnoc_codegen.errors import ModelError


def register(sub) -> None:
    p = sub.add_parser("replay", help="run the generated C step on recorded controller inputs")
    add_example(p)
    p.add_argument("--inputs", type=Path, required=True, help="CSV with columns t and every controller input")
    p.add_argument("--out", type=Path, required=True, help="CSV to write (t, outputs, status, states)")
    p.add_argument("--target", choices=("host-float", "host-double", "python", "avr-sim"), default="host-float",
                   help="where the step runs (default host-float)")
    p.set_defaults(func=run)


def read_inputs(path: Path, names: list[str]) -> tuple[list[float], list[dict]]:
    """t and the controller inputs of every line (the python and avr-sim targets); the header's
    problems are refused as the host targets refuse them (creplay.read_header)."""
    from host_tools.sil.creplay import read_header

    read_header(path, names)
    try:
        with path.open(newline="") as f:
            ts, rows = [], []
            for i, row in enumerate(csv.DictReader(f), start=2):
                try:
                    ts.append(float(row["t"]))
                    rows.append({n: float(row[n]) for n in names})
                except (TypeError, ValueError):
                    raise ModelError("--inputs", f"line {i} of {path} is not numeric", "fix or drop that line") from None
    except UnicodeDecodeError:
        raise ModelError("--inputs", f"{path} is not UTF-8 text", "save the CSV as UTF-8") from None
    return ts, rows


def run(args) -> int:
    if args.target in ("host-float", "host-double"):
        return _run_batched(args, args.target)
    from host_tools.api import replay
    from lnoc_codegen.api import compose

    model = load_model(args)
    out = check_output_file("--out", args.out)
    names = [i.name for i in compose(model).inputs]
    ts, rows = read_inputs(args.inputs, names)
    results = replay(model, rows, args.target)
    with out.open("w", newline="") as f:
        cols = ["t", *results[0].keys()] if results else ["t"]
        w = csv.writer(f)
        w.writerow(cols)
        for t, r in zip(ts, results):
            w.writerow([repr(t)] + [repr(r[c]) if math.isfinite(r[c]) else str(r[c]) for c in cols[1:]])
    info(f"{len(results)} steps on {args.target} written to {out}")
    warning = refused_inputs_warning(rows, results)
    if warning:
        info(warning)
    return 0


def _run_batched(args, target: str) -> int:
    """The host builds in one C pass (host_tools/sil/creplay.py): streamed, memory flat; an
    unchanged model's earlier generation reused without loading it (creplay.library)."""
    from host_tools.sil.creplay import library, run_pass

    comp, reused = library(args.example, args.seed, args.sets, target.removeprefix("host-"))
    out = check_output_file("--out", args.out)
    st = run_pass(comp, args.inputs, out)
    info(f"{st.rows} steps on {target} written to {out}" + (" (the earlier generation, unchanged)" if reused else ""))
    warning = _warning(st.rows, st.nonfinite_rows, st.first_nonfinite, st.refused, comp.refused_mask)
    if warning:
        info(warning)
    return 0


def refused_inputs_warning(rows: list[dict], results: list[dict]) -> str:
    """The stderr warning of a replay whose inputs were not all finite, or whose step refused
    some (status bad_input: also beyond the float range or outside a declared range); "" when
    neither happened."""
    from lnoc_codegen.ir import STATUS

    nonfinite = [k for k, row in enumerate(rows) if not all(math.isfinite(v) for v in row.values())]
    refused = [k for k, r in enumerate(results) if int(r.get("status", 0)) & STATUS["bad_input"]]
    return _warning(len(rows), len(nonfinite), nonfinite[0] if nonfinite else None, len(refused),
                    STATUS["bad_input"])


def _warning(rows: int, nonfinite: int, first_nonfinite, refused: int, bad_input: int) -> str:
    if not nonfinite and not refused:
        return ""
    text = f"warning: {nonfinite} of {rows} steps had a non-finite input (NaN or inf)"
    if nonfinite:
        text += f", the first at step {first_nonfinite}"
    text += (f"; the step refused the input on {refused} steps (status bad_input = {bad_input}: "
             f"state held, u = 0)")
    return text
