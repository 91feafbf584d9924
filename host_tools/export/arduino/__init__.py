"""`lnoc export arduino`: the generated controller as an Arduino library, in the
Arduino library specification's layout (1.5 format), also a PlatformIO library:

    DIR/<Lib>/library.properties    name, version, author, ... architectures=avr, includes
    DIR/<Lib>/library.json          PlatformIO ("platforms": "*": its dependency finder drops a
                                    library whose library.properties says avr otherwise)
    DIR/<Lib>/src/<model>.h/.c      the generated controller (float)
    DIR/<Lib>/src/<Lib>.h/.cpp      a small C++ class around it (begin, compute, limits, modes)
    DIR/<Lib>/examples/<Lib>Demo/<Lib>Demo.ino   the controller at h from Timer1, Serial Plotter lines

One template per emitted file (templates/), strict rendering.
"""
from __future__ import annotations

import json
import pathlib
import re
import shutil

import jinja2

from lnoc_codegen import __version__
from lnoc_codegen.errors import ModelError

TEMPLATES = pathlib.Path(__file__).parent / "templates"
F_CPU = 16_000_000
PRESCALERS = ((1, "_BV(CS10)"), (8, "_BV(CS11)"), (64, "_BV(CS11) | _BV(CS10)"), (256, "_BV(CS12)"),
              (1024, "_BV(CS12) | _BV(CS10)"))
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


def timer1(h: float) -> tuple[int, int, str]:
    """(prescaler, OCR1A, clock-select bits) for a CTC period of h at 16 MHz."""
    for pre, bits in PRESCALERS:
        ocr = round(F_CPU * h / pre) - 1
        if 0 <= ocr <= 65535:
            return pre, ocr, bits
    raise ModelError("h", f"h = {h:g} s cannot be made by Timer1 at 16 MHz", "use 62.5 ns < h <= 4.19 s")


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


def export(model, out_dir, name: str | None = None, version: str = "0.1.0", author: str = "lnoc user",
           url: str = "https://example.invalid/lnoc", force: bool = False) -> dict:
    """Write the library for `model` (an LnocModel) under out_dir/<name>; returns what was written."""
    from lnoc_codegen.api import generate

    lib = name or f"Lnoc{camel(model.name)}"
    check_library_name(lib)
    if not re.fullmatch(r"\d+\.\d+\.\d+", str(version)):
        raise ModelError("--version", f"{version!r} is not semver MAJOR.MINOR.PATCH", "give e.g. 0.1.0")
    root = pathlib.Path(out_dir) / lib
    if root.exists() and not force:
        if not (root / "library.properties").exists():
            raise ModelError("--out", f"{root} exists and is not an lnoc library", "choose another --out")
    src, ex_name = root / "src", f"{lib}Demo"
    ex = root / "examples" / ex_name
    if root.exists():
        shutil.rmtree(root)
    src.mkdir(parents=True)
    ex.mkdir(parents=True)
    code = generate(model, src)
    for extra in (code.json_file, code.interface_file):  # tools' files stay out of the library's sources
        extra.rename(root / extra.name)
    iface = json.loads((root / code.interface_file.name).read_text())
    prog = code.program
    ins = [{"name": f["name"], "unit": f.get("unit", "")} for f in iface["structs"]["inputs"]["fields"]]
    outs = [f["name"] for f in iface["structs"]["outputs"]["fields"]]
    estimates = list(iface["estimates"])
    u_name = prog.u_names[0]
    if len(prog.u_names) != 1:
        raise ModelError("plant.input", f"{model.name} has {len(prog.u_names)} inputs",
                         "the Arduino class drives one actuator: export a single-input model")
    h = float(model.h)
    pre, ocr, bits = timer1(h)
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
        example=ex_name, rate_hz=f"{1.0 / h:g}", prescaler=pre, ocr=ocr, cs_bits=bits,
        print_every=max(1, round(PRINT_EVERY_MS * 1e-3 / h)), series=series, test_period=TEST_PERIOD,
        test_scale_literal=f"{scale!r}f", test_offsets=[f"{float(o)!r}f" for o in offsets],
    )
    env = _env()
    files = {root / "library.properties": "library.properties.j2", root / "library.json": "library.json.j2",
             src / f"{lib}.h": "Controller.h.j2", src / f"{lib}.cpp": "Controller.cpp.j2",
             ex / f"{ex_name}.ino": "example.ino.j2"}
    for path, tmpl in files.items():
        path.write_text(env.get_template(tmpl).render(**ctx))
    json.loads((root / "library.json").read_text())  # a template slip is an error here, not in PlatformIO
    return {"library": str(root), "name": lib, "class": ctx["cls"], "example": str(ex / f"{ex_name}.ino"),
            "files": sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()),
            "series": [label for label, _ in series], "print_every_steps": ctx["print_every"],
            "example_signal_scale": scale, "example_signal_offsets": offsets, "h_seconds": h, "timer1": {"prescaler": pre, "ocr1a": ocr}}


def arduino_cli_command(lib_root: str) -> str:
    """What a user with arduino-cli would run instead of arduino-builder."""
    root = pathlib.Path(lib_root)
    ex = next((root / "examples").iterdir())
    return (f"arduino-cli compile --fqbn arduino:avr:uno --library {root} {ex}")


__all__ = ["export", "check_library_name", "arduino_cli_command", "example_signal"]
