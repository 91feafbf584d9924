"""The fuzz targets, built with clang: -fsanitize=fuzzer,address,undefined plus the implicit
integer truncation check (an index that wraps in a narrow type is reported, not only one that
then lands outside a buffer); every sanitizer finding aborts (-fno-sanitize-recover=all).

    build_targets(out_dir) -> {target name: binary}

A target is a harness in targets/ and the firmware's own sources it exercises, compiled as the
AVR build compiles them but for the host: wire.c (COBS, CRC, frame assembly, the parameter
frame), agent/net.c (the boards' network frames, at two frame sizes) and the generated telemetry
packer (two schemas, each in its memcpy and its field-by-field layout)."""
from __future__ import annotations

import dataclasses
import hashlib
import pathlib
import shutil
import subprocess

from lnoc_codegen.errors import ToolError
from lnoc_codegen.telemetry import CTYPES, Field, Schema, dc_motor_schema, render_telemetry

from host_tools.pil.build import FIRMWARE_DIR

TARGETS_DIR = pathlib.Path(__file__).resolve().parent / "targets"
CLANG = "clang"
SANITIZE = ["-fsanitize=fuzzer,address,undefined,implicit-integer-truncation", "-fno-sanitize-recover=all"]
CFLAGS = ["-std=c99", "-O1", "-g", "-Wall", "-Wextra", "-Werror", "-fno-omit-frame-pointer"]


@dataclasses.dataclass(frozen=True)
class Target:
    name: str
    harness: str                       # targets/<harness>
    sources: tuple[str, ...]           # firmware sources, relative to firmware/
    defines: tuple[str, ...] = ()
    net: tuple[int, int] | None = None     # (NET_N_IN, NET_N_OUT) of the net_config.h written for it
    schema: str | None = None              # "mixed" or "big": the telemetry packer generated for it
    max_len: int = 512                     # libFuzzer's -max_len
    what: str = ""
    seeds: tuple[bytes, ...] = ()          # the corpus it starts from (libFuzzer runs each first)


def _mixed_schema() -> Schema:
    """The motor's frame with a field of every wire type (u8, u16, u32, i16, i32, f32)."""
    base = dc_motor_schema()
    extra = tuple(Field(f"x_{c}", c, doc=f"one {c}") for c in CTYPES)
    return Schema("fz", base.fields + extra)


def _big_schema() -> Schema:
    """72 floats and the flags: a 296-byte payload, past COBS's 254-byte blocks."""
    return Schema("fz", tuple(Field(f"v{k}", "f32") for k in range(72)) + (Field("flags", "u8", bits=("a", "b")),))


SCHEMAS = {"mixed": _mixed_schema, "big": _big_schema}

# fuzz_params.c's input: [tunables - 1][mode][schema lo, hi] then, in mode 1 | 4 | 8 | 16 (payloads
# given a correct CRC, version, kind, schema and count), payloads [len][len bytes] of one field
# each: [version, schema lo, hi, kind, request, count, id, 4 value bytes].  Without a seed, 5,000
# inputs reached the field-id check 0 to 5 times from the same -seed (libFuzzer's coverage feedback
# is not bit-reproducible under ASan): one frame whose id is the number of tunables (refused, the
# bound issue 21 found) and one that is accepted start every run at the deep checks.
_PARAM_SEEDS = (
    bytes([3, 29, 0x34, 0x12, 11, 0, 0, 0, 0, 0x42, 0, 4, 1, 2, 3, 4,
           11, 0, 0, 0, 0, 0x43, 0, 0, 0x00, 0x00, 0x80, 0x3F]),
)
WIRE = ("wire.c",)
TARGETS = (
    Target("cobs", "fuzz_cobs.c", WIRE, max_len=300, what="COBS decode/encode and the CRC"),
    Target("params", "fuzz_params.c", WIRE, max_len=2048, seeds=_PARAM_SEEDS,
           what="the parameter frame: assembly, decode, checks, field writes"),
    Target("net_small", "fuzz_net.c", ("agent/net.c",) + WIRE, net=(2, 1), max_len=600,
           what="the boards' network frames, 2 + 1 floats"),
    Target("net_large", "fuzz_net.c", ("agent/net.c",) + WIRE, net=(30, 31), max_len=1200,
           what="the boards' network frames, 30 + 31 floats (the longest payload, 250 B)"),
    Target("telemetry", "fuzz_telemetry.c", (), schema="mixed", max_len=128,
           what="the telemetry packer, every field type, memcpy layout"),
    Target("telemetry_portable", "fuzz_telemetry.c", (), schema="mixed", defines=("LNOC_TELEMETRY_PORTABLE_LAYOUT",),
           max_len=128, what="the telemetry packer, every field type, field by field"),
    Target("telemetry_big", "fuzz_telemetry.c", (), schema="big", max_len=400,
           what="the telemetry packer, a 296-byte payload (0xFF blocks), memcpy layout"),
    Target("telemetry_big_portable", "fuzz_telemetry.c", (), schema="big", defines=("LNOC_TELEMETRY_PORTABLE_LAYOUT",),
           max_len=400, what="the telemetry packer, a 296-byte payload, field by field"),
)
BY_NAME = {t.name: t for t in TARGETS}


