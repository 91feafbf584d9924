"""The batched replay on the host: `lnoc replay --target host-float|host-double` in C.

host_tools/sil/run.py `replay` steps the generated C through ctypes one sample at a time and
formats the CSV in Python (~40 k steps/s, memory growing with the run).  This module builds,
per model and arithmetic, one shared library from the generated `<name>.c` (compiled on its
own with the SIL's host flags, as cloop.py does), `creplay_glue.h` (written here) and
`creplay.c`, which reads the input CSV, runs the step and writes the output CSV in one
streaming pass on two threads: memory flat, rows in the same columns and the same values as
the Python path (fastfmt.h writes exact text in repr's layout: the float build's values as
the float32s they are, each text reading back as that float).

    stats = replay_csv(model, Path("in.csv"), Path("out.csv"), real="float")

The command reuses an earlier generation without sympy (`library`): a record in
build/replay-cache/ keyed by the model reference, --seed, --set, the arithmetic and the
Python, holding the library, the column names and every file the generation read (modules
and data files: the model file, its helpers, lnoc's own sources, the packages), each with its
sha256 (its size and mtime for installed packages).  A record is used only when every one of
those files is unchanged; anything else generates again.  Only a shipped example or a model
file is looked up (a package.module reference is always generated).  This module imports no
sympy at the top, so a reused generation never loads it.
"""
from __future__ import annotations

import contextlib
import ctypes
import csv
import dataclasses
import hashlib
import json
import os
import stat
import sys
import tempfile
import time
from pathlib import Path

from lnoc_codegen.errors import ModelError, ToolError

HERE = Path(__file__).resolve().parent
CREPLAY_C, FASTFMT_H = HERE / "creplay.c", HERE / "fastfmt.h"
LOOP_CFLAGS = ["-std=gnu11", "-O2", "-fPIC", "-pthread", "-Wall", "-Wextra"]
CACHE_DIR = Path("build") / "replay-cache"        # under lnoc_codegen.api.BUILD_ROOT, as the generated code
CACHE_FORMAT = 1
START_MARGIN_NS = 10**8                           # the process start's rounding, and more
VOLATILE = ("/proc/", "/sys/", "/dev/")                # not files a model is made from


def glue(gen) -> str:
    """creplay_glue.h for one model: sizes, the step's structs, the loaders and readers."""
    from host_tools.sil.cloop import state_arrays, state_names, struct_reader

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
    from host_tools.sil.build import source_dir
    from host_tools.sil.cloop import _compile, library_dir

    _check_real(real)
    out, so, built = library_dir(gen, "creplay", real, "creplay_glue.h", glue(gen), [CREPLAY_C, FASTFMT_H],
                                 LOOP_CFLAGS)
    if built:
        return so
    loop_o = out / "creplay.o"
    _compile(["gcc", *LOOP_CFLAGS, f"-DLNOC_REAL={real}", f"-DCR_FLOAT={1 if real == 'float' else 0}",
              "-I", str(out), "-I", str(source_dir(gen)), "-I", str(HERE), "-c", str(CREPLAY_C)], loop_o)
    _compile(["gcc", "-shared", "-pthread", str(out / "step.o"), str(loop_o), "-lm"], so)
    return so


def _check_real(real: str) -> None:
    if real not in ("float", "double"):
        raise ModelError("--target", f"unknown arithmetic {real!r}", "use host-float or host-double")


@dataclasses.dataclass(frozen=True)
class Compiled:
    """What the C pass needs of a generation: the library, the step's input names, the
    output columns (output_columns) and the status bit of a refused input."""

    so: Path
    inputs: list
    columns: list
    refused_mask: int


def compiled(gen, real: str) -> Compiled:
    """The replay library of `gen` in `real` (built or found by build_replay), with its columns."""
    from lnoc_codegen.ir import STATUS

    so = build_replay(gen, real)
    return Compiled(so.resolve(), [i.name for i in gen.program.inputs], output_columns(gen.program),
                    int(STATUS["bad_input"]))


_LIBS: dict = {}


