"""The telemetry schema registry: how `lnoc log` finds a firmware's schema without `--schema`.

Every frame carries its 16-bit schema id (a hash of its field list).  `lnoc build` (through
host_tools.pil.telemetry_files) writes the schema of every firmware it builds, by id, into

    <build root>/telemetry/<id:04x>-<model>.json     (build/ of the working directory, or $LNOC_BUILD_DIR)
    ~/.cache/lnoc/telemetry/<id:04x>-<model>.json    ($XDG_CACHE_HOME/lnoc/telemetry; LNOC_SCHEMA_CACHE=0: not)

and the logger, on the first frame whose id it does not know, searches in this order

    1. $LNOC_SCHEMA_PATH: directories or schema files, separated by os.pathsep; a directory may also
       be a generated-code directory (its <prefix>_telemetry.json are read)
    2. the directory of the capture being replayed (`lnoc log --replay RUN.bin`): *_telemetry.json
    3. <build root>/telemetry
    4. ~/.cache/lnoc/telemetry
    5. the built-in layouts: the DC-motor frame with the default estimates and the firmware's flag
       bits, and the two layouts lnoc used before this registry (captures made then still decode)

The first place with a schema of that id and payload length wins; within a directory, the most
recently written.  Nothing goes into the firmware: the flash cost is zero.
"""
from __future__ import annotations

import os
import pathlib
import tempfile
from dataclasses import dataclass

from lnoc_codegen.errors import LnocError
from lnoc_codegen.telemetry import DC_MOTOR_ESTIMATES, Schema, dc_motor_schema

ENV_PATH = "LNOC_SCHEMA_PATH"
ENV_CACHE = "LNOC_SCHEMA_CACHE"       # a directory to use instead of ~/.cache/lnoc/telemetry, or 0 for none

# Status-bit layouts of lnoc's DC-motor frame before the flag names had one source: the firmware's
# until it gained fault_overrun (schema 0x9F86 with the default estimates) and the generator's old
# default (0xA297, which the stand-in device sent).  Only for decoding old captures.
LEGACY_FLAG_BITS = (
    ("running", "saturated", "fault_nonfinite", "fault_stall", "encoder_error", "tx_dropped", "wdt_reset"),
    ("saturated", "fault_nonfinite", "watchdog_reset", "motor_enabled", "encoder_fault"),
)


def build_dir() -> pathlib.Path:
    """<build root>/telemetry: the build root of host_tools.pil.build (./build or $LNOC_BUILD_DIR)."""
    root = os.environ.get("LNOC_BUILD_DIR") or "build"
    return pathlib.Path(root) / "telemetry"


def user_dir() -> pathlib.Path | None:
    env = os.environ.get(ENV_CACHE)
    if env is not None:
        return None if env.strip() in ("", "0") else pathlib.Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "lnoc" / "telemetry"


def env_entries() -> list[pathlib.Path]:
    return [pathlib.Path(p) for p in os.environ.get(ENV_PATH, "").split(os.pathsep) if p.strip()]


def search_path(extra: list[pathlib.Path] | None = None) -> list[pathlib.Path]:
    """Where a schema is looked for, in order (see the module docstring)."""
    dirs = env_entries() + list(extra or []) + [build_dir()]
    user = user_dir()
    if user is not None:
        dirs.append(user)
    return dirs


def file_name(schema: Schema) -> str:
    return f"{schema.schema_id:04x}-{schema.name}.json"


def register(schema: Schema, dirs: list[pathlib.Path] | None = None) -> list[pathlib.Path]:
    """Write `schema` into the registry directories (default: <build root>/telemetry and the user
    cache); returns the files written.  A directory that cannot be written is skipped."""
    if dirs is None:
        dirs = [build_dir()] + ([user_dir()] if user_dir() is not None else [])
    text = schema.to_json()
    written = []
    for d in dirs:
        try:
            d.mkdir(parents=True, exist_ok=True)
            target = d / file_name(schema)
            if target.exists() and target.read_text() == text:
                os.utime(target)            # the most recent build of this id wins a tie
            else:
                fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{target.name}.", suffix=".tmp")
                with os.fdopen(fd, "w") as f:
                    f.write(text)
                os.chmod(tmp, 0o644)
                os.replace(tmp, target)
            written.append(target)
        except OSError:
            continue
    return written


