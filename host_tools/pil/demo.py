"""The firmware + PIL stage of `lnoc demo`: build the DC-motor firmware and run 8 s of PIL."""
from __future__ import annotations

import json
import sys

PIL_EXAMPLE = "dc_motor"   # the firmware reads an encoder: only the DC-motor examples run on the rig
PIL_SECONDS = 8.0


def demo_stage(args) -> None:
    from host_tools.pil import build, compare, run as pil_run

    print(f"\n=== firmware: {PIL_EXAMPLE} (ATmega328P, avr-gcc -Os) " + "=" * 30)
    fw = build.build_firmware(PIL_EXAMPLE)
    sizes = build.sizes(fw.elf, fw.obj_dir)
    uart = build.uart_info(fw)
    print(f"  {fw.elf.with_suffix('.hex')}")
    print(f"  flash {sizes['flash_bytes']} / {build.FLASH_BUDGET} B, static RAM {sizes['static_ram_bytes']} B, "
          f"stack {sizes['stack_bytes']} B (SRAM {build.SRAM_BUDGET} B)")
    print(f"  telemetry {uart['frame_bytes']} B / {fw.telemetry_period_ms} ms at {fw.baud} baud "
          f"(budget {uart['byte_budget_per_period']} B)")
    print(f"\n=== PIL: {PIL_SECONDS:g} s in simavr against the reference motor " + "=" * 22)
    sys.stdout.flush()
    r = pil_run.run_pil(PIL_EXAMPLE, PIL_SECONDS, fw=fw)
    s = pil_run.summarise(r, sizes, compare.sil_mean_abs_error(PIL_EXAMPLE, PIL_SECONDS))
    c = s["cycles_per_step"]
    print(f"  cycles/step min {c['min']} mean {c['mean']:.0f} max {c['max']} of {r.stats['period_cycles']} "
          f"(CPU load {s['cpu_load']:.1%}); overruns {s['overruns']}")
    if s["overrun_risk"]:
        print(f"  OVERRUN RISK: achievable rate {s['achievable_rate_hz']:.0f} Hz")
    tr = s["tracking"]
    print(f"  tracking max|e| {tr['max_abs_error']:.4f} mean|e| {tr['mean_abs_error']:.4f} rad; "
          f"PIL/SIL mean|e| ratio {s['pil_vs_sil']['mean_abs_error_ratio']:.3f}")
    out = getattr(args, "out", None)
    if out is not None:
        (out / f"pil_{PIL_EXAMPLE}.json").write_text(json.dumps(s, indent=2))
        print(f"  report: {out / f'pil_{PIL_EXAMPLE}.json'}")
