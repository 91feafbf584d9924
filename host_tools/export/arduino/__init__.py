"""`lnoc export arduino`: the generated controller as an Arduino library, in the
Arduino library specification's layout (1.5 format), also a PlatformIO library:

    DIR/<Lib>/library.properties    name, version, author, ... architectures=avr, includes
    DIR/<Lib>/library.json          PlatformIO ("platforms": "*": its dependency finder drops a
                                    library whose library.properties says avr otherwise)
    DIR/<Lib>/src/<model>.h/.c      the generated controller (float)
    DIR/<Lib>/src/<Lib>.h/.cpp      a small C++ class around it (begin, compute, limits, modes)
    DIR/<Lib>/src/lnoc_io.h/.c, <model>_telemetry.h/.c   the firmware's generated adapter (the I/O
                                    map's sensors and actuators) and telemetry packer, as lnoc build
                                    writes them
    DIR/<Lib>/src/lnoc_sketch.h/.c  the firmware's control loop for a sketch (runtime/): the tick
                                    plan on Timer2, the safety, the frames and parameter writes
    DIR/<Lib>/src/...               the firmware's drivers the adapter uses (firmware/: adc, encoder,
                                    pwm, timing, wire), and lnoc_build.h for the -D flags of its Makefile
    DIR/<Lib>/examples/<Lib>Demo/<Lib>Demo.ino   the controller on its I/O map, frames on Serial

With test_signal (`--test-signal`), the sketch instead feeds the controller a triangle test
signal and prints Serial Plotter lines (no adapter, no drivers): for a bare board.  It ticks on
the firmware's plan too (lnoc_codegen/tick.py: Timer2 in CTC mode and its software divider), so
an h the firmware cannot make is refused here as lnoc build refuses it.

One template per emitted file (templates/), strict rendering.
"""
from __future__ import annotations

import json
import pathlib
import re
import shutil
import tempfile

import jinja2

from host_tools.pil import build as firmware_build
from host_tools.pil import telemetry_files
from lnoc_codegen import __version__, tick
from lnoc_codegen.errors import ModelError

TEMPLATES = pathlib.Path(__file__).parent / "templates"
RUNTIME = pathlib.Path(__file__).parent / "runtime"   # the sketch's control loop (C)
# The firmware's files the adapter and the loop need, copied as they are; config.h and model.h
# also include lnoc_build.h (what firmware/Makefile passes with -D).  Not main.c (the loop is
# runtime/lnoc_sketch.c), uart.c or params.c (the core's Serial owns the UART).
FIRMWARE_FILES = ("config.h", "model.h", "telemetry.h", "stats.h", "params.h", "pwm.h", "adc.h", "adc.c",
                  "encoder.h", "encoder.c", "tick_isr.h", "timing.h", "timing.c", "wire.h", "wire.c")
WITH_BUILD_SETTINGS = {"config.h": "#define LNOC_CONFIG_H\n", "model.h": "#define LNOC_MODEL_GLUE_H\n"}
MAX_SERIES = 8            # the Serial Plotter's limit
PRINT_EVERY_MS = 20       # a plotter line every 20 ms: ~100 B at 115200 baud fits in 9 ms
TEST_PERIOD = 2000        # steps of the example's triangle-wave test signal
TEST_AMPLITUDE = 0.1      # its amplitude about the operating point, in each input's unit
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}$")


def check_library_name(name: str) -> None:
    """The Arduino library specification: begins with a letter or number; letters, numbers,
    underscores, dots and dashes; at most 63 characters; not starting with "Arduino"
    (reserved for official libraries).  Spaces are allowed by the spec but break folder
    names and include paths, so lnoc refuses them too."""
    if not isinstance(name, str) or not name:
        raise ModelError("--name", "is empty", "give a library name such as LnocMyMotor")
    if " " in name:
        raise ModelError("--name", f"{name!r} has spaces", f"use {name.replace(' ', '')!r} or {name.replace(' ', '_')!r}")
    if name.lower().startswith("arduino"):
        raise ModelError("--name", f"{name!r} starts with 'Arduino', which the library specification reserves",
                         f"use e.g. {'Lnoc' + name[7:]!r}")
    if not NAME_RE.match(name):
        raise ModelError("--name", f"{name!r} is not a valid Arduino library name",
                         "begin with a letter or number; use letters, numbers, _ . - only; at most 63 characters")
    if not name.replace(".", "_").replace("-", "_").isidentifier():
        raise ModelError("--name", f"{name!r} cannot name the C++ class and header",
                         "use a name that is a C++ identifier, e.g. LnocMyMotor")


def camel(name: str) -> str:
    return "".join(p[:1].upper() + p[1:] for p in re.split(r"[_\W]+", name) if p)


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)


