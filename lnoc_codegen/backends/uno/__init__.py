"""The Arduino UNO backend: the firmware's generated adapter (lnoc_io.h/.c/.json) and the
telemetry frame of a controller, from its interface and its I/O map (lnoc_codegen.iomap).

    io = resolve_io(model, interface)        # the model's map, or the thesis's rig; validated
    schema, paths = emit(gen_dir, interface, io)
"""
from __future__ import annotations

from pathlib import Path

from lnoc_codegen import iomap, tick
from lnoc_codegen.backends.uno import adapter
from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry import emit_telemetry, rig_schema, rig_signals

DEFAULT_RIG_NOTE = ("no I/O map in the model: the thesis's DC-motor rig (encoder on D2/D3, 1040 counts/rev; "
                    "H-bridge PWM on D6, direction D7/D8, 12 V)")


def controller_names(interface: dict) -> tuple[list[str], list[str]]:
    """(controller inputs, controller outputs u) of a generated controller."""
    return [f["name"] for f in interface["structs"]["inputs"]["fields"]], list(interface["signals"]["u"])


def resolve_io(model, interface: dict) -> tuple[iomap.IoMap, str | None]:
    """(validated I/O map, a note when it is the default rig).  A model without a map gets the
    thesis's rig when it has one input and one output; otherwise an error naming model.io."""
    ins, outs = controller_names(interface)
    return resolve_io_for(model, interface["prefix"], ins, outs)


def resolve_io_for(model, name: str, ins: list, outs: list) -> tuple[iomap.IoMap, str | None]:
    """resolve_io for controller `name` with inputs `ins` and outputs `outs`."""
    io = getattr(model, "io", None) if model is not None else None
    note = None
    if io is None:
        if len(ins) != 1 or len(outs) != 1:
            raise ModelError("io", f"{name} has controller inputs {ins} and outputs {outs} and no I/O "
                                   "map, and the default rig (one encoder, one H-bridge) has one of each",
                             "give the model io=IoMap(inputs={...}, outputs={...}) (lnoc_codegen.iomap)")
        io = iomap.dc_motor_rig(ins[0], outs[0])
        note = DEFAULT_RIG_NOTE
    return iomap.validate_io(io, ins, outs), note


def rate_names(io: iomap.IoMap) -> dict:
    return {n: s.rate_name for n, s in io.inputs.items() if s.rate_name}


def schema(interface: dict, io: iomap.IoMap, model_hash: str = ""):
    return rig_schema(interface, rate_names(io), model_hash=model_hash)


def emit(gen_dir: str | Path, interface: dict, io: iomap.IoMap, model_hash: str = "", meta: dict | None = None):
    """Writes the adapter and the telemetry packer (<prefix>_telemetry.h/.c/.json) into gen_dir;
    ModelError("h", ...) when the control tick cannot make the controller's period.  `meta`: more
    of the schema's meta (the caller's: what a report measures the frames against)."""
    prefix = interface["prefix"]
    plan = tick.plan(interface["h_seconds"])
    sch = schema(interface, io, model_hash)
    sch.meta.update(meta or {})
    paths = adapter.write(gen_dir, prefix, io, rig_signals(interface, rate_names(io)),
                          len(interface.get("tunables") or []), plan)
    paths += emit_telemetry(sch, Path(gen_dir), prefix=prefix, period_s=None) or []
    return sch, paths