def clang() -> str:
    path = shutil.which(CLANG)
    if path is None:
        raise ToolError("clang not found: lnoc fuzz needs Debian's clang and libclang-rt-dev (libFuzzer and the "
                        "sanitizers); run scripts/setup.sh")
    return path


def _net_config(n_in: int, n_out: int) -> str:
    return "\n".join(["/* lnoc fuzz: the frame sizes of this target */", "#ifndef LNOC_NET_CONFIG_H",
                      "#define LNOC_NET_CONFIG_H", "#define NET_VERSION 1u", f"#define NET_N_IN {n_in}u",
                      f"#define NET_N_OUT {n_out}u", "#endif", ""])


def _write_if_changed(path: pathlib.Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


def build_target(t: Target, out_dir: pathlib.Path, firmware_dir: pathlib.Path = FIRMWARE_DIR) -> pathlib.Path:
    """One target's binary in out_dir/<name>/ (rebuilt only when a source or flag changed), from the
    firmware sources in firmware_dir (the tests give a mutated copy, to show the fuzzer finds it)."""
    d = out_dir / t.name
    d.mkdir(parents=True, exist_ok=True)
    sources = [TARGETS_DIR / t.harness] + [firmware_dir / s for s in t.sources]
    includes = [TARGETS_DIR, firmware_dir, firmware_dir / "agent", d]
    if t.net is not None:
        _write_if_changed(d / "net_config.h", _net_config(*t.net))
    if t.schema is not None:
        for name, text in render_telemetry(SCHEMAS[t.schema](), prefix="fz").items():
            _write_if_changed(d / name, text)
        sources.append(d / "fz_telemetry.c")
    cmd = [clang(), *CFLAGS, *SANITIZE, *(f"-D{x}" for x in t.defines), *(f"-I{i}" for i in includes),
           *map(str, sources), "-o"]
    deps = sorted({*sources, *TARGETS_DIR.glob("*.h"), firmware_dir / "wire.h", *d.glob("*.h")}
                  | ({firmware_dir / "agent" / "net.h"} if t.net else set()))
    tag = hashlib.sha256((" ".join(cmd) + "".join(p.read_text() for p in deps)).encode()).hexdigest()[:12]
    binary = d / f"fuzz_{t.name}"
    stamp = d / "build.tag"
    if binary.exists() and stamp.exists() and stamp.read_text() == tag:
        return binary
    p = subprocess.run(cmd + [str(binary)], capture_output=True, text=True)
    if p.returncode != 0:
        raise ToolError(f"fuzz target {t.name}: clang failed:\n{p.stderr[-3000:]}")
    stamp.write_text(tag)
    return binary


def build_shared(out_dir: pathlib.Path, firmware_dir: pathlib.Path = FIRMWARE_DIR) -> pathlib.Path:
    """firmware_dir's wire.c as a host shared library (gcc, strict warnings), for ctypes: the tests'
    differential checks against the Python side (lnoc_codegen/telemetry/cobs.py, host_tools/tune.py)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    src = firmware_dir / "wire.c"
    tag = hashlib.sha256((src.read_text() + (firmware_dir / "wire.h").read_text()).encode()).hexdigest()[:12]
    so = out_dir / f"libwire_{tag}.so"
    if not so.exists():
        p = subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-fPIC", "-shared",
                            f"-I{firmware_dir}", str(src), "-o", str(so)], capture_output=True, text=True)
        if p.returncode != 0:
            raise ToolError(f"gcc failed on {src}:\n{p.stderr[-3000:]}")
    return so