def example_signal(step: int, index: int, scale: float, offset: float = 0.0) -> float:
    """The example sketch's test signal, as the chip computes it (float32): for tests."""
    import numpy as np

    p = (step + 97 * index) % TEST_PERIOD
    tri = p if p < TEST_PERIOD // 2 else TEST_PERIOD - p
    return float(np.float32(np.float32(tri - TEST_PERIOD // 4) * np.float32(scale)) + np.float32(offset))


def operating_point(model, prog, names) -> list[float]:
    """Per controller input, where the example's test signal is centred: the reference at t = 0
    for an input that measures an output, 0 for the rest (derivatives, other states)."""
    import sympy as sp

    from lnoc_codegen.model import Setpoint, t

    ys = prog.meta.get("y") or []
    refs = model.reference if isinstance(model.reference, (list, tuple)) else [model.reference]
    at0 = {}
    for y, r in zip(ys, refs):
        if y is not None:
            at0[y] = float(r.value) if isinstance(r, Setpoint) else float(sp.sympify(r).subs(t, 0))
    return [at0.get(n, 0.0) for n in names]


def _copy_firmware(src: pathlib.Path) -> None:
    for fname in FIRMWARE_FILES:
        text = (firmware_build.FIRMWARE_DIR / fname).read_text()
        guard = WITH_BUILD_SETTINGS.get(fname)
        if guard is not None:
            if guard not in text:
                raise AssertionError(f"firmware/{fname} has no {guard.strip()!r} to put lnoc_build.h after")
            text = text.replace(guard, guard + '#include "lnoc_build.h"   /* the sketch\'s -D flags (lnoc export) */\n', 1)
        (src / fname).write_text(text)
    for f in sorted(RUNTIME.iterdir()):
        shutil.copyfile(f, src / f.name)


def _io_sketch(model, src: pathlib.Path, root: pathlib.Path, ctx: dict, telemetry_period_ms: int | None,
               baud: int) -> dict:
    """The adapter, the packer, the firmware's drivers and the loop into src; the sketch's context.
    The I/O map is the firmware's (lnoc build's): the model's, or the default rig with a note."""
    plan = tick.plan(float(model.h))   # an h the tick cannot make: refused before the sketch is written
    telemetry_period_ms = firmware_build.telemetry_period(model, telemetry_period_ms)   # as lnoc build's
    schema, io, note = telemetry_files.emit(src, model.name, model)
    firmware_build.check_uart(schema.wire_len, firmware_build.frame_period_ms(telemetry_period_ms, float(model.h)),
                              baud)   # the frames must fit the line, as lnoc build checks them
    for tool_file in (src / "lnoc_io.json", src / f"{model.name}_telemetry.json"):
        if tool_file.exists():
            tool_file.rename(root / tool_file.name)
    _copy_firmware(src)
    faults = [k for k, on in (("a stalled encoder under drive", any(o.kind == "hbridge" for o in io.outputs.values())),
                              ("encoder errors", any(i.kind == "encoder" for i in io.inputs.values()))) if on]
    tunables = [t["path"] for t in schema.meta.get("tunables") or []]
    output_first = f"#define {model.name.upper()}_OUTPUT_FIRST 1" in (src / f"{model.name}.h").read_text()
    ctx.update(output_first=output_first, io_line=io.describe(), tick_plan=plan.describe(), telemetry_period_ms=int(telemetry_period_ms),
               baud=int(baud), tunables=tunables, faults_text=", ".join(faults + ["LNOC_OVERRUN_FAULT_N (config.h, 5) overruns in a row"]))
    return {"io": io.describe(), "io_note": note, "tick": plan.describe(), "schema_id": schema.schema_id,
            "frame_bytes": schema.wire_len, "tunables": tunables, "telemetry_period_ms": int(telemetry_period_ms), "baud": int(baud)}


def export(model, out_dir, name: str | None = None, version: str = "0.1.0", author: str = "lnoc user",
           url: str = "https://example.invalid/lnoc", force: bool = False, test_signal: bool = False,
           telemetry_period_ms: int | None = None, baud: int = 115200) -> dict:
    """Write the library for `model` (an LnocModel) under out_dir/<name>; returns what was written.
    The example sketch runs the controller on the model's I/O map (the firmware's adapter, tick
    plan and frames); with test_signal, on a triangle test signal with Serial Plotter lines."""
    lib = name or f"Lnoc{camel(model.name)}"
    check_library_name(lib)
    if not re.fullmatch(r"\d+\.\d+\.\d+", str(version)):
        raise ModelError("--version", f"{version!r} is not semver MAJOR.MINOR.PATCH", "give e.g. 0.1.0")
    final = pathlib.Path(out_dir) / lib
    if final.exists() and not force:
        if not (final / "library.properties").exists():
            raise ModelError("--out", f"{final} exists and is not an lnoc library", "choose another --out")
    # written into a staging folder beside it, which replaces the library only when all is written:
    # bad input (a refused I/O map, baud or period) leaves what was there
    final.parent.mkdir(parents=True, exist_ok=True)
    root = pathlib.Path(tempfile.mkdtemp(prefix=f".{lib}-", dir=final.parent))
    root.chmod(0o755)   # mkdtemp's is 0700
    try:
        r = _write(model, root, lib, version, author, url, test_signal, telemetry_period_ms, baud)
    except BaseException:
        shutil.rmtree(root, ignore_errors=True)
        raise
    if final.exists():
        shutil.rmtree(final)
    root.rename(final)
    return {**r, "library": str(final), "example": str(final / pathlib.Path(r["example"]).relative_to(root))}


def _write(model, root: pathlib.Path, lib: str, version: str, author: str, url: str, test_signal: bool,
           telemetry_period_ms: int | None, baud: int) -> dict:
    from lnoc_codegen.api import generate

    src, ex_name = root / "src", f"{lib}Demo"
    ex = root / "examples" / ex_name
    src.mkdir(parents=True)
    ex.mkdir(parents=True)
    code = generate(model, src)
    iface = json.loads(code.interface_file.read_text())
    prog = code.program
    ins = [{"name": f["name"], "unit": f.get("unit", "")} for f in iface["structs"]["inputs"]["fields"]]
    outs = [f["name"] for f in iface["structs"]["outputs"]["fields"]]
    estimates = list(iface["estimates"])
    u_name = prog.u_names[0]
    if len(prog.u_names) != 1:
        raise ModelError("plant.input", f"{model.name} has {len(prog.u_names)} inputs",
                         "the Arduino class drives one actuator: export a single-input model")
    h = float(model.h)
    plan = tick.plan(h)   # the firmware's tick plan, for either sketch; an h it cannot make is refused
    u_max = float(model.saturation or 0.0)
    series = [(prog.ref0_names[0], f"controller.outputs().{prog.ref0_names[0]}")]
    series += [(i["name"], f"controller.inputs().{i['name']}") for i in ins]
    series += [("u", "controller.output()")]
    series += [(e, f"controller.state().{e}") for e in estimates]
    series = series[:MAX_SERIES]
    # the test signal: a triangle of +-0.1 (in each input's unit) about the operating point, a
    # signal a plant near its reference could produce (a wide one drives a learning law against
    # its box, where the float arithmetic of two targets parts in a few steps)
    scale = TEST_AMPLITUDE / (TEST_PERIOD // 4)
    offsets = operating_point(model, prog, [i["name"] for i in ins])
    ctx = dict(
        lib=lib, cls=lib.replace(".", "_").replace("-", "_"), model=model.name, version=version, author=author,
        maintainer=author, url=url, lnoc_version=__version__, ref=prog.meta.get("ref", model.name),
        hash=prog.meta["hash"], h=repr(h), h_ms=f"{h * 1e3:g}", h_us=round(h * 1e6),
        inputs=ins, outputs=outs, estimates=estimates, u_name=u_name,
        u_max_text=f"{u_max:g}" if u_max else "1e30", u_max_literal=f"{u_max!r}f" if u_max else "3.0e38f",
        status=[s for s in iface["status"] if s["value"]], guard=f"{lib.upper().replace('.', '_').replace('-', '_')}_H",
        has_differentiator="diff_z1" in [f["name"] for f in iface["structs"]["state"]["fields"]],
        example=ex_name, rate_hz=f"{1.0 / h:g}", tick_plan=plan.describe(), tick_prescaler=plan.prescaler,
        tick_top=plan.top, tick_cs=plan.clock_select, tick_divider=plan.divider,
        print_every=max(1, round(PRINT_EVERY_MS * 1e-3 / h)), series=series, test_period=TEST_PERIOD,
        test_scale_literal=f"{scale!r}f", test_offsets=[f"{float(o)!r}f" for o in offsets],
    )
    env = _env()
    files = {root / "library.properties": "library.properties.j2", root / "library.json": "library.json.j2",
             src / f"{lib}.h": "Controller.h.j2", src / f"{lib}.cpp": "Controller.cpp.j2"}
    if test_signal:
        files[ex / f"{ex_name}.ino"] = "example.ino.j2"
        sketch = {"sketch": "test-signal", "series": [label for label, _ in series],
                  "print_every_steps": ctx["print_every"], "example_signal_scale": scale,
                  "example_signal_offsets": offsets, "tick": plan.describe(),
                  "tick_plan": {"prescaler": plan.prescaler, "top": plan.top, "divider": plan.divider}}
    else:
        sketch = {"sketch": "io-map", **_io_sketch(model, src, root, ctx, telemetry_period_ms, baud)}
        files[ex / f"{ex_name}.ino"] = "example_io.ino.j2"
        files[src / "lnoc_build.h"] = "lnoc_build.h.j2"
    for extra in (code.json_file, code.interface_file):  # tools' files stay out of the library's sources
        extra.rename(root / extra.name)
    for path, tmpl in files.items():
        path.write_text(env.get_template(tmpl).render(**ctx))
    json.loads((root / "library.json").read_text())  # a template slip is an error here, not in PlatformIO
    return {"library": str(root), "name": lib, "class": ctx["cls"], "example": str(ex / f"{ex_name}.ino"),
            "files": sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()), "h_seconds": h,
            **sketch}


def arduino_cli_command(lib_root: str) -> str:
    """What a user with arduino-cli would run instead of arduino-builder."""
    root = pathlib.Path(lib_root)
    ex = next((root / "examples").iterdir())
    return (f"arduino-cli compile --fqbn arduino:avr:uno --library {root} {ex}")


__all__ = ["export", "check_library_name", "arduino_cli_command", "example_signal"]
