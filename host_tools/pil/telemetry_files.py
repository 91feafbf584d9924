"""Emit the firmware's generated adapter (lnoc_io.h/.c/.json, from the model's I/O map) and
telemetry packer (MODEL_telemetry.h/.c/.json, the frame of the controller's own signals)
next to a generated controller:  python -m host_tools.pil.telemetry_files GEN_DIR MODEL

`lnoc build` runs this after generating the controller; the firmware Makefile runs it when
GEN_DIR has no adapter yet (the model by name if it loads, else the default rig).  The
schema also goes into the schema registry by its id (host_tools.logger.registry:
build/telemetry/ and ~/.cache/lnoc/telemetry/), where `lnoc log` finds it without --schema."""
from __future__ import annotations

import json
import pathlib
import sys

from . import header


def model_hash(gen_dir: pathlib.Path, model: str) -> str:
    meta = gen_dir / f"{model}.json"
    if not meta.exists():
        return ""
    d = json.loads(meta.read_text())
    return str((d.get("meta") or {}).get("hash", d.get("model_hash", "")))


def report_meta(model) -> dict:
    """What lnoc report measures the frames against, from the model (the schema's meta carries it
    into the log's sidecar, host_tools/report/settings.py): T and Q of J (3.3) -- the law's, or its
    scenario's `performance` --, the estimates' true values where the scenario knows them, and the
    units of the plant's input.  {} without a model (generated C alone)."""
    if model is None:
        return {}
    # imported here: the SIL's modules take ~1.6 s (sympy, the C build), which the Makefile's run of
    # this module for generated C alone (no model) does not need
    from host_tools.scenario import scenario_of
    from host_tools.sil.report import performance_params

    sc = scenario_of(model)
    T, Q = performance_params(model, sc)
    return {"performance": {"T": float(T), "Q": float(Q)},
            "true_values": {k: float(v) for k, v in dict(sc.true_values).items()}}


def emit(gen_dir: pathlib.Path, name: str, model=None):
    """Writes the adapter and the packer into gen_dir; returns (schema, I/O map, note): the
    note says when the map is the default rig because the model has none."""
    from lnoc_codegen.backends import uno

    gen_dir = pathlib.Path(gen_dir)
    hdr = header.parse(gen_dir / f"{name}.h")
    io, note = uno.resolve_io(model, hdr.interface)
    schema, _ = uno.emit(gen_dir, hdr.interface, io, model_hash(gen_dir, name), report_meta(model))
    from host_tools.logger.registry import register

    register(schema)
    return schema, io, note


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        sys.exit(__doc__.splitlines()[0])
    gen_dir, name = pathlib.Path(argv[0]), argv[1]
    model = None
    try:
        from lnoc_codegen.loader import load

        model = load(name)
    except Exception:   # generated C alone (no model by that name): the default rig
        model = None
    emit(gen_dir, name, model)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
