"""The DC-motor telemetry schema of the thesis's experiment (section 3.6, Figs. 3.11/3.14)."""
from __future__ import annotations

from collections.abc import Sequence

from lnoc_codegen.errors import ModelError
from lnoc_codegen.telemetry.rig import FLAG_BITS  # noqa: F401  (the one definition of the status bits)
from lnoc_codegen.telemetry.schema import Field, Schema

# the thesis's estimates, (3.18)'s -c1, c3, c2: dc_motor_thesis's (and dc_motor's before issue 25);
# DC_MOTOR_ESTIMATES: the shipped dc_motor's (-c1, the friction forward and backward, c2, the dead-zone's)
DEFAULT_ESTIMATES = ("W1_0_0", "W1_0_1", "W2_0_0")
DC_MOTOR_ESTIMATES = ("W1_0_0", "W1_0_1", "W1_0_2", "W2_0_0", "Wd_0_0")


def dc_motor_schema(estimates: Sequence[str] = DEFAULT_ESTIMATES, name: str = "dc_motor",
                    tick_period_s: float = 0.001, u_max: float = 7.0, model_hash: str = "",
                    flag_bits: Sequence[str] = FLAG_BITS) -> Schema:
    """Schema of the firmware's frame: time, angles, input, estimates, timing and status."""
    bad = [e for e in estimates if not str(e).isidentifier()]
    if bad:
        raise ModelError("telemetry.estimates", f"{bad[0]!r} is not a C identifier", "use the state field names")
    fields = [
        Field("tick", "u32", "ticks", doc="control-step counter (one tick = h)"),
        Field("theta", "f32", "rad", doc="motor angle from the encoder"),
        Field("theta_d", "f32", "rad", doc="desired angle y_d"),
        Field("omega_e", "f32", "rad/s", doc="angular velocity from the tracking differentiator (3.16)"),
        Field("u", "f32", "V", doc="applied (saturated) input"),
    ]
    fields += [Field(e, "f32", "1", doc="parameter estimate of the auxiliary system (3.8)") for e in estimates]
    fields += [
        Field("cycles_last", "u16", "cycles", doc="CPU cycles of the last control step"),
        Field("cycles_max", "u16", "cycles", doc="largest step so far in CPU cycles"),
        Field("overruns", "u16", "1", doc="steps still running at the next tick (cumulative)"),
        Field("dropped_frames", "u16", "1", doc="telemetry frames that did not fit the TX ring (cumulative)"),
        Field("flags", "u8", "bits", doc="status bits", bits=tuple(flag_bits)),
    ]
    meta = {"model": name, "tick_period_s": tick_period_s, "u_max": u_max}
    if model_hash:
        meta["model_hash"] = model_hash
    return Schema(name=name, fields=tuple(fields), meta=meta)


def schema_from_metadata(meta: dict) -> Schema:
    """Build the DC-motor schema from a generated controller's metadata (`<name>.json` of
    `lnoc generate`): `name`, `h`, `u_max`, the states flagged `estimate` (in order) and
    `meta.hash`.  A controller without estimates (PID) gets a frame without them."""
    if "estimates" in meta:
        estimates = [e if isinstance(e, str) else e["name"] for e in meta["estimates"]]
    else:
        estimates = [s["name"] for s in meta.get("states", []) if isinstance(s, dict) and s.get("estimate")]
    inner = meta.get("meta") or {}
    return dc_motor_schema(estimates=estimates, name=meta.get("name", "dc_motor"),
                           tick_period_s=float(meta.get("h", 0.001)), u_max=float(meta.get("u_max", 7.0)),
                           model_hash=str(inner.get("hash", meta.get("model_hash", ""))))
