"""`lnoc pil`: run the firmware in simavr against the model's own plant, through its I/O map."""
from __future__ import annotations

import json
import pathlib
import sys

from host_tools.cli.common import add_example, positive, positive_float


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "pil", help="processor-in-the-loop: the firmware on a simulated ATmega328P",
        description="Build EXAMPLE's firmware, run the unmodified ELF in simavr (16 MHz) against the "
                    "model's own plant (its scenario's: the sympy plant as C, or a registered plant such as the "
                    "reference DC motor) coupled through the I/O map's peripherals, decode its telemetry and report cycles per step, CPU load, "
                    "overruns, flash/RAM/stack, tracking, and the comparison with the SIL.")
    add_example(p)
    p.add_argument("--seconds", type=positive_float, default=8.0, help="simulated seconds, 0 < S <= 600 (default 8)")
    p.add_argument("--gen-dir", type=pathlib.Path, help="use already generated C from this directory")
    p.add_argument("--telemetry-period-ms", type=positive(int), default=10,
                   help="one telemetry frame every this many ms (default 10, section 3.6)")
    p.add_argument("--no-sil", action="store_true", help="skip the SIL comparison")
    p.add_argument("--json", action="store_true", help="print the figures as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.api import pil

    s = pil(args.example, args.seconds, gen_dir=args.gen_dir, compare_sil=not args.no_sil, seed=args.seed,
            sets=args.sets, telemetry_period_ms=args.telemetry_period_ms)
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    c = s["cycles_per_step"]
    tr = s["tracking"]
    units = s.get("units") or {"y": "1", "u": "1"}
    print(f"{s['example']}: {s['seconds']:g} s of PIL in simavr ({s['sim_wall_seconds']:.1f} s wall), {s['steps']} steps")
    print(f"  cycles/step  min {c['min']}  mean {c['mean']:.0f}  max {c['max']}  of {s['period_cycles']}"
          f"  (CPU load {s['cpu_load']:.1%}, worst {s['cpu_load_worst']:.1%})")
    print(f"  overruns     {s['overruns']}")
    plant = "its own sympy plant" if s.get("plant") == "symbolic" else f"the {s.get('plant')} plant"
    print(f"  plant        {plant}; I/O: {s.get('io')}")
    if s["overrun_risk"]:
        print(f"  OVERRUN RISK: worst step {c['max']} cycles, with telemetry {s['busy_cycles_max']}; "
              f"achievable rate {s['achievable_rate_hz']:.0f} Hz")
    print(f"  flash {s['flash_bytes']} B, static RAM {s['static_ram_bytes']} B, stack {s['stack_bytes']} B")
    print(f"  tracking     max|e| {tr['max_abs_error']:.4f}  mean|e| {tr['mean_abs_error']:.4f}  "
          f"final {tr['final_window_seconds']:g} s max|e| {tr['final_window_max_abs_error']:.4f} {units['y']}")
    if "pil_vs_sil" in s:
        v = s["pil_vs_sil"]
        print(f"  PIL vs SIL   mean|e| ratio {v['mean_abs_error_ratio']:.3f} (SIL mean|e| {v['sil_mean_abs_error']:.4f}); "
              f"vs SIL with the PIL's {v['pil_delay_seconds'] * 1e3:.2f} ms input delay "
              f"{v['sil_with_pil_delay_ratio']:.3f} (mean|e| {v['sil_with_pil_delay_mean_abs_error']:.4f})")
    print(f"  flags        {', '.join(s['flags_final']) or '-'};  max|u| {s['max_abs_u']:.2f} {units['u']}", file=sys.stdout)
    return 0
