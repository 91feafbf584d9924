"""`lnoc build`: generate an example's controller and build the UNO firmware."""
from __future__ import annotations

import json
import os
import pathlib
import sys

from host_tools.cli.common import add_example, budget_lines, positive, stdout
from lnoc_codegen.errors import CheckFailed


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "build", help="generate the controller and build the Arduino UNO firmware",
        description="Generate EXAMPLE's C, build firmware/ with avr-gcc (ELF + HEX) and report flash, "
                    "static RAM and worst-case stack against the UNO's 32,256 B flash and 2,048 B SRAM. "
                    "Before avr-gcc runs, the controller step's cycles (lnoc bench's worst step when it "
                    "measured this exact generated code, else the generation-time estimate) and the firmware's I/O "
                    "around it (sensors, actuators, the telemetry frame or a parameter frame, the interrupts; "
                    "lnoc_codegen/budget.py) are checked against the control period, 16 MHz x h: above 95 % of it "
                    "(lnoc_codegen.budget.STEP_SHARE_MAX) the build is refused unless --allow-overrun; the worst "
                    "case (the step's bound, every float routine at its slowest) is printed beside.  Exit 1 when a flash/RAM budget is exceeded; exit 2 when the step does "
                    "not fit the period or the telemetry period/baud cannot carry the frame.")
    add_example(p)
    p.add_argument("--telemetry-period-ms", type=positive(int), default=None,
                   help="one telemetry frame every this many ms (default: the I/O map's telemetry_ms, else 10, "
                        "section 3.6)")
    p.add_argument("--baud", type=positive(int), default=115200, help="UART0 baud rate, 8N1 (default 115200)")
    p.add_argument("--gen-dir", type=pathlib.Path,
                   help="use already generated MODEL.h/.c from this directory instead of generating")
    p.add_argument("--build-dir", type=pathlib.Path, help="where the firmware goes (default build/firmware/EXAMPLE)")
    p.add_argument("--allow-overrun", action="store_true",
                   help="build even when the step does not fit the control period (a warning instead of exit 2)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    p.set_defaults(func=run)


def build_and_report(args) -> tuple[dict, list[str]]:
    from host_tools.api import build_firmware

    report = build_firmware(args.example, gen_dir=args.gen_dir, build_dir=args.build_dir,
                            telemetry_period_ms=args.telemetry_period_ms, baud=args.baud, seed=args.seed,
                            sets=args.sets, allow_overrun=args.allow_overrun)
    return report, report.pop("problems")


def run(args) -> int:
    report, problems = build_and_report(args)
    budget = report["budget"]
    for key in ("warning", "worst_case_warning"):
        if budget.get(key):
            print(f"lnoc build: warning: {budget[key]}", file=sys.stderr)
    for note in budget.get("notes") or []:
        print(f"lnoc build: note: {note}", file=sys.stderr)
    if report["telemetry"].get("warning"):
        print(f"lnoc build: warning: {report['telemetry']['warning']}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2), file=stdout())
    else:
        ram = report["static_ram_bytes"] + report["stack_bytes"]
        t = report["telemetry"]
        print(f"{report['example']}: {report['hex']}")
        print(f"  flash       {report['flash_bytes']:6d} / {report['flash_budget']} B "
              f"({report['flash_bytes'] / report['flash_budget']:.1%})")
        print(f"  static RAM  {report['static_ram_bytes']:6d} B (.data + .bss + .noinit)")
        print(f"  stack       {report['stack_bytes']:6d} B worst case"
              f"{' (lower bound: indirect calls)' if report['stack_is_lower_bound'] else ''}")
        print(f"  SRAM total  {ram:6d} / {report['sram_budget']} B ({ram / report['sram_budget']:.1%})")
        print(f"  telemetry   {t['frame_bytes']} B every {t['period_ms']} ms at {t['baud']} baud: "
              f"{t['byte_budget_per_period']} B per period ({t['line_load']:.0%} of the line)")
        print("\n".join(budget_lines(budget)))
        print(f"  I/O         {report['io']}")
        if report["io_note"]:
            print(f"  note        {report['io_note']}")
    if problems:
        if any(p.startswith("flash") and os.environ.get("STEP_OPT") != "-Os" for p in problems):
            problems = problems + [FLASH_FIX]
        print(f"lnoc build: over budget: {'; '.join(problems)}", file=sys.stderr)
        raise CheckFailed("; ".join(problems))
    return 0


# the generated step is compiled -O2 (firmware/Makefile STEP_OPT), which make takes from the environment
FLASH_FIX = ("Fix: a smaller model (flash tables take 4 B a network weight or a tabulated signal entry), or the "
             "generated step compiled for size, `STEP_OPT=-Os lnoc build ...` (up to a few hundred bytes, a few per "
             "cent more cycles a step)")
