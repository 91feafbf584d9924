"""Measure, on the simulated ATmega328P, the cycles lnoc_codegen/budget.py prices a step and its
I/O with, and write them into the board's data file, lnoc_codegen/data/uno.json:

    python -m host_tools.pil.costs [--out FILE] [--seconds S]

1. The float routines (libgcc's + - x / and comparisons, conversions; avr-libc's sqrtf, expf,
   logf, sinf, cosf, tanhf, atan2f, powf) and one ADC conversion: host_tools/pil/cost_probe.c,
   built with avr-gcc and run by the `simavr` command; each routine over its input range
   ("float_routines": min, max, mean cycles, with the call and the return).
2. The firmware's own work and its interrupts: small calibration models (CALIBRATIONS, below:
   ADC inputs with and without oversampling, an encoder with an H-bridge, a unipolar PWM,
   tunable parameters with parameter frames arriving) built with LNOC_TEST_REGIONS (firmware/
   main.c records where the cycles of its busiest period went) and run in the PIL with the
   harness timing every interrupt (--isr-stats).  "io" gets the read of each input kind, the
   write of each output kind, the telemetry frame as a fixed part plus a part per byte, the
   parameter poll, the loop's own work; "isr" each interrupt's cycles from dispatch to reti.

Everything is the maximum seen; budget.py adds, for the float operations inside a measured I/O
part, the difference between the routine's maximum and its mean, so that a part stays a bound
when its operands differ from the calibration run's.  The command takes a few minutes; run it
again when the toolchain, the firmware's I/O code or the frame encoder changes, and commit the
file (tests/test_budget_bound.py checks the bound against the PIL on every model it covers).
"""
from __future__ import annotations

import argparse
import json
import pathlib
import re
import subprocess
import sys
import tempfile

import sympy as sp

from lnoc_codegen import board
from lnoc_codegen.errors import ToolError
from lnoc_codegen.iomap import Analog, Encoder, HBridge, IoMap, UnipolarPWM
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, SlidingModeAux, Y, t

from . import build
from . import run as pil_run

PROBE = pathlib.Path(__file__).resolve().with_name("cost_probe.c")
REGIONS_FORMAT = "<6H"   # struct lnoc_regions of firmware/main.c: busy, read, step, post, frame, params
VECTORS = {1: "int0", 2: "int1", 7: "timer2_compa", 18: "usart_rx", 19: "usart_udre"}


# -- 1. the float routines ------------------------------------------------------------------------

def measure_float_routines(work: pathlib.Path) -> dict:
    elf = work / "cost_probe.elf"
    build._run(["avr-gcc", "-mmcu=atmega328p", "-DF_CPU=16000000UL", "-O2", "-std=gnu99", "-Wall", "-Wextra",
                "-o", str(elf), str(PROBE), "-lm", "-Wl,-u,vfprintf", "-lprintf_flt"], "cost probe build")
    try:
        p = subprocess.run(["simavr", "-m", "atmega328p", "-f", str(board.F_CPU), str(elf)],
                           capture_output=True, text=True, timeout=600)
    except FileNotFoundError as exc:
        raise ToolError(f"simavr not found ({exc}); run scripts/setup.sh") from exc
    text = re.sub(r"\x1b\[[0-9;]*m", "", p.stdout + p.stderr)
    out = {}
    for line in text.splitlines():
        parts = line.strip().rstrip(".").split()
        if len(parts) == 7 and parts[1].isdigit():
            name, n, lo, hi, mean, arg_a, arg_b = parts
            out[name] = {"min": int(lo), "max": int(hi), "mean": int(mean), "samples": int(n),
                         "argmax": [float(arg_a), float(arg_b)]}
    if "end" not in text or "adc_read" not in out:
        raise ToolError(f"the cost probe did not finish in simavr:\n{text[-2000:]}")
    return out


# -- 2. the firmware's I/O ------------------------------------------------------------------------

x, u = sp.symbols("x u", real=True)   # not y: Y[0] is the output symbol y


