"""Inspect or emit a telemetry schema on its own:

    python -m lnoc_codegen.telemetry [--estimates W1_0_0,W1_0_1,W2_0_0] [--name dc_motor]
                                     [--period 0.01] [--baud 115200] [--out DIR]

Prints the schema JSON and the byte budget; with --out also writes the .h/.c/.json.
"""
from __future__ import annotations

import argparse
import sys

from lnoc_codegen.errors import LnocError
from lnoc_codegen.telemetry import DEFAULT_ESTIMATES, bytes_per_period, check_budget, dc_motor_schema, emit_telemetry


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m lnoc_codegen.telemetry", description=__doc__.splitlines()[0])
    p.add_argument("--estimates", default=",".join(DEFAULT_ESTIMATES), help="comma-separated estimate names")
    p.add_argument("--name", default="dc_motor", help="schema name and C prefix (default dc_motor)")
    p.add_argument("--period", type=float, default=0.01, help="telemetry period in s (default 0.01)")
    p.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")
    p.add_argument("--out", help="directory for <name>_telemetry.h/.c/.json")
    args = p.parse_args(argv)
    try:
        schema = dc_motor_schema([e for e in args.estimates.split(",") if e], name=args.name)
        sys.stdout.write(schema.to_json())
        spare = check_budget(schema, args.period, args.baud)
        print(f"budget: {schema.wire_len} of {bytes_per_period(args.period, args.baud)} bytes per "
              f"{args.period:g} s at {args.baud} baud ({spare} spare)", file=sys.stderr)
        if args.out:
            for path in emit_telemetry(schema, args.out, period_s=args.period, baud=args.baud):
                print(path, file=sys.stderr)
    except LnocError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