def _lib(so: Path):
    if so not in _LIBS:
        lib = ctypes.CDLL(str(so))
        lib.creplay_csv.restype = ctypes.c_int32
        lib.creplay_csv.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_char_p,
                                    ctypes.POINTER(ctypes.c_int32), ctypes.c_int32, ctypes.c_uint32,
                                    ctypes.c_int32, ctypes.POINTER(ctypes.c_int64)]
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
    from host_tools.sil.cloop import state_names

    return ["t", *[o.name for o in program.outputs], "status", *state_names(program)]


def replay_csv(model, inputs: Path, out: Path, real: str = "float", gen=None) -> ReplayStats:
    """Replay the CSV `inputs` (t and every controller input) through the generated step in
    `real`, writing `out` (output_columns); `out` appears only when every line was read."""
    from host_tools.sil.build import generate

    return run_pass(compiled(gen or generate(model), real), inputs, out)


def run_pass(comp: Compiled, inputs: Path, out: Path, two_threads: bool = True) -> ReplayStats:
    """The C pass of `comp` from the CSV `inputs` to `out` (written under a temporary name and
    renamed when every line was read).  two_threads=False: on the calling thread alone (the
    same bytes; for the tests)."""
    names = comp.inputs
    cols = read_header(Path(inputs), names)
    index = {n: i for i, n in enumerate(names)}
    col_map = [-2 if c == "t" else index.get(c, -1) for c in cols]
    # a column named twice: the first is read (csv.DictReader keeps the last; say which)
    seen = set()
    for c, m in zip(cols, col_map):
        if c in seen and m != -1:
            raise ModelError("--inputs", f"column {c!r} appears twice in {inputs}", "keep one column of each name")
        seen.add(c)
    lib = _lib(comp.so)
    header = ",".join(comp.columns).encode()
    stats = (ctypes.c_int64 * 7)()
    arr = (ctypes.c_int32 * len(col_map))(*col_map)
    out = Path(out)
    fd, tmp = tempfile.mkstemp(dir=out.parent if str(out.parent) else ".", prefix=out.name + ".", suffix=".tmp")
    os.close(fd)
    try:
        rc = lib.creplay_csv(str(inputs).encode(), tmp.encode(), header, arr, len(col_map), comp.refused_mask,
                             int(two_threads), stats)
        if rc == -1 and stats[6] < 0:
            raise ModelError("--inputs", f"line {stats[5]} of {inputs} has a NUL byte (the file is damaged)",
                             "fix or drop that line")
        if rc == -1:
            raise ModelError("--inputs", f"line {stats[5]} of {inputs} is not numeric (field {stats[6]})",
                             "fix or drop that line")
        if rc != 0:
            raise ToolError(f"replay could not read {inputs} or write {out}")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)   # as open() would create it (mkstemp makes it 0600)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return ReplayStats(int(stats[0]), int(stats[1]), None if stats[2] < 0 else int(stats[2]), int(stats[3]),
                       None if stats[4] < 0 else int(stats[4]), list(comp.columns))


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


# -- the generation cache of `lnoc replay` -------------------------------------------


def library(ref, seed: int, sets, real: str) -> tuple[Compiled, bool]:
    """The replay library of the model `ref` with `seed` and `sets` in `real`, and whether an
    earlier generation was reused (no model loaded, no sympy); else the model is loaded and
    generated (ModelError on a bad model, as lnoc_codegen.loader.load), and the record written."""
    _check_real(real)
    key = cache_key(ref, seed, sets, real)
    comp = _reused(key) if key else None
    if comp is not None:
        return comp, True
    from host_tools.sil.build import generate
    from lnoc_codegen.loader import load

    with _recording() as opened:
        gen = generate(load(ref, seed=seed, sets=sets))
        # written under a temporary directory, then renamed (lnoc_codegen.files.atomic_dir): the
        # generation's own files, not inputs of it
        opened[1].update(os.path.abspath(p) for p in Path(gen.out_dir).iterdir())
        comp = compiled(gen, real)
    if key:
        _remember(key, comp, opened)
    return comp, False


def cache_key(ref, seed: int, sets, real: str) -> str | None:
    """The record's name for a shipped example or a model file (None for another reference)."""
    from lnoc_codegen.examples import NAMES
    from lnoc_codegen.loader import is_file_ref

    if not isinstance(ref, (str, Path)):
        return None
    spec, colon, function = str(ref).partition(":")
    if not colon and spec in NAMES:
        where = "shipped:" + spec
    elif is_file_ref(spec) and Path(spec).is_file():
        where = "file:" + str(Path(spec).resolve())
    else:
        return None
    words = [str(CACHE_FORMAT), sys.version, sys.executable, where, function or "build", repr(seed),
             repr(list(sets or ())), real]
    return hashlib.sha256("\0".join(words).encode()).hexdigest()[:24]


