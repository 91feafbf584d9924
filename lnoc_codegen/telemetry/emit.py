"""Emit `<prefix>_telemetry.h/.c` (the firmware's packer) and `<prefix>_telemetry.json`
(the logger's schema) from one Schema.  One jinja2 template per C file, strict rendering."""
from __future__ import annotations

import functools

from pathlib import Path

import jinja2

from lnoc_codegen import __version__
from lnoc_codegen.errors import ModelError
from lnoc_codegen.names import is_c_identifier
from lnoc_codegen.telemetry.schema import CTYPES, Schema, check_budget

_PUT = {
    "u8": "*p++ = s->{name};",
    "u16": "p = {prefix}_telemetry_put_u16(p, s->{name});",
    "i16": "p = {prefix}_telemetry_put_u16(p, (uint16_t)s->{name});",
    "u32": "p = {prefix}_telemetry_put_u32(p, s->{name});",
    "i32": "p = {prefix}_telemetry_put_u32(p, (uint32_t)s->{name});",
    "f32": "p = {prefix}_telemetry_put_f32(p, s->{name});",
}


@functools.lru_cache(maxsize=None)
def _env() -> jinja2.Environment:
    """One environment a process: it keeps the compiled templates (compiling them is most of an
    emit's time; jinja2 recompiles a template whose file changed)."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(Path(__file__).parent / "templates")),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
    )


def render_telemetry(schema: Schema, prefix: str | None = None) -> dict[str, str]:
    """Return {filename: text} for the .h, .c and .json files."""
    prefix = prefix or schema.name
    if not is_c_identifier(prefix):
        raise ModelError("telemetry.prefix", f"{prefix!r} is not a C identifier", "use the model name")
    types = {f.ctype for f in schema.fields}
    ctx = dict(
        schema=schema, prefix=prefix, PREFIX=prefix.upper(), tool_version=__version__,
        schema_id_hex=f"0x{schema.schema_id:04X}", model=schema.meta.get("model", schema.name),
        model_hash=schema.meta.get("model_hash", "-"), ctype={k: v[1] for k, v in CTYPES.items()},
        width=max(len(f.name) for f in schema.fields),
        puts=[_PUT[f.ctype].format(prefix=prefix, name=f.name) for f in schema.fields],
        need_u32=bool(types & {"u32", "i32", "f32"}), need_f32="f32" in types,
    )
    env = _env()
    files = {f"{prefix}_telemetry.{ext}": env.get_template(f"telemetry.{ext}.j2").render(**ctx) for ext in ("h", "c")}
    files[f"{prefix}_telemetry.json"] = schema.to_json()
    return files


def emit_telemetry(schema: Schema, out_dir: str | Path, prefix: str | None = None,
                   period_s: float | None = 0.01, baud: int = 115200) -> list[Path]:
    """Check the byte budget (skipped when period_s is None), then write the three files."""
    if period_s is not None:
        check_budget(schema, period_s, baud)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in render_telemetry(schema, prefix).items():
        path = out_dir / name
        path.write_text(text)
        paths.append(path)
    return paths
