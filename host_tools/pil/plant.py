"""The PIL's plant: the model's own (or its scenario's) plant as C, coupled to the simulated
ATmega328P through the peripherals of the model's I/O map.

`write(model, io, out_dir)` writes pil_plant.c: the C plant of the SIL's C closed loop
(host_tools/sil/cloop_plant.py: the sympy plant printed as C with RK4, or a registered plant
such as the reference DC motor of docs/reference-motor.md, host_tools/pil/motor.c) and the
peripheral tables pil.c reads (host_tools/pil/pil_plant.h):

    encoder   the count floor((v - offset) / units_per_count) as quadrature edges on D2/D3
    analog    (v - offset) / gain volts, in millivolts, on the ADC channel's input IRQ
    digital   the pin high when v >= (low + high) / 2
    hbridge   PWM value (OCR0x while COM0x1 is set, else the pin level) and the sign of the
              direction pins: applied = sign v_supply value / 255
    unipolar  applied = full_scale value / 255

A plant the PIL cannot simulate (a Python plant factory, a sensor the I/O map does not
have) is refused with the field and the fix before anything runs.
"""
from __future__ import annotations

import hashlib
import math
import pathlib

from lnoc_codegen import iomap
from lnoc_codegen.errors import ModelError

PORT_ADDR = {"B": (0x23, 0x24, 0x25), "C": (0x26, 0x27, 0x28), "D": (0x29, 0x2A, 0x2B)}   # PIN, DDR, PORT
TCCR0A, OCR0A, OCR0B = 0x44, 0x47, 0x48
COM0A1, COM0B1 = 7, 5


def _pin(pin: str) -> tuple[int, int, int]:
    """(PIN address, PORT address, bit) of an UNO pin."""
    port, bit = iomap.PINS[pin]
    pin_a, _, port_a = PORT_ADDR[port]
    return pin_a, port_a, bit


def c_plant_for(model, program, scenario):
    """The scenario's plant as C, with the truth of every controller input (before any sensor)."""
    from host_tools.sil.cloop_plant import c_plant

    plant = scenario.plant
    if plant is not None and not isinstance(plant, str):
        raise ModelError("scenario.plant", f"{plant!r} is a Python plant factory, which the PIL cannot run in C",
                         "use None (the model's own sympy plant, emitted as C) or a registered plant "
                         "(reference_dc_motor)")
    return c_plant(model, program, scenario)


def render(cp, io: iomap.IoMap, input_names: list[str], output_names: list[str]) -> str:
    ins, outs = [], []
    for name in input_names:
        s = io.inputs[name]
        if isinstance(s, iomap.Encoder):
            num, den = (float(s.cpr), 2.0 * math.pi) if s.units_per_count is None else (1.0, float(s.units_per_count))
            ins.append(f"{{PIL_ENCODER, {num!r}, {den!r}, {float(s.offset)!r}, 0, 0, 0, 0, 0.0, 0.0}}")
        elif isinstance(s, iomap.Analog):
            ins.append(f"{{PIL_ANALOG, {float(s.gain)!r}, {float(s.vref)!r}, {float(s.offset)!r}, "
                       f"{int(s.channel[1:])}, 0, 0, 0, 0.0, 0.0}}")
        else:
            pa, _, bit = _pin(s.pin)
            port = iomap.PINS[s.pin][0]
            ins.append(f"{{PIL_DIGITAL, 0.0, 0.0, 0.0, 0, '{port}', 0x{pa:02X}, {bit}, {float(s.low)!r}, {float(s.high)!r}}}")
    for name in output_names:
        s = io.outputs[name]
        pwm = s.pwm if isinstance(s, iomap.HBridge) else s.pin
        ch = iomap.PWM_PINS[pwm]
        ocr, com = (OCR0A, COM0A1) if ch == "A" else (OCR0B, COM0B1)
        _, pwm_port, pwm_bit = _pin(pwm)
        if isinstance(s, iomap.HBridge):
            _, d1p, d1b = _pin(s.direction[0])
            _, d2p, d2b = _pin(s.direction[1])
            outs.append(f"{{PIL_HBRIDGE, {float(s.v_supply)!r}, 0x{ocr:02X}, {com}, 0x{pwm_port:02X}, {pwm_bit}, "
                        f"0x{d1p:02X}, {d1b}, 0x{d2p:02X}, {d2b}}}")
        else:
            outs.append(f"{{PIL_UNIPOLAR, {float(s.full_scale)!r}, 0x{ocr:02X}, {com}, 0x{pwm_port:02X}, {pwm_bit}, "
                        "0, 0, 0, 0}")
    x0 = ", ".join(repr(float(v)) for v in cp.x0)
    return f"""/* pil_plant.c: the PIL's plant ({cp.kind}) and peripherals.  Written by lnoc pil; DO NOT EDIT.
 * I/O map: {io.describe()} */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "pil_plant.h"

{cp.code}
const int pil_nx = {cp.n_x}, pil_nu = {cp.n_u}, pil_ny = {cp.n_y}, pil_ns = {len(input_names)};
const double pil_x0[] = {{{x0}}};
const char *const pil_kind = "{cp.kind}";
const pil_input_t pil_inputs[] = {{{", ".join(ins)}}};
const pil_output_t pil_outputs[] = {{{", ".join(outs)}}};

void pil_plant_advance(double *x, const double *applied, double dt) {{ cl_plant_advance(x, applied, dt, 1); }}
void pil_plant_truth(const double *x, double *s) {{ cl_plant_truth(x, s); }}
void pil_plant_output(const double *x, double *y) {{ cl_plant_output(x, y); }}
"""


def write(cp, io: iomap.IoMap, input_names, output_names, out_dir: pathlib.Path) -> tuple[pathlib.Path, str]:
    """pil_plant.c in out_dir (rewritten only when it changes); returns (path, content hash)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    text = render(cp, io, list(input_names), list(output_names))
    path = out_dir / "pil_plant.c"
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return path, hashlib.sha256(text.encode()).hexdigest()[:12]
