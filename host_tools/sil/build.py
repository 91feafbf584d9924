"""Generate a model's C and build it into host shared libraries (float, double)."""
from __future__ import annotations

import ctypes
import hashlib
import subprocess
from pathlib import Path

from lnoc_codegen import ir
from lnoc_codegen.api import GeneratedCode
from lnoc_codegen.api import generate as codegen_generate
from lnoc_codegen.backends.c import CConfig
from lnoc_codegen.errors import ToolError

HOST_CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion",
               "-fPIC", "-shared"]
AVR_CFLAGS = ["-mmcu=atmega328p", "-Os", "-std=c99", "-Wall", "-Werror"]


Generated = GeneratedCode  # the generator's result; host tools build and load it


def generate(model, out_dir: Path | None = None, config: CConfig = CConfig()) -> GeneratedCode:
    """lnoc_codegen.generate with a C config (kept for the host tools' callers)."""
    return codegen_generate(model, out_dir, config=config)


def run_tool(cmd: list[str]) -> None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise ToolError(f"{cmd[0]} not found ({exc}); run `make setup` to install the toolchain") from None
    if proc.returncode != 0:
        raise ToolError(f"{' '.join(cmd)} failed:\n{proc.stderr.strip()}")


def source_dir(gen: Generated) -> Path:
    """An absolute directory holding exactly this generation's .h and .c, named by their text.

    gen.out_dir is shared by every generation of a model's name (generate(model, None) writes
    build/<name>/gen), so its files may be another generation's by now: a build that read them
    back compiled that generation's step under this one's program.  A GeneratedCode made
    without its texts (gen.texts empty) is built from its files as they are."""
    texts = getattr(gen, "texts", None) or {f.name: f.read_text() for f in (gen.h_file, gen.c_file)}
    tag = hashlib.sha256("\0".join(f"{n}\0{t}" for n, t in sorted(texts.items())).encode()).hexdigest()[:12]
    out = gen.out_dir.resolve() / "src" / tag
    if not all((out / n).is_file() for n in texts):
        out.mkdir(parents=True, exist_ok=True)
        for name, text in texts.items():
            tmp = out / f".{name}.tmp"
            tmp.write_text(text)
            tmp.replace(out / name)
    return out


def compile_host(gen: Generated, real: str) -> Path:
    """The host shared library of the generation in `real`: an absolute path (dlopen returns a
    library loaded earlier under the same relative name, from whatever directory that was),
    named by the sources it is built from and the flags."""
    src = source_dir(gen)
    tag = hashlib.sha256(f"{src.name}\0{real}\0{' '.join(HOST_CFLAGS)}".encode()).hexdigest()[:10]
    so = src / f"lib{gen.program.name}_{real}_{tag}.so"
    if not so.exists():
        tmp = src / f".{so.name}.tmp"
        run_tool(["gcc", *HOST_CFLAGS, f"-DLNOC_REAL={real}", "-I", str(src), str(src / gen.c_file.name),
                  "-o", str(tmp), "-lm"])
        tmp.replace(so)   # whole or absent: never a half-written library under its final name
    return so


def compile_avr(gen: Generated) -> Path:
    obj = gen.out_dir / f"{gen.program.name}.avr.o"
    run_tool(["avr-gcc", *AVR_CFLAGS, "-I", str(gen.out_dir), "-c", str(gen.c_file), "-o", str(obj)])
    return obj


