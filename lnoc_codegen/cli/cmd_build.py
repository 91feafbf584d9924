"""`lnoc build`: generate an example's controller and build the UNO firmware."""
from __future__ import annotations

import json
import pathlib
import sys

from lnoc_codegen.errors import CheckFailed


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "build", help="generate the controller and build the Arduino UNO firmware",
        description="Generate EXAMPLE's C, build firmware/ with avr-gcc (ELF + HEX) and report flash, "
                    "static RAM and worst-case stack against the UNO's 32,256 B flash and 2,048 B SRAM. "
                    "Exit 1 when a budget is exceeded; exit 2 when the telemetry period/baud cannot carry "
                    "the frame.")
    p.add_argument("example", help="a shipped example, e.g. dc_motor")
    p.add_argument("--telemetry-period-ms", type=int, default=10,
                   help="one telemetry frame every this many ms (default 10, section 3.6)")
    p.add_argument("--baud", type=int, default=115200, help="UART0 baud rate, 8N1 (default 115200)")
    p.add_argument("--gen-dir", type=pathlib.Path,
                   help="use already generated MODEL.h/.c from this directory instead of generating")
    p.add_argument("--build-dir", type=pathlib.Path, help="where the firmware goes (default build/firmware/EXAMPLE)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    p.set_defaults(func=run)


def build_and_report(args) -> tuple[dict, list[str]]:
    from host_tools.pil import build, frames, header

    # The UART check needs only the header: do it before spending time on avr-gcc.
    gen_dir = args.gen_dir
    if gen_dir is None:
        bdir = pathlib.Path(args.build_dir or build.DEFAULT_BUILD / "firmware" / args.example)
        gen_dir = build.generate(args.example, bdir.resolve() / "gen")
    hdr = header.parse(pathlib.Path(gen_dir) / f"{args.example}.h")
    uart = build.check_uart(frames.schema_for(hdr).wire_len, args.telemetry_period_ms, args.baud)
    fw = build.build_firmware(args.example, gen_dir=gen_dir, build_dir=args.build_dir,
                              telemetry_period_ms=args.telemetry_period_ms, baud=args.baud)
    sizes = build.sizes(fw.elf, fw.obj_dir)
    problems = build.check_budgets(sizes)
    report = {"example": args.example, "elf": str(fw.elf), "hex": str(fw.elf.with_suffix(".hex")),
              "flash_bytes": sizes["flash_bytes"], "flash_budget": build.FLASH_BUDGET,
              "static_ram_bytes": sizes["static_ram_bytes"], "stack_bytes": sizes["stack_bytes"],
              "sram_budget": build.SRAM_BUDGET, "stack_path": sizes["main_path"],
              "stack_isr_path": sizes["isr_path"], "stack_is_lower_bound": sizes["lower_bound"],
              "telemetry": uart, "fits": not problems}
    report["flash_budget"], report["sram_budget"] = build.FLASH_BUDGET, build.SRAM_BUDGET
    return report, problems


def run(args) -> int:
    report, problems = build_and_report(args)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        ram = report["static_ram_bytes"] + report["stack_bytes"]
        t = report["telemetry"]
        print(f"{report['example']}: {report['hex']}")
        print(f"  flash       {report['flash_bytes']:6d} / {report['flash_budget']} B "
              f"({report['flash_bytes'] / report['flash_budget']:.1%})")
        print(f"  static RAM  {report['static_ram_bytes']:6d} B (.data + .bss)")
        print(f"  stack       {report['stack_bytes']:6d} B worst case"
              f"{' (lower bound: indirect calls)' if report['stack_is_lower_bound'] else ''}")
        print(f"  SRAM total  {ram:6d} / {report['sram_budget']} B ({ram / report['sram_budget']:.1%})")
        print(f"  telemetry   {t['frame_bytes']} B every {t['period_ms']} ms at {t['baud']} baud: "
              f"{t['byte_budget_per_period']} B per period ({t['line_load']:.0%} of the line)")
    if problems:
        print(f"lnoc build: over budget: {'; '.join(problems)}", file=sys.stderr)
        raise CheckFailed("; ".join(problems))
    return 0
