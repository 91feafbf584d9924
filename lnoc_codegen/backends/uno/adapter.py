"""The firmware's adapter for one controller on the Arduino UNO, from its I/O map.

The firmware (firmware/) is a runtime that knows no plant: tick, cycle counting,
overruns, watchdog, UART ring, telemetry scheduling, fault latching.  What meets
the rig is generated here, into the controller's directory:

    lnoc_io.h    the pins (LNOC_ENC_A_BIT ...), the PWM prescaler, the control tick's timer plan
                 (lnoc_codegen/tick.py), the adapter's API
    lnoc_io.c    sensors -> controller inputs, controller outputs -> actuators (limits,
                 safe values, an interrupt-safe lock), the stall check, the telemetry
                 sample's signal fields
    lnoc_io.json the validated I/O map, for the host tools (the PIL's peripherals)

The adapter's arithmetic for the thesis's rig is the firmware's before the I/O map
existed, operation for operation (the same float constants, the same truncations).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from lnoc_codegen import iomap
from lnoc_codegen.tick import TickPlan
from lnoc_codegen.iomap import Analog, DigitalIn, Encoder, HBridge, IoMap, UnipolarPWM


def _f(x: float) -> str:
    """A float literal that round-trips (the C compiler rounds it to float once)."""
    r = repr(float(x))
    if "e" not in r and "." not in r and "inf" not in r:
        r += ".0"
    return r + "f"


def _port(pin: str) -> tuple[str, int]:
    return iomap.PINS[pin]


def to_json(io: IoMap) -> dict:
    def one(s):
        d = {"kind": s.kind}
        for k in s.__dataclass_fields__:
            v = getattr(s, k)
            d[k] = list(v) if isinstance(v, tuple) else v
        if isinstance(s, (Encoder, Analog)):
            d["scale"] = s.scale
        if isinstance(s, (HBridge, UnipolarPWM)):
            d["bounds"] = list(s.bounds())
        return d
    return {"inputs": {n: one(s) for n, s in io.inputs.items()},
            "outputs": {n: one(s) for n, s in io.outputs.items()},
            "pwm_hz": float(io.pwm_hz), "pwm_prescaler": io.prescaler, "doc": io.doc, "describe": io.describe()}


def from_json(d: dict) -> IoMap:
    kinds = {"encoder": Encoder, "analog": Analog, "digital": DigitalIn, "hbridge": HBridge, "unipolar": UnipolarPWM}

    def one(e):
        cls = kinds[e["kind"]]
        args = {k: (tuple(v) if isinstance(v, list) else v) for k, v in e.items() if k in cls.__dataclass_fields__}
        return cls(**args)
    return IoMap(inputs={n: one(e) for n, e in d["inputs"].items()},
                 outputs={n: one(e) for n, e in d["outputs"].items()}, pwm_hz=d["pwm_hz"], doc=d.get("doc", ""))


def _encoder_scale(s: Encoder) -> str:
    if s.units_per_count is None:   # the firmware's COUNTS_TO_RAD, as it was written
        return f"(6.28318530718f / (float){int(s.cpr)}L)"
    return _f(s.units_per_count)


def tick_lines(tick: TickPlan) -> list[str]:
    """The control tick's timer plan, for firmware/main.c (exact integers: the AVR preprocessor's
    double is a 32-bit float)."""
    return [f"/* The control tick (lnoc_codegen/tick.py): h = {tick.h_seconds:.9g} s = {tick.period_cycles:,} cycles, "
            f"{tick.describe()} */",
            f"#define LNOC_TICK_PERIOD_CYCLES {tick.period_cycles}UL",
            f"#define LNOC_TICK_PRESCALER {tick.prescaler}UL",
            f"#define LNOC_TICK_CS {tick.clock_select}   /* TCCR2B clock select */",
            f"#define LNOC_TICK_TOP {tick.top}u   /* OCR2A */",
            f"#define LNOC_TICK_DIVIDER {tick.divider}u   /* compare matches a tick */"]


def render(prefix: str, io: IoMap, signals, n_tunables: int = 0, tick: TickPlan | None = None) -> dict[str, str]:
    """{"lnoc_io.h": ..., "lnoc_io.c": ...} for controller `prefix`; `signals`: the frame's
    signal fields (lnoc_codegen.telemetry.rig_signals), in order; `tick`: the control tick's
    plan (default 1 ms, the plan of h = 0.001)."""
    if tick is None:
        from lnoc_codegen.tick import plan

        tick = plan(1e-3)
    enc = [(n, s) for n, s in io.inputs.items() if isinstance(s, Encoder)]
    adcs = [(n, s) for n, s in io.inputs.items() if isinstance(s, Analog)]
    digs = [(n, s) for n, s in io.inputs.items() if isinstance(s, DigitalIn)]
    outs = list(io.outputs.items())
    bridges = [(k, n, s) for k, (n, s) in enumerate(outs) if isinstance(s, HBridge)]
    stall = bool(enc and bridges)
    mask = sum(1 << int(s.channel[1:]) for _, s in adcs)

    def pwm_call(pin: str, value: str) -> str:
        return f"pwm_write_{iomap.PWM_PINS[pin].lower()}({value})"

    def dir_set(pin: str, high: bool) -> str:
        port, bit = _port(pin)
        return f"PORT{port} |= _BV(P{port}{bit});" if high else f"PORT{port} &= (uint8_t)~_BV(P{port}{bit});"

    def safe_of(s) -> list[str]:
        if isinstance(s, HBridge):
            v = int(math.trunc(s.safe * 255.0 / s.v_supply))
            d1, d2 = s.direction
            if v == 0:
                return [dir_set(d1, False), dir_set(d2, False), pwm_call(s.pwm, "0") + ";"]
            return [dir_set(d2 if v > 0 else d1, False), dir_set(d1 if v > 0 else d2, True),
                    pwm_call(s.pwm, str(min(abs(v), 255))) + ";"]
        return [pwm_call(s.pin, str(min(int(s.safe * 255.0 / s.full_scale), 255))) + ";"]

    safe_lines = [line for _, s in outs for line in safe_of(s)]
    desc = io.describe()
    H = [f"/* lnoc_io.h: how controller {prefix} meets the Arduino UNO.  Written by lnoc build from the",
         " * model's I/O map (lnoc_codegen/iomap.py); DO NOT EDIT.",
         f" * {desc} */",
         "#ifndef LNOC_IO_H", "#define LNOC_IO_H", "#include <avr/io.h>", "#include <stdint.h>", "",
         '#include "config.h"', '#include "model.h"', '#include "telemetry.h"', "",
         f"#define LNOC_PWM_PRESCALER {io.prescaler}   /* Timer0 fast PWM at {io.pwm_hz:g} Hz */",
         f"#define LNOC_IO_ENCODER {1 if enc else 0}", f"#define LNOC_IO_STALL_CHECK {1 if stall else 0}",
         f"#define LNOC_IO_ADC_MASK 0x{mask:02X}u",
         f"#define LNOC_IO_SLOW_READ {1 if adcs else 0}   /* reading waits for ADC conversions */",
         f"#define LNOC_N_TUNABLES {int(n_tunables)}   /* parameters writable over the UART (firmware/params.c) */",
         "", *tick_lines(tick)]
    if enc:
        H += ["#define LNOC_ENC_A_BIT PD2   /* INT0 [D2] */", "#define LNOC_ENC_B_BIT PD3   /* INT1 [D3] */"]
    H += ["",
          "void lnoc_io_init(void);                         /* pins and peripherals; actuators at their safe values */",
          "uint8_t lnoc_io_tick(void);                      /* from the tick interrupt: fault bits (encoder errors) */",
          "uint16_t lnoc_io_encoder_errors(void);           /* illegal quadrature transitions since boot (0: none) */",
          "/* The signal fields of the telemetry sample: inputs, references, rates, applied actuator values\n"
          " * (their safe values when `faulted`). */",
          "void lnoc_io_sample(lnoc_telemetry_sample_t *t, const model_outputs_t *out, uint8_t faulted);",
          "",
          "/* Every actuator to its safe value, for good (until reset).  Inline and register-only, so that",
          " * an interrupt handler can lock while a step runs; lnoc_io_write checks the lock and writes with",
          " * interrupts off, so a lock between its check and its write cannot be undone. */",
          "extern volatile uint8_t lnoc_io_locked;",
          '#include "pwm.h"',
          "__attribute__((always_inline)) static inline void lnoc_io_safe(void)",
          "{", *[f"    {x}" for x in safe_lines], "}",
          "__attribute__((always_inline)) static inline void lnoc_io_lock(void)",
          "{", "    lnoc_io_locked = 1;", "    lnoc_io_safe();", "}", ""]

    n_out = len(outs)
    C = [f"/* lnoc_io.c: the adapter of controller {prefix} (see lnoc_io.h).  Written by lnoc build; DO NOT EDIT. */",
         "#include <avr/interrupt.h>", "#include <avr/io.h>", "", '#include "config.h"', '#include "lnoc_io.h"']
    if enc:
        C.append('#include "encoder.h"')
    if adcs:
        C.append('#include "adc.h"')
    C += ["", "volatile uint8_t lnoc_io_locked;", "model_inputs_t lnoc_io_last_in;",
          f"float lnoc_io_applied[{max(n_out, 1)}];", "uint8_t lnoc_io_bridge_value;"]
    # init
    C += ["", "void lnoc_io_init(void)", "{"]
    for _, s in outs:
        pins = [s.pwm, *s.direction] if isinstance(s, HBridge) else [s.pin]
        for p in pins:
            port, bit = _port(p)
            C.append(f"    DDR{port} |= _BV(DD{port}{bit});   /* [{p}] output */")
    for n, s in digs:
        port, bit = _port(s.pin)
        C.append(f"    DDR{port} &= (uint8_t)~_BV(DD{port}{bit});   /* [{s.pin}] input {n} */")
        C.append(f"    PORT{port} {'|=' if s.pullup else '&='} {'' if s.pullup else '(uint8_t)~'}_BV(P{port}{bit});")
    C.append("    lnoc_io_safe();")
    if outs:
        C.append("    pwm_init();")
    if enc:
        C.append("    encoder_init();")
    if adcs:
        C.append("    adc_init(LNOC_IO_ADC_MASK);")
    C.append("}")
    HOT = []
    # read
    HOT += ["", "static inline void lnoc_io_read(model_inputs_t *in)", "{"]
    for n, s in io.inputs.items():
        if isinstance(s, Encoder):
            off = f" + {_f(s.offset)}" if s.offset else ""
            HOT.append(f"    in->{n} = (float)encoder_count() * {_encoder_scale(s)}{off};   /* counts -> units */")
        elif isinstance(s, Analog):
            ch = int(s.channel[1:])
            off = f" + {_f(s.offset)}" if s.offset else ""
            if s.oversample == 1:
                HOT.append(f"    in->{n} = (float)adc_read({ch}) * {_f(s.scale)}{off};   /* [{s.channel}] codes -> units */")
            else:
                HOT += ["    {", "        uint16_t sum = 0;",
                      f"        for (uint8_t k = 0; k < {s.oversample}; k++) sum += adc_read({ch});",
                      f"        in->{n} = (float)sum * {_f(s.scale / s.oversample)}{off};   /* [{s.channel}] mean of {s.oversample} */",
                      "    }"]
        else:
            port, bit = _port(s.pin)
            HOT.append(f"    in->{n} = (PIN{port} & _BV(PIN{port}{bit})) ? {_f(s.high)} : {_f(s.low)};   /* [{s.pin}] */")
    HOT += ["    lnoc_io_last_in = *in;", "}"]
    # finite
    HOT += ["", "static inline uint8_t lnoc_io_finite1(float x)", "{",
          "    union { float f; uint32_t u; } b = {x};",
          "    return ((b.u >> 23) & 0xFFu) != 0xFFu;", "}", "",
          "static inline uint8_t lnoc_io_finite(const model_outputs_t *out)", "{",
          "    return " + (" && ".join(f"lnoc_io_finite1(out->{n})" for n, _ in outs) or "1") + ";", "}"]
    # write
    HOT += ["", "static inline void lnoc_io_write(const model_outputs_t *out)", "{", "    uint8_t sreg, locked;"]
    for k, (n, s) in enumerate(outs):
        lo, hi = s.bounds()
        HOT += ["    {", f"        float u = out->{n};", f"        if (u > {_f(hi)}) u = {_f(hi)};",
              f"        else if (u < {_f(lo)}) u = {_f(lo)};"]
        if isinstance(s, HBridge):
            d1, d2 = s.direction
            HOT += ["        /* truncation toward zero of 255 u / V: sign(u) floor(255 |u| / V) */",
                  f"        int16_t v = (int16_t)(u * (255.0f / {_f(s.v_supply)}));",
                  "        uint8_t value = (uint8_t)(v < 0 ? -v : v);",
                  "        if (v > 255 || v < -255) value = 255;",
                  "        sreg = SREG;", '        __asm__ __volatile__("cli" ::: "memory");',
                  "        locked = lnoc_io_locked;",
                  "        if (!locked) {",
                  "            if (value == 0) {",
                  f"                {dir_set(d1, False)}", f"                {dir_set(d2, False)}",
                  f"                {pwm_call(s.pwm, '0')};",
                  "            } else {",
                  "                if (v > 0) {",
                  f"                    {dir_set(d2, False)}", f"                    {dir_set(d1, True)}",
                  "                } else {",
                  f"                    {dir_set(d1, False)}", f"                    {dir_set(d2, True)}",
                  "                }",
                  f"                {pwm_call(s.pwm, 'value')};",
                  "            }", "        }"]
            if stall and bridges[0][0] == k:
                HOT.append("        lnoc_io_bridge_value = locked ? 0 : value;")
        else:
            HOT += [f"        uint8_t value = (uint8_t)(u * (255.0f / {_f(s.full_scale)}));",
                  "        sreg = SREG;", '        __asm__ __volatile__("cli" ::: "memory");',
                  "        locked = lnoc_io_locked;",
                  f"        if (!locked) {pwm_call(s.pin, 'value')};"]
        HOT += ["        SREG = sreg;", f"        lnoc_io_applied[{k}] = locked ? {_f(s.safe)} : u;", "    }"]
    if not outs:
        HOT += ["    (void)out; (void)sreg; (void)locked;"]
    HOT.append("}")
    # check (stall)
    HOT += ["", "static inline uint8_t lnoc_io_check(void)", "{"]
    if stall:
        HOT += ["    /* stuck shaft or dead encoder: the bridge drives >= LNOC_STALL_FRACTION of its supply and",
              "     * the encoder shows no edge for LNOC_STALL_MS; compared on the PWM value, an integer */",
              "    static uint16_t last_edges, quiet_steps;",
              "    uint16_t edges = encoder_edges();",
              "    if (lnoc_io_bridge_value < (uint8_t)(255.0f * LNOC_STALL_FRACTION) || edges != last_edges) quiet_steps = 0;",
              "    else if (quiet_steps < 0xFFFF) quiet_steps++;",
              "    last_edges = edges;",
              "    /* LNOC_STALL_MS in periods, at least one */",
              "    const uint16_t limit = (uint16_t)((LNOC_STALL_MS * (F_CPU / 1000UL) + LNOC_TICK_PERIOD_CYCLES / 2u) / LNOC_TICK_PERIOD_CYCLES);",
              "    return quiet_steps >= (limit ? limit : 1u) ? LNOC_FLAG_FAULT_STALL : 0;"]
    else:
        HOT.append("    return 0;")
    HOT.append("}")
    C += ["", "uint8_t lnoc_io_tick(void)", "{",
          "    return encoder_tick() ? LNOC_FLAG_ENCODER_ERROR : 0;" if enc else "    return 0;", "}", "",
          "uint16_t lnoc_io_encoder_errors(void)", "{",
          "    return encoder_illegal;   /* in the tick interrupt: a plain read is atomic there */" if enc else "    return 0;",
          "}"]
    H += ["/* The step's I/O, inline: the runtime calls them once a step, in its own translation unit.",
          " * lnoc_io_read: sensors -> the controller's inputs (kept for telemetry); lnoc_io_finite: 1 when",
          " * every u is finite; lnoc_io_write: u -> actuators, clamped to the limits, nothing once locked;",
          " * lnoc_io_check: the fault bits the I/O finds after a write (stall). */",
          "extern model_inputs_t lnoc_io_last_in;", f"extern float lnoc_io_applied[{max(n_out, 1)}];",
          "extern uint8_t lnoc_io_bridge_value;",
          *(['#include "encoder.h"'] if enc else []), *(['#include "adc.h"'] if adcs else []),
          *HOT, "", "#endif", ""]
    # sample
    out_index = {n: k for k, (n, _) in enumerate(outs)}
    C += ["", "void lnoc_io_sample(lnoc_telemetry_sample_t *t, const model_outputs_t *out, uint8_t faulted)", "{"]
    for sgl in signals:
        if sgl.role == "input":
            C.append(f"    t->{sgl.name} = lnoc_io_last_in.{sgl.source};")
        elif sgl.role in ("reference", "rate"):
            C.append(f"    t->{sgl.name} = out->{sgl.source};")
        else:
            k = out_index[sgl.source]
            C.append(f"    t->{sgl.name} = faulted ? {_f(outs[k][1].safe)} : lnoc_io_applied[{k}];")
    C += ["    (void)out; (void)faulted;", "}", ""]
    return {"lnoc_io.h": "\n".join(H), "lnoc_io.c": "\n".join(C)}


def write(out_dir: str | Path, prefix: str, io: IoMap, signals, n_tunables: int = 0,
          tick: TickPlan | None = None) -> list[Path]:
    """Writes lnoc_io.h, lnoc_io.c and lnoc_io.json into out_dir (unchanged files are not
    rewritten, so make does not rebuild them); returns the paths."""
    out_dir = Path(out_dir)
    files = render(prefix, io, signals, n_tunables, tick)
    files["lnoc_io.json"] = json.dumps({"model": prefix, "io": to_json(io),
                                        "signals": [s.__dict__ for s in signals]}, indent=2) + "\n"
    paths = []
    for name, text in files.items():
        p = out_dir / name
        if not p.exists() or p.read_text() != text:
            p.write_text(text)
        paths.append(p)
    return paths