@dataclass
class Found:
    schema: Schema
    source: str            # a path, or "built-in"
    others: list[str]      # other sources of the same id whose metadata differ


def _load(path: pathlib.Path) -> Schema | None:
    try:
        return Schema.load(path)
    except (LnocError, OSError, ValueError):
        return None


def _candidates(entry: pathlib.Path, schema_id: int, generated: bool) -> list[pathlib.Path]:
    if entry.is_file():
        return [entry]
    if not entry.is_dir():
        return []
    names = {p for pat in (f"{schema_id:04x}*.json", f"{schema_id:04X}*.json") for p in entry.glob(pat)}
    if generated:
        names |= set(entry.glob("*_telemetry.json"))
    return sorted(names, key=lambda p: p.stat().st_mtime if p.exists() else 0, reverse=True)


def builtin_schemas() -> list[Schema]:
    """The frames of lnoc's DC-motor firmware: dc_motor's before issue 25 (the thesis's estimates,
    the default schema), the shipped dc_motor's (five estimates), dc_motor_thesis's, and the
    legacy flag layouts of old captures."""
    return ([dc_motor_schema(), dc_motor_schema(DC_MOTOR_ESTIMATES), dc_motor_schema(name="dc_motor_thesis")]
            + [dc_motor_schema(flag_bits=bits) for bits in LEGACY_FLAG_BITS])


def lookup(schema_id: int, payload_len: int | None = None, version: int | None = None,
           extra: list[pathlib.Path] | None = None, builtin: bool = True) -> Found | None:
    """The schema of id `schema_id` (and this payload length and protocol version, when given)."""
    def fits(s: Schema) -> bool:
        return s.schema_id == schema_id and (payload_len is None or s.payload_len == payload_len) \
            and (version is None or s.version == version)

    env = set(env_entries()) | set(extra or [])
    for entry in search_path(extra):
        hits = []
        for p in _candidates(entry, schema_id, generated=entry in env):
            s = _load(p)
            if s is not None and fits(s):
                hits.append((s, p))
        if hits:
            best, path = hits[0]
            others = [str(p) for s, p in hits[1:] if s.meta.get("tick_period_s") != best.meta.get("tick_period_s")
                      or s.meta.get("u_max") != best.meta.get("u_max")]
            return Found(best, str(path), others)
    if builtin:
        for s in builtin_schemas():
            if fits(s):
                return Found(s, "built-in", [])
    return None


class Resolver:
    """A StreamDecoder resolver over the registry; `notes` says where each schema came from."""

    def __init__(self, extra: list[pathlib.Path] | None = None):
        self.extra = list(extra or [])
        self.found: dict[int, Found] = {}
        self.notes: list[str] = []

    def __call__(self, schema_id: int, version: int, payload_len: int) -> Schema | None:
        f = lookup(schema_id, payload_len, version, self.extra)
        if f is None:
            where = ", ".join(str(p) for p in search_path(self.extra))
            self.notes.append(f"schema 0x{schema_id:04X} ({payload_len}-byte payload) is not in the registry "
                              f"({where}) nor built in: build the firmware with `lnoc build` here, add its "
                              f"<prefix>_telemetry.json directory to {ENV_PATH}, or pass --schema")
            return None
        self.found[schema_id] = f
        if f.source == "built-in":
            self.notes.append(f"schema 0x{schema_id:04X}: the built-in {f.schema.name} layout (not in the "
                              f"registry), t assumes {f.schema.meta.get('tick_period_s', 0.001):g} s per tick; "
                              f"pass --schema for another firmware")
        else:
            self.notes.append(f"schema 0x{schema_id:04X} ({f.schema.name}) from {f.source}")
            if f.others:
                self.notes.append(f"schema 0x{schema_id:04X} is also registered with other metadata "
                                  f"({', '.join(f.others)}); used the most recent; pass --schema to choose")
        return f.schema
