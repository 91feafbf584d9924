"""The batched replay on the host: `lnoc replay --target host-float|host-double` in C.

host_tools/sil/run.py `replay` steps the generated C through ctypes one sample at a time and
formats the CSV in Python (~40 k steps/s, memory growing with the run).  This module builds,
per model and arithmetic, one shared library from the generated `<name>.c` (compiled on its
own with the SIL's host flags, as cloop.py does), `creplay_glue.h` (written here) and
`creplay.c`, which reads the input CSV, runs the step and writes the output CSV in one
streaming pass: memory flat, rows in the same columns and the same values as the Python
path (fastfmt.h writes exact text in repr's layout: the float build's values as the float32s
they are, each text reading back as that float).

    stats = replay_csv(model, Path("in.csv"), Path("out.csv"), real="float")
"""
from __future__ import annotations

import ctypes
import csv
import dataclasses
import hashlib
import os
import tempfile
from pathlib import Path

from host_tools.sil.build import generate
from host_tools.sil.cloop import STEP_CFLAGS, _compile, state_arrays, state_names, struct_reader
from lnoc_codegen.errors import ModelError, ToolError

HERE = Path(__file__).resolve().parent
CREPLAY_C, FASTFMT_H = HERE / "creplay.c", HERE / "fastfmt.h"
LOOP_CFLAGS = ["-std=gnu11", "-O2", "-fPIC", "-Wall", "-Wextra"]


def glue(gen) -> str:
    """creplay_glue.h for one model: sizes, the step's structs, the loaders and readers."""
    p = gen.program
    name = p.name
    ins, outs = [i.name for i in p.inputs], [o.name for o in p.outputs]
    load = "".join(f"    in->{n} = (LNOC_REAL)m[{i}];\n" for i, n in enumerate(ins))
    return f"""/* creplay_glue.h for {name}: written by host_tools/sil/creplay.py; do not edit. */
#include "{gen.h_file.name}"

#define CR_N_IN {len(ins)}
#define CR_N_OUT {len(outs)}
#define CR_N_ST {len(state_names(p))}

typedef {name}_state_t cr_state_t;
typedef {name}_inputs_t cr_inputs_t;
typedef {name}_outputs_t cr_outputs_t;
#define cr_init(s) {name}_init((s), 0)
#define cr_step {name}_step

static void cr_load_inputs(cr_inputs_t *in, const double *m)
{{
    (void)in; (void)m;
{load}}}

{struct_reader("cr_read_outputs", "cr_outputs_t", "o", outs)}
{struct_reader("cr_read_states", "cr_state_t", "s", [s.name for s in p.states], state_arrays(p))}"""


def build_replay(gen, real: str) -> Path:
    """The shared library of the batched replay for `gen` in `real` ("float" or "double"), cached."""
    if real not in ("float", "double"):
        raise ModelError("--target", f"unknown arithmetic {real!r}", "use host-float or host-double")
    for src in (CREPLAY_C, FASTFMT_H):
        if not src.is_file():
            raise ToolError(f"{src} is missing: it must be installed as package data of host_tools.sil "
                            "(pyproject.toml [tool.setuptools.package-data]); reinstall lnoc")
    text = glue(gen)
    key = "\0".join([text, gen.c_file.read_text(), gen.h_file.read_text(), CREPLAY_C.read_text(),
                     FASTFMT_H.read_text(), real, " ".join(STEP_CFLAGS + LOOP_CFLAGS)])
    tag = hashlib.sha256(key.encode()).hexdigest()[:12]
    out = gen.out_dir / "creplay" / f"{gen.program.name}_{real}_{tag}"
    so = out / f"lib{gen.program.name}_creplay_{real}.so"
    if so.exists():
        return so
    out.mkdir(parents=True, exist_ok=True)
    (out / "creplay_glue.h").write_text(text)
    real_def = f"-DLNOC_REAL={real}"
    fmt_def = f"-DCR_FLOAT={1 if real == 'float' else 0}"
    step_o, loop_o = out / "step.o", out / "creplay.o"
    _compile(["gcc", *STEP_CFLAGS, real_def, "-I", str(gen.out_dir), "-c", str(gen.c_file)], step_o)
    _compile(["gcc", *LOOP_CFLAGS, real_def, fmt_def, "-I", str(out), "-I", str(gen.out_dir), "-I", str(HERE),
              "-c", str(CREPLAY_C)], loop_o)
    _compile(["gcc", "-shared", str(step_o), str(loop_o), "-lm"], so)
    return so


