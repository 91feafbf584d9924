"""The firmware's telemetry frame of any controller, from its own signals.

The frame is made from the generated controller's interface (`<name>.interface.json`)
and its I/O map (lnoc_codegen.iomap): no field is particular to a plant.

    tick                           u32   the control period of the sampled step
    <input>            [unit]      f32   every controller input, as the sensor gave it
    <y>_d              [unit]      f32   every reference y_d, named after the input that measures y
    <rate_name>        [unit/s]    f32   the differentiator's estimate of y' (outputs dy1...), named
                                         by the I/O map's rate_name (default <y>_dot_e)
    <u>                [unit]      f32   every actuator value as applied (the safe value on a fault)
    <estimates>        [1]         f32   the auxiliary system's estimates
    cycles_last, cycles_max, overruns, dropped_frames   u16   firmware counters
    flags                          u8    status bits (FLAG_BITS)

Naming is what lets tools that know no plant read a log (docs/telemetry.md): the
report pairs a column `X` with `X_d` (output and reference), takes the `roles`
of the schema's meta when it has the schema, and units from the column headers.
The thesis's DC motor (theta, theta_d, omega_e, u) is the frame this makes for
dc_motor with the rig of iomap.dc_motor_rig, field for field.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry.schema import Field, Schema

# The status byte of lnoc's firmware, bit 0 first: the one definition.  The firmware's generated
# adapter (lnoc_io.h, LNOC_FLAG_<NAME>) and every host tool take the bits from here.
FLAG_BITS = ("running", "saturated", "fault_nonfinite", "fault_stall", "encoder_error", "tx_dropped", "wdt_reset",
             "fault_overrun")
FAULT_BITS = ("fault_nonfinite", "fault_stall", "encoder_error", "fault_overrun")

# A controller with tunables (LnocModel.tunable) also reports the parameter writes it took and
# refused (docs/tuning.md): the revision (+1 a set applied), the id of the last request applied,
# and the refusals by reason.
PARAM_REJECT_REASONS = ("crc", "frame", "schema", "field", "value", "overflow")
PARAM_FIELDS = (
    Field("param_rev", "u16", "1", doc="parameter revision: +1 for every parameter set applied"),
    Field("param_req", "u8", "1", doc="request id of the last parameter set applied"),
) + tuple(Field(f"param_rej_{r}", "u16", "1", doc=f"parameter writes refused: {r}") for r in PARAM_REJECT_REASONS)

COUNTERS = (
    Field("cycles_last", "u16", "cycles", doc="CPU cycles of the last control step"),
    Field("cycles_max", "u16", "cycles", doc="largest step so far in CPU cycles"),
    Field("overruns", "u16", "1", doc="steps still running at the next tick (cumulative)"),
    Field("dropped_frames", "u16", "1", doc="telemetry frames that did not fit the TX ring (cumulative)"),
)


@dataclasses.dataclass(frozen=True)
class Signal:
    """One signal field of the frame and where the firmware takes it from:
    role "input" (source: the controller input), "reference" / "rate" (source: the
    controller output field), "actuator" (source: the controller output u it applies)."""

    name: str
    unit: str
    role: str
    source: str
    doc: str = ""


def _unit_of(struct: dict, name: str) -> str:
    for f in struct.get("fields", []):
        if f["name"] == name:
            return f.get("unit") or "1"
    return "1"


def rig_signals(interface: dict, rate_names: dict | None = None) -> list[Signal]:
    """The signal fields of the frame, in order.  rate_names: controller input -> the name of
    its rate estimate (the I/O map's rate_name), default `<input>_dot_e`."""
    rate_names = rate_names or {}
    ins, outs = interface["structs"]["inputs"], interface["structs"]["outputs"]
    sig = interface["signals"]
    out_names = [f["name"] for f in outs["fields"]]
    ys = sig.get("y") or [None] * len(sig["ref0"])
    res = [Signal(f["name"], f.get("unit") or "1", "input", f["name"], f"controller input {f['name']}")
           for f in ins["fields"]]
    for k, (ref, y) in enumerate(zip(sig["ref0"], ys)):
        name = f"{y}_d" if y else (f"y_{k}_d" if len(ys) > 1 else "y_d")
        res.append(Signal(name, _unit_of(outs, ref), "reference", ref, f"reference y_d of {y or 'output ' + str(k)}"))
    # the differentiator's first-derivative estimates: outputs dy1 (one output) or dy1_<k>
    for k, y in enumerate(ys):
        src = "dy1" if len(ys) == 1 else f"dy1_{k}"
        if src in out_names:
            base = y or (f"y_{k}" if len(ys) > 1 else "y")
            res.append(Signal(rate_names.get(y) or f"{base}_dot_e", _unit_of(outs, src), "rate", src,
                              f"rate of {base} from the tracking differentiator (3.16)"))
    for u in sig["u"]:
        res.append(Signal(u, _unit_of(outs, u), "actuator", u, f"applied {u} (saturated, limited; safe value on a fault)"))
    names = [s.name for s in res]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ModelError("io.inputs.*.rate_name", f"telemetry field {dup[0]!r} would appear twice",
                         "rename the signal or give the I/O map a distinct rate_name")
    return res


def rig_schema(interface: dict, rate_names: dict | None = None, flag_bits: Sequence[str] = FLAG_BITS,
               model_hash: str = "") -> Schema:
    """The firmware's frame for the controller of `interface`."""
    sigs = rig_signals(interface, rate_names)
    estimates = list(interface.get("estimates", []))
    bad = [e for e in estimates if not str(e).isidentifier()]
    if bad:
        raise ModelError("telemetry.estimates", f"{bad[0]!r} is not a C identifier", "use the state field names")
    fields = [Field("tick", "u32", "ticks", doc="control-step counter (one tick = h)")]
    fields += [Field(s.name, "f32", s.unit, doc=s.doc) for s in sigs]
    fields += [Field(e, "f32", "1", doc="estimate of the auxiliary system") for e in estimates]
    fields += list(COUNTERS)
    tun = interface.get("tunables") or []
    if tun:
        fields += list(PARAM_FIELDS)
    fields.append(Field("flags", "u8", "bits", doc="status bits", bits=tuple(flag_bits)))
    roles = {}
    for s in sigs:
        roles.setdefault(s.role + "s", []).append(s.name)
    roles["estimates"] = estimates
    # pairs of (measured, reference) for the tracking error e = y_d - y
    roles["tracking"] = [[y, f"{y}_d"] for y in (interface["signals"].get("y") or []) if y]
    meta = {"model": interface.get("prefix", interface.get("model", "")),
            "tick_period_s": float(interface.get("h_seconds", 0.001)),
            "u_max": float(interface.get("u_max", 0.0)), "roles": roles}
    if tun:
        meta["tunables"] = [{k: t[k] for k in ("id", "path", "field", "lo", "hi", "default")} for t in tun]
    if model_hash:
        meta["model_hash"] = model_hash
    return Schema(name=meta["model"], fields=tuple(fields), meta=meta)


FIXED = ("seq", "t", "segment", "tick") + tuple(f.name for f in COUNTERS + PARAM_FIELDS) + ("flags",)


def roles_from_names(names: Sequence[str]) -> dict:
    """The roles of a frame's (or a CSV's) columns when only their names are known, by the
    naming of rig_signals: `X` with `X_d` is a tracked output and its reference; a name ending
    in `_e` a rate estimate; `u` or `u_<k>` an actuator; what else is not a firmware field, an
    estimate."""
    names = list(names)
    tracking = [[n, f"{n}_d"] for n in names if f"{n}_d" in names]
    refs = {r for _, r in tracking}
    rates = [n for n in names if n.endswith("_e") and n not in FIXED]
    actuators = [n for n in names if n == "u" or (n.startswith("u_") and n[2:].isdigit())]
    taken = set(FIXED) | refs | set(rates) | set(actuators) | {y for y, _ in tracking}
    return {"inputs": [y for y, _ in tracking], "references": sorted(refs, key=names.index), "rates": rates,
            "actuators": actuators, "estimates": [n for n in names if n not in taken], "tracking": tracking}


def roles_of(schema: Schema) -> dict:
    """The schema's roles (its meta, for frames of rig_schema), else from its field names."""
    roles = schema.meta.get("roles") if isinstance(schema.meta, dict) else None
    return roles if roles else roles_from_names([f.name for f in schema.fields])