class CController:
    """The generated step, loaded with ctypes, with the same interface as pyref.ReferenceStep.
    `status` holds the last step's status bits (lnoc_codegen.ir.STATUS: saturated, nonfinite,
    bad_input).  In the float build an input beyond the float range arrives as +-inf, as
    it would on the chip."""

    def __init__(self, gen: Generated, real: str):
        self.program = p = gen.program
        ct = ctypes.c_float if real == "float" else ctypes.c_double
        self._lib = ctypes.CDLL(str(compile_host(gen, real)))

        def struct(name, fields):
            return type(name, (ctypes.Structure,), {"_fields_": fields})

        self.Inputs = struct("Inputs", [(i.name, ct) for i in p.inputs])
        self.Outputs = struct("Outputs", [(o.name, ct) for o in p.outputs])
        self._arrays = [(a.name, layer.count) for layer in p.layers() for a in layer.arrays]
        ticks = [("tick", ctypes.c_uint32)] + ([("tick_base", ct)] if p.uses_tick else [])
        self.State = struct("State", ticks + [(ph.name, ctypes.c_uint32) for ph in p.phases]
                            + [(s.name, ct) for s in p.states] + [(n, ct * c) for n, c in self._arrays])
        self._step = getattr(self._lib, f"{p.name}_step")
        self._step.restype = ctypes.c_uint
        self._step.argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Inputs), ctypes.POINTER(self.Outputs)]
        self._init = getattr(self._lib, f"{p.name}_init")
        self._init.argtypes = [ctypes.POINTER(self.State), ctypes.c_void_p]
        self._in, self._out, self.state_struct = self.Inputs(), self.Outputs(), self.State()
        self.status = 0
        if p.tunables:
            self.Tunables = struct("Tunables", [(t.name, ct) for t in p.tunables])
            self._tune = getattr(self._lib, f"{p.name}_tune")
            self._tune.restype = ctypes.c_uint
            self._tune.argtypes = [ctypes.POINTER(self.State), ctypes.POINTER(self.Tunables)]
        self.reset()

    def tune(self, values: dict) -> int:
        """<model>_tune with the current tunables changed by `values` (path or field -> value):
        0, or 1 + the id of the first refused (pyref.ReferenceStep.tune)."""
        tun = self.program.tunables
        by = {t.path: t for t in tun} | {t.name: t for t in tun}
        t_struct = self.Tunables(**{t.name: getattr(self.state_struct, t.name) for t in tun})
        for key, v in values.items():
            if key not in by:
                raise KeyError(f"{key!r} is not tunable; tunable: {[t.path for t in tun]}")
            setattr(t_struct, by[key].name, float(v))
        return int(self._tune(ctypes.byref(self.state_struct), ctypes.byref(t_struct)))

    def reset(self, init: dict | None = None) -> None:
        self._init(ctypes.byref(self.state_struct), None)
        for k, v in (init or {}).items():
            setattr(self.state_struct, k, v)
        self.status = 0

    @property
    def tick(self) -> int:
        """k, samples since init: tick_base + tick when the step reads k (it never wraps then)."""
        base = int(self.state_struct.tick_base) if self.program.uses_tick else 0
        return base + int(self.state_struct.tick)

    @tick.setter
    def tick(self, k: int) -> None:
        """Start the counter at k (a test starts it just before the wrap); the phases are not moved."""
        self.state_struct.tick = k % ir.TICK_WRAP
        if self.program.uses_tick:
            self.state_struct.tick_base = float(k // ir.TICK_WRAP * ir.TICK_WRAP)

    def phases(self) -> dict:
        """The integer phase counters, by name."""
        return {ph.name: int(getattr(self.state_struct, ph.name)) for ph in self.program.phases}

    def step(self, inputs: dict) -> dict:
        for i in self.program.inputs:
            setattr(self._in, i.name, inputs[i.name])
        self.status = self._step(ctypes.byref(self.state_struct), ctypes.byref(self._in), ctypes.byref(self._out))
        return {o.name: getattr(self._out, o.name) for o in self.program.outputs}

    def set_state_by_name(self, values: dict) -> None:
        """Overwrite the learnt and filter state (not tick and phases) from state_by_name's names."""
        for s in self.program.states:
            setattr(self.state_struct, s.name, values[s.name])
        for name, count in self._arrays:
            arr = getattr(self.state_struct, name)
            for j in range(count):
                arr[j] = values[f"{name}_{j}"]

    def state_by_name(self) -> dict:
        out = {s.name: getattr(self.state_struct, s.name) for s in self.program.states}
        for name, count in self._arrays:
            arr = getattr(self.state_struct, name)
            out.update({f"{name}_{j}": arr[j] for j in range(count)})
        return out