def _model(name: str, io: IoMap, h: float, plant: Plant, reference, n_phi: int = 1, **extra) -> LnocModel:
    """A first-order sliding-mode controller (relative degree 1): the cheapest step, whose cost
    does not matter here -- only what the firmware does around it."""
    phi1 = [x, 1, x * x][:n_phi]
    return LnocModel(name=name, h=h, plant=plant, relative_degree=1, reference=reference, output_name="x",
                     state_map={x: Y[0]},
                     aux=SlidingModeAux(phi1=phi1, phi2=[1], lam=1.0, alpha=[1], K1=[0.01] * n_phi, K2=[0.01],
                                        W1_0=[-0.5] + [0.0] * (n_phi - 1), W2_0=[0.5]),
                     law=LnocLaw(T=0.2, Q=1, nu=1e-6, regularisation="floor"), saturation=12.0, io=io, **extra)


def _lag(x0: float) -> Plant:
    return Plant(states=[x], input=u, f=[-x], g=[0.4], output=x, x0=[x0], units={x: "V", u: "V"})


def calibrations() -> dict:
    """name -> (model, rx frames builder or None): the I/O kinds the budget prices."""
    ref = sp.Rational(5, 2) + sp.Rational(1, 2) * sp.sin(2 * sp.pi * t)
    uni = UnipolarPWM(pin="D6", full_scale=12.0)
    return {
        "analog1": _model("cal_analog1", IoMap(inputs={"x": Analog(channel="A0")}, outputs={"u": uni}), 2e-3,
                          _lag(2.0), ref),
        # 4 ms: the line drains the 50-byte frames between two busy periods of 24,000 cycles
        "analog8": _model("cal_analog8", IoMap(inputs={"x": Analog(channel="A1", oversample=8)}, outputs={"u": uni}),
                          4e-3, _lag(2.0), ref, n_phi=3),
        # an integrator with an encoder on its output, driven both ways: edges, direction pins, the stall check;
        # slowly (~400 counts a second), as the calibration build holds the interrupts through the busy period
        "encoder": _model("cal_encoder", IoMap(inputs={"x": Encoder(cpr=2000)},
                                               outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"))}),
                          2e-3, Plant(states=[x], input=u, f=[0], g=[2.0], output=x, x0=[0.0]),
                          sp.Rational(1, 5) * sp.sin(2 * sp.pi * t)),
        "tunable": _model("cal_tunable", IoMap(inputs={"x": Analog(channel="A0")}, outputs={"u": uni}), 1e-3,
                          _lag(2.0), ref, tunable={"law.T": (0.05, 1.0)}),
        # a long period: the tick's divider (compare matches that are not a tick), with and without the
        # encoder (whose error rating makes the tick interrupt's prologue longer)
        "divider": _model("cal_divider", IoMap(inputs={"x": Analog(channel="A0")}, outputs={"u": uni}), 10e-3,
                          _lag(2.0), ref),
        "divider_encoder": _model("cal_divider_encoder", IoMap(inputs={"x": Encoder(cpr=2000)},
                                                               outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"))}),
                                  10e-3, Plant(states=[x], input=u, f=[0], g=[2.0], output=x, x0=[0.0]),
                                  sp.Rational(1, 5) * sp.sin(2 * sp.pi * t)),
    }


def _param_frames(fw, seconds: float) -> list:
    """A parameter write every 20 ms from 0.2 s on (law.T between two values), what `lnoc tune` sends."""
    from host_tools.tune import encode_param_frame

    sid = fw.schema.schema_id
    return [(0.2 + 0.02 * k, encode_param_frame(sid, k % 250 + 1, {0: 0.2 + 0.1 * (k % 2)}))
            for k in range(int((seconds - 0.3) / 0.02))]


def measure_io(work: pathlib.Path, seconds: float) -> dict:
    import struct

    out = {}
    for key, model in calibrations().items():
        fw = build.build_firmware(model, build_dir=work / key, telemetry_period_ms=10)
        test = pil_run.fault_build(fw, ["LNOC_TEST_REGIONS"])
        rx = _param_frames(fw, seconds) if key == "tunable" else None
        r = pil_run.run_pil(fw.example, seconds, fw=test, rx=rx, isr_stats=True,
                            symbols=("lnoc_regions", "lnoc_region_max"))
        regions, maxima = (dict(zip(("busy", "read", "step", "post", "frame", "params"),
                                    struct.unpack(REGIONS_FORMAT, r.harness["symbols"][name])))
                           for name in ("lnoc_regions", "lnoc_region_max"))
        if r.stats["overruns"] or r.stats["faults"] or r.stats["steps"] == 0:
            raise ToolError(f"calibration {key} did not run clean: {pil_run.board_faults(r)[1]}")
        isr = {VECTORS.get(int(v), f"vector{v}"): {"count": n, "min": lo, "max": hi}
               for v, (n, lo, hi, _sum) in r.harness.get("isr", {}).items()}
        if key == "tunable" and r.stats["params"]["revision"] == 0:
            raise ToolError("calibration tunable: no parameter frame was applied")
        out[key] = {"regions": regions, "maxima": maxima, "busy_max": r.stats["busy_max"], "frame_cycles_max": r.stats["frame_cycles_max"],
                    "latency_max": r.stats["latency_max"], "frame_bytes": fw.schema.wire_len, "isr": isr,
                    "params_applied": r.stats.get("params", {}).get("revision")}
        print(f"costs: {key}: {out[key]}", file=sys.stderr)
    return out


def derive_io(cal: dict) -> dict:
    """The per-kind figures budget.py uses, from the calibration runs (maxima)."""
    a1, a8, enc, tun = cal["analog1"], cal["analog8"], cal["encoder"], cal["tunable"]
    conv = (a8["maxima"]["read"] - a1["maxima"]["read"]) / 7
    # the frame: a fixed part and a part per byte on the wire, from the two frame sizes seen
    sizes = sorted({(c["frame_bytes"], c["maxima"]["frame"]) for c in cal.values()})
    (b0, c0), (b1, c1) = sizes[0], sizes[-1]
    per_byte = (c1 - c0) / (b1 - b0) if b1 != b0 else 0.0
    fixed = max(c - per_byte * b for b, c in sizes)
    # the loop's own work in the busiest period: what the parts do not account for
    def rest(c):   # interrupts off through the busy period: no interrupt in it
        return c["regions"]["busy"] - sum(c["regions"][k] for k in ("read", "step", "post", "frame", "params"))
    isr = {}
    for c in cal.values():
        for name, v in c["isr"].items():
            e = isr.setdefault(name, {"min": v["min"], "max": v["max"]})
            e["min"], e["max"] = min(e["min"], v["min"]), max(e["max"], v["max"])
    return {
        "read": {"analog_fixed": round(a1["maxima"]["read"] - conv), "analog_conversion": round(conv + 0.5),
                 "encoder": enc["maxima"]["read"]},
        "post": {"unipolar": a1["maxima"]["post"], "hbridge_stall": enc["maxima"]["post"]},
        "frame": {"fixed": round(fixed + 0.5), "per_byte": round(per_byte, 2)},
        "params_poll": tun["maxima"]["params"],
        "loop": max(rest(c) for k, c in cal.items() if k != "tunable"),
        "loop_tunables": rest(tun),   # the acknowledgement's bookkeeping
        # a compare match of the tick's divider that is not a tick: the interrupt returns at once
        "divider_match": max(cal[k]["isr"]["timer2_compa"]["min"] for k in ("divider", "divider_encoder")),
        "isr": isr,
        "calibrations": cal,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=pathlib.Path,
                    default=pathlib.Path(__file__).resolve().parents[2] / "lnoc_codegen" / board.DATA_FILE)
    ap.add_argument("--seconds", type=float, default=3.0, help="PIL seconds per calibration model (default 3)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="lnoc_costs_") as tmp:
        work = pathlib.Path(tmp)
        floats = measure_float_routines(work)
        io = derive_io(measure_io(work, args.seconds))
    doc = json.loads(args.out.read_text())
    doc["measured"] = {
        "command": "python -m host_tools.pil.costs",
        "how": "simavr 1.6 at 16 MHz, Timer1 at prescaler 1; maxima over each routine's input range "
               "(host_tools/pil/cost_probe.c) and over the calibration runs (host_tools/pil/costs.py)",
        "toolchain": _versions(),
        "float_routines": floats,
        "io": io,
    }
    args.out.write_text(json.dumps(doc, indent=2) + "\n")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _versions() -> dict:
    def first_line(cmd):
        try:
            return subprocess.run(cmd, capture_output=True, text=True).stdout.splitlines()[0].strip()
        except (OSError, IndexError):
            return "?"
    return {"avr-gcc": first_line(["avr-gcc", "--version"]),
            "avr-libc": first_line(["dpkg-query", "-W", "-f=${Version}", "avr-libc"]),
            "simavr": first_line(["dpkg-query", "-W", "-f=${Version}", "simavr"])}


if __name__ == "__main__":
    sys.exit(main())
