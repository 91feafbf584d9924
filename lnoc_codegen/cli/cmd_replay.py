"""lnoc replay: run the generated step on a CSV of controller inputs.

IN.csv columns: t, then every controller input (see the example's <name>.h).
OUT.csv: t, every output, every state after the step.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

from lnoc_codegen.cli.common import add_example, info
from lnoc_codegen.errors import ModelError


def register(sub) -> None:
    p = sub.add_parser("replay", help="run the generated C step on recorded controller inputs")
    add_example(p)
    p.add_argument("--inputs", type=Path, required=True, help="CSV with columns t and every controller input")
    p.add_argument("--out", type=Path, required=True, help="CSV to write (t, outputs, states)")
    p.add_argument("--target", choices=("host-float", "host-double", "python", "avr-sim"), default="host-float",
                   help="where the step runs (default host-float)")
    p.set_defaults(func=run)


def read_inputs(path: Path, names: list[str]) -> tuple[list[float], list[dict]]:
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            cols = reader.fieldnames or []
            missing = [n for n in ["t", *names] if n not in cols]
            if missing:
                raise ModelError("--inputs", f"{path} lacks columns {missing}", f"give columns t,{','.join(names)}")
            ts, rows = [], []
            for i, row in enumerate(reader, start=2):
                try:
                    ts.append(float(row["t"]))
                    rows.append({n: float(row[n]) for n in names})
                except (TypeError, ValueError):
                    raise ModelError("--inputs", f"line {i} of {path} is not numeric", "fix or drop that line") from None
    except FileNotFoundError:
        raise ModelError("--inputs", f"{path} does not exist", "give an existing CSV file") from None
    return ts, rows


def run(args) -> int:
    from host_tools.sil.build import generate
    from host_tools.sil.run import replay
    from lnoc_codegen.examples import load

    model = load(args.example, seed=args.seed)
    gen = generate(model)
    names = [i.name for i in gen.program.inputs]
    ts, rows = read_inputs(args.inputs, names)
    if args.target == "avr-sim":
        from host_tools.pil.replay import replay_avr

        results = replay_avr(args.example, rows)
    else:
        kind = {"host-float": "float", "host-double": "double", "python": "py"}[args.target]
        outs, states = replay(gen, rows, kind)
        results = [{k: float(v[i]) for k, v in {**outs, **states}.items()} for i in range(len(rows))]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        cols = ["t", *results[0].keys()] if results else ["t"]
        w = csv.writer(f)
        w.writerow(cols)
        for t, r in zip(ts, results):
            w.writerow([repr(t)] + [repr(r[c]) if math.isfinite(r[c]) else str(r[c]) for c in cols[1:]])
    info(f"{len(results)} steps on {args.target} written to {args.out}")
    return 0
