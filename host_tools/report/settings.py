"""What `lnoc report` measures a log against: T and Q of J (3.3), u_max, the tick period, the
columns' units and roles and the estimates' true values.

From `--model` (the law's T and Q or its scenario's `performance`, its saturation and h, its
scenario's true values, the units of its frame), else from the log's own schema, which lnoc log
writes beside the CSV (host_tools/logger/sidecar.py: RUN.schema.json, its meta from the generated
firmware's schema), never from another model.  A log with neither is measured with the old
placeholders (T = 0.001 s, Q = 1000, u_max = 7), and `source` and a warning say so.  --T, --Q,
--u-max and --tick-period override any of them.
"""
from __future__ import annotations

from host_tools.logger import sidecar
from host_tools.pil.telemetry_files import report_meta

PLACEHOLDERS = {"T": 0.001, "Q": 1000.0, "u_max": 7.0, "tick_period_s": 0.001}
NO_SOURCE = ("neither --model nor a schema beside the log (RUN.schema.json, written by lnoc log): J uses "
             "T = 0.001 s and Q = 1000 and saturation is |u| >= 7, placeholders; give --model")


def _from_schema_doc(doc: dict) -> dict:
    meta = doc.get("meta") or {}
    perf = meta.get("performance") or {}
    fields = [f for f in doc.get("fields", []) if isinstance(f, dict) and "name" in f]
    out = {"model": meta.get("model") or doc.get("name"),
           "units": {f["name"]: f.get("unit", "") for f in fields},
           "roles": meta.get("roles") or {}, "true_values": dict(meta.get("true_values") or {})}
    for key, value in (("T", perf.get("T")), ("Q", perf.get("Q")), ("u_max", meta.get("u_max")),
                       ("tick_period_s", meta.get("tick_period_s"))):
        if value is not None and float(value) > 0:
            out[key] = float(value)
    return out


def _from_model(model) -> dict:
    meta = report_meta(model)
    out = {"model": model.name, "T": meta["performance"]["T"], "Q": meta["performance"]["Q"],
           "tick_period_s": float(model.h), "true_values": meta["true_values"]}
    if model.saturation:
        out["u_max"] = float(model.saturation)
    return out


def resolve(csv_paths, model=None, model_ref: str | None = None, overrides: dict | None = None) -> dict:
    """The settings of a report on `csv_paths` (the first log's schema when no model is given)."""
    found = sidecar.read(csv_paths[0]) if csv_paths else None
    logged = _from_schema_doc(found[0]) if found else {}
    if model is not None:   # the model's numbers; the units and roles of the frames as logged
        s, source = {"units": logged.get("units", {}), "roles": logged.get("roles", {}), **_from_model(model)}, \
            f"--model {model_ref or model.name}"
    else:
        s, source = (logged, f"schema {found[1]}") if found else ({}, "none")
    out = {"source": source, **{k: s.get(k, v) for k, v in PLACEHOLDERS.items()},
           "model": s.get("model"), "units": s.get("units", {}), "roles": s.get("roles", {}),
           "true_values": s.get("true_values", {})}
    missing = [k for k in PLACEHOLDERS if k not in s]
    for k, v in (overrides or {}).items():
        if v is not None:
            out[k] = float(v)
            if k in missing:
                missing.remove(k)
    out["placeholders"] = missing            # what no source gave (the old defaults are used)
    out["warnings"] = [NO_SOURCE] if source == "none" and missing else (
        [f"{', '.join(missing)} not in {source}: placeholders used ({', '.join(f'{k} = {PLACEHOLDERS[k]:g}' for k in missing)})"]
        if missing else [])
    return out


__all__ = ["resolve", "PLACEHOLDERS"]