def _reused(key: str) -> Compiled | None:
    """The record `key` if it exists and every file it depends on is unchanged, else None."""
    try:
        rec = json.loads((CACHE_DIR / f"{key}.json").read_text())
        if rec.get("format") != CACHE_FORMAT or not Path(rec["so"]).is_file():
            return None
        if any(_fingerprint(Path(path), how) != digest for path, how, digest in rec["files"]):
            return None
        return Compiled(Path(rec["so"]), list(rec["inputs"]), list(rec["columns"]), int(rec["refused_mask"]))
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _fingerprint(path: Path, how: str) -> str | None:
    """A file's sha256 (how "sha") or its size and mtime (how "stat"); None if it is gone."""
    try:
        if how == "stat":
            st = path.stat()
            return f"{st.st_size}:{st.st_mtime_ns}"
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _installed(path: str) -> bool:
    """A file of the Python installation or of a package installed into it (not lnoc's
    sources in an editable install, not the user's files)."""
    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}
    return any(path.startswith(os.path.join(r, "")) for r in roots)


def _process_start_ns() -> int | None:
    """When this process started, in time.time_ns's clock, a little early rather than late
    (Linux: its start in clock ticks since boot, /proc/self/stat); None if unknown."""
    try:
        with open("/proc/self/stat") as f:
            ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        age = time.clock_gettime_ns(time.CLOCK_BOOTTIME) - ticks * 10**9 // os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return None
    return time.time_ns() - age - START_MARGIN_NS


_RECORDS: list = []


def _audit(event: str, args) -> None:
    if event != "open" or not _RECORDS:
        return
    path, mode, flags = args
    if isinstance(path, int) or path is None:
        return
    try:
        path = os.path.abspath(os.fsdecode(path))
    except (TypeError, ValueError):
        return
    if isinstance(mode, str):
        writes = any(c in mode for c in "wax+")
    else:
        writes = bool((flags or 0) & (os.O_WRONLY | os.O_RDWR | os.O_CREAT))
    _RECORDS[-1][1 if writes else 0].add(path)


@contextlib.contextmanager
def _recording():
    """Collect the paths opened inside the block: yields (read, written) sets."""
    if not getattr(_audit, "installed", False):
        sys.addaudithook(_audit)        # a hook cannot be removed: it does nothing outside a recording
        _audit.installed = True
    opened = (set(), set())
    _RECORDS.append(opened)
    try:
        yield opened
    finally:
        _RECORDS.remove(opened)


def _remember(key: str, comp: Compiled, opened) -> None:
    """Write the record of a generation: every module loaded in this process and every file the
    generation read but did not write (`opened`, from _recording), with its fingerprint."""
    read, written = opened
    paths = {m.__file__ for m in list(sys.modules.values()) if isinstance(getattr(m, "__file__", None), str)}
    start = _process_start_ns()
    files = _fingerprints({os.path.abspath(p) for p in paths} | (read - written), start) if start else None
    if files is not None:
        _write_record(key, comp, files)


def _fingerprints(paths, start_ns: int) -> list | None:
    """[path, how, fingerprint] of each regular file of `paths`; None if one of them changed at
    or after `start_ns` (the code or data that ran may be older than the file)."""
    files = []
    for p in sorted(paths):
        try:
            st = os.stat(p)
        except OSError:
            continue
        if not stat.S_ISREG(st.st_mode) or p.startswith(VOLATILE):
            continue
        if st.st_mtime_ns >= start_ns:
            return None
        how = "stat" if _installed(p) else "sha"
        files.append([p, how, _fingerprint(Path(p), how)])
    return files


def _write_record(key: str, comp: Compiled, files: list) -> None:
    rec = {"format": CACHE_FORMAT, "so": str(comp.so), "inputs": comp.inputs, "columns": comp.columns,
           "refused_mask": comp.refused_mask, "files": files}
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=CACHE_DIR, prefix=key + ".", suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(rec, f)
    os.replace(tmp, CACHE_DIR / f"{key}.json")