_LIBS: dict = {}


def _lib(so: Path):
    if so not in _LIBS:
        lib = ctypes.CDLL(str(so))
        lib.creplay_csv.restype = ctypes.c_int32
        lib.creplay_csv.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p,
                                    ctypes.POINTER(ctypes.c_int32), ctypes.c_int32, ctypes.c_uint32,
                                    ctypes.POINTER(ctypes.c_int64)]
        lib.creplay_format.restype = ctypes.c_int
        lib.creplay_format.argtypes = [ctypes.c_double, ctypes.c_char_p]
        lib.creplay_format_f32.restype = ctypes.c_int
        lib.creplay_format_f32.argtypes = [ctypes.c_float, ctypes.c_char_p]
        _LIBS[so] = lib
    return _LIBS[so]


@dataclasses.dataclass
class ReplayStats:
    rows: int
    nonfinite_rows: int
    first_nonfinite: int | None
    refused: int
    first_refused: int | None
    columns: list


def read_header(path: Path, names: list[str]) -> list[str]:
    """The input CSV's columns, checked to hold t and every controller input."""
    try:
        with path.open(newline="") as f:
            cols = next(csv.reader(f), [])
    except FileNotFoundError:
        raise ModelError("--inputs", f"{path} does not exist", "give an existing CSV file") from None
    except IsADirectoryError:
        raise ModelError("--inputs", f"{path} is a directory", "give a CSV file") from None
    except UnicodeDecodeError:
        raise ModelError("--inputs", f"{path} is not UTF-8 text", "save the CSV as UTF-8") from None
    missing = [n for n in ["t", *names] if n not in cols]
    if missing:
        raise ModelError("--inputs", f"{path} lacks columns {missing}", f"give columns t,{','.join(names)}")
    return cols


def output_columns(program) -> list[str]:
    """t, the outputs, status, the states after the step: the columns `lnoc replay` writes."""
    return ["t", *[o.name for o in program.outputs], "status", *state_names(program)]


def replay_csv(model, inputs: Path, out: Path, real: str = "float", gen=None) -> ReplayStats:
    """Replay the CSV `inputs` (t and every controller input) through the generated step in
    `real`, writing `out` (output_columns); `out` appears only when every line was read."""
    from lnoc_codegen.ir import STATUS

    gen = gen or generate(model)
    prog = gen.program
    names = [i.name for i in prog.inputs]
    cols = read_header(Path(inputs), names)
    index = {n: i for i, n in enumerate(names)}
    col_map = [-2 if c == "t" else index.get(c, -1) for c in cols]
    # a column named twice: the first is read (csv.DictReader keeps the last; say which)
    seen = set()
    for j, c in enumerate(cols):
        if c in seen and col_map[j] != -1:
            raise ModelError("--inputs", f"column {c!r} appears twice in {inputs}", "keep one column of each name")
        seen.add(c)
    lib = _lib(build_replay(gen, real))
    header = ",".join(output_columns(prog)).encode()
    stats = (ctypes.c_int64 * 7)()
    arr = (ctypes.c_int32 * len(col_map))(*col_map)
    out = Path(out)
    fd, tmp = tempfile.mkstemp(dir=out.parent if str(out.parent) else ".", prefix=out.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        rc = lib.creplay_csv(str(inputs).encode(), tmp.encode(), header, arr, len(col_map), STATUS["bad_input"],
                             stats)
        if rc == -1:
            raise ModelError("--inputs", f"line {stats[5]} of {inputs} is not numeric (field {stats[6]})",
                             "fix or drop that line")
        if rc != 0:
            raise ToolError(f"replay could not read {inputs} or write {out}")
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return ReplayStats(int(stats[0]), int(stats[1]), None if stats[2] < 0 else int(stats[2]), int(stats[3]),
                       None if stats[4] < 0 else int(stats[4]), output_columns(prog))


def formatter(gen, kind: str = "double"):
    """fastfmt.h's text of a double (kind "double") or of a float32 ("float"), as a Python
    function (for its tests)."""
    lib = _lib(build_replay(gen, "double"))
    buf = ctypes.create_string_buffer(64)
    fn = lib.creplay_format if kind == "double" else lib.creplay_format_f32

    def fmt(x: float) -> str:
        n = fn(float(x), buf)
        return buf.raw[:n].decode()

    return fmt
