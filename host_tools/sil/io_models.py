"""The SIL's sensors and actuators from a model's I/O map (lnoc_codegen.iomap): what the
firmware's adapter and the PIL harness's peripherals do, in the host's double arithmetic.

    encoder   value = floor((v - offset) / units_per_count) units_per_count + offset
    analog    code = min(floor(1024 (v - offset) / gain / vref), 1023), clamped at 0;
              value = code gain vref / 1024 + offset (oversampling a noise-free value changes nothing)
    digital   high when v >= (low + high) / 2
    hbridge   u clamped to the limits, value = min(floor(255 |u| / v_supply), 255),
              applied = sign(u) v_supply value / 255
    unipolar  u clamped to the limits, value = floor(255 u / full_scale), applied = full_scale value / 255

A non-finite u is applied as the output's safe value (the firmware's fault path).  They
apply to the model's own plant (scenario plant None) when the model declares an I/O map;
a registered plant (reference_dc_motor) models its own hardware.
"""
from __future__ import annotations

import math

from lnoc_codegen import iomap


class IoModels:
    def __init__(self, io: iomap.IoMap, input_names, output_names):
        self.io = io
        self.inputs = [(n, io.inputs[n]) for n in input_names]
        self.outputs = [(n, io.outputs[n]) for n in output_names]

    def apply(self, u) -> list:
        out = []
        for (name, s), v in zip(self.outputs, u):
            lo, hi = s.bounds()
            v = float(v)
            if not math.isfinite(v):
                v = float(s.safe)
            v = min(max(v, lo), hi)
            if isinstance(s, iomap.HBridge):
                value = min(math.floor(255.0 * abs(v) / s.v_supply), 255)
                sign = 1 if v > 0 else (-1 if v < 0 else 0)
                out.append(sign * s.v_supply * value / 255.0)
            else:
                value = min(math.floor(255.0 * v / s.full_scale), 255)
                out.append(s.full_scale * value / 255.0)
        return out

    def sense(self, truth: dict) -> dict:
        res = dict(truth)
        for name, s in self.inputs:
            v = float(truth[name])
            if not math.isfinite(v):
                res[name] = v
            elif isinstance(s, iomap.Encoder):
                if s.units_per_count is None:
                    count = math.floor((v - s.offset) * s.cpr / (2.0 * math.pi))
                else:
                    count = math.floor((v - s.offset) / s.units_per_count)
                res[name] = count * s.scale + s.offset
            elif isinstance(s, iomap.Analog):
                volts = (v - s.offset) / s.gain
                code = 0 if volts <= 0 else min(math.floor(volts / s.vref * 1024.0), 1023)
                res[name] = code * s.scale + s.offset
            else:
                res[name] = s.high if v >= 0.5 * (s.low + s.high) else s.low
        return res

    # -- C (the SIL's C closed loop, host_tools/sil/cloop_plant.py) --------------------
    def c_apply(self) -> str:
        lines = []
        for k, (_, s) in enumerate(self.outputs):
            lo, hi = s.bounds()
            lines += ["    {", f"        double v = u[{k}];", f"        if (!isfinite(v)) v = {float(s.safe)!r};",
                      f"        if (v < {float(lo)!r}) v = {float(lo)!r};", f"        if (v > {float(hi)!r}) v = {float(hi)!r};"]
            if isinstance(s, iomap.HBridge):
                full = float(s.v_supply)
                lines += [f"        double value = floor(255.0 * fabs(v) / {full!r});",
                          "        if (value > 255.0) value = 255.0;",
                          "        int sign = v > 0 ? 1 : (v < 0 ? -1 : 0);",
                          f"        applied[{k}] = sign * {full!r} * value / 255.0;"]
            else:
                full = float(s.full_scale)
                lines += [f"        double value = floor(255.0 * v / {full!r});",
                          "        if (value > 255.0) value = 255.0;",
                          f"        applied[{k}] = {full!r} * value / 255.0;"]
            lines.append("    }")
        return "\n".join(lines)

    def c_sense(self) -> str:
        """C that quantises cl_meas[i] (the truth) in place."""
        lines = []
        for i, (_, s) in enumerate(self.inputs):
            lines += ["    {", f"        double v = cl_meas[{i}];", "        if (isfinite(v)) {"]
            if isinstance(s, iomap.Encoder):
                if s.units_per_count is None:
                    lines.append(f"            double count = floor((v - {float(s.offset)!r}) * {float(s.cpr)!r} "
                                 f"/ (2.0 * M_PI));")
                else:
                    lines.append(f"            double count = floor((v - {float(s.offset)!r}) / {float(s.units_per_count)!r});")
                lines.append(f"            cl_meas[{i}] = count * {s.scale!r} + {float(s.offset)!r};")
            elif isinstance(s, iomap.Analog):
                lines += [f"            double volts = (v - {float(s.offset)!r}) / {float(s.gain)!r};",
                          f"            double code = volts <= 0.0 ? 0.0 : floor(volts / {float(s.vref)!r} * 1024.0);",
                          "            if (code > 1023.0) code = 1023.0;",
                          f"            cl_meas[{i}] = code * {s.scale!r} + {float(s.offset)!r};"]
            else:
                mid = 0.5 * (float(s.low) + float(s.high))
                lines.append(f"            cl_meas[{i}] = v >= {mid!r} ? {float(s.high)!r} : {float(s.low)!r};")
            lines += ["        }", "    }"]
        return "\n".join(lines)


def io_models_for(model, program) -> IoModels | None:
    """The I/O map's models when the model declares one, else None."""
    io = getattr(model, "io", None)
    if io is None:
        return None
    ins, outs = [i.name for i in program.inputs], list(program.u_names)
    return IoModels(iomap.validate_io(io, ins, outs), ins, outs)
