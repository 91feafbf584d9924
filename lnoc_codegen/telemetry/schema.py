"""The telemetry frame schema: the single description from which the C packer, the
JSON schema file and the Python decoder are all derived, so they cannot drift apart.

Frame on the wire (see docs/telemetry.md):

    COBS( [version u8][schema_id u16][seq u16][fields, little-endian ...][crc u16] ) 0x00

The CRC is CRC-16/CCITT-FALSE over every payload byte before it, stored little-endian.
"""
from __future__ import annotations

import hashlib
import json
import struct
from dataclasses import dataclass, field as dc_field
from pathlib import Path

from lnoc_codegen.errors import ModelError
from lnoc_codegen.names import is_c_identifier
from lnoc_codegen.telemetry.cobs import max_encoded_len

PROTOCOL_VERSION = 1
HEADER_LEN = 5          # version u8, schema_id u16, seq u16
CRC_LEN = 2

# wire type -> (struct code, C type, size in bytes)
CTYPES = {
    "u8": ("B", "uint8_t", 1),
    "u16": ("H", "uint16_t", 2),
    "u32": ("I", "uint32_t", 4),
    "i16": ("h", "int16_t", 2),
    "i32": ("i", "int32_t", 4),
    "f32": ("f", "float", 4),
}
_RESERVED = {"seq", "t"}


@dataclass(frozen=True)
class Field:
    """One field of the frame.  Physical value = raw wire value * scale."""

    name: str
    ctype: str
    unit: str = "1"
    scale: float = 1.0
    doc: str = ""
    bits: tuple[str, ...] = ()      # names of bit 0, 1, ... for a flags field

    @property
    def size(self) -> int:
        return CTYPES[self.ctype][2]

    def canonical(self) -> str:
        return f"{self.name}:{self.ctype}:{self.unit}:{self.scale!r}:{','.join(self.bits)}"


@dataclass(frozen=True)
class Schema:
    """An ordered list of fields plus metadata that does not change the wire format."""

    name: str
    fields: tuple[Field, ...]
    version: int = PROTOCOL_VERSION
    meta: dict = dc_field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self):
        validate(self)

    @property
    def schema_id(self) -> int:
        """Stable 16-bit id: the first two bytes of SHA-256 over the canonical field list."""
        text = ";".join(f.canonical() for f in self.fields).encode()
        return int.from_bytes(hashlib.sha256(text).digest()[:2], "little")

    @property
    def struct_format(self) -> str:
        return "<" + "".join(CTYPES[f.ctype][0] for f in self.fields)

    @property
    def payload_len(self) -> int:
        """Unencoded payload length: header, fields and CRC."""
        return HEADER_LEN + sum(f.size for f in self.fields) + CRC_LEN

    @property
    def wire_len(self) -> int:
        """Worst-case bytes on the wire per frame: COBS encoding plus the 0x00 delimiter."""
        return max_encoded_len(self.payload_len) + 1

    def field(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def columns(self) -> list[str]:
        """Decoded-frame keys, in CSV order: seq first, then the fields."""
        return ["seq"] + [f.name for f in self.fields]

    # --- JSON -----------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "protocol_version": self.version,
            "schema_id": self.schema_id,
            "schema_id_hex": f"0x{self.schema_id:04X}",
            "payload_len": self.payload_len,
            "wire_len": self.wire_len,
            "meta": dict(self.meta),
            "fields": [
                {"name": f.name, "ctype": f.ctype, "unit": f.unit, "scale": f.scale,
                 "doc": f.doc, **({"bits": list(f.bits)} if f.bits else {})}
                for f in self.fields
            ],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2) + "\n"

    @classmethod
    def from_dict(cls, d: dict, source: str = "schema") -> "Schema":
        try:
            fields = tuple(
                Field(name=f["name"], ctype=f["ctype"], unit=f.get("unit", "1"),
                      scale=float(f.get("scale", 1.0)), doc=f.get("doc", ""),
                      bits=tuple(f.get("bits", ())))
                for f in d["fields"]
            )
            schema = cls(name=d["name"], fields=fields,
                         version=int(d.get("protocol_version", PROTOCOL_VERSION)),
                         meta=dict(d.get("meta", {})))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(source, f"not a telemetry schema ({exc!r})",
                             "use the <prefix>_telemetry.json written by the code generator") from exc
        if "schema_id" in d and int(d["schema_id"]) != schema.schema_id:
            raise ModelError(f"{source}: schema_id",
                             f"file says 0x{int(d['schema_id']):04X} but its fields hash to "
                             f"0x{schema.schema_id:04X}", "regenerate the schema file; do not edit it")
        return schema

    @classmethod
    def load(cls, path: str | Path) -> "Schema":
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:  # ValueError: JSON and UTF-8 decoding
            raise ModelError(str(path), f"cannot read the schema ({type(exc).__name__}: {exc})",
                             "pass the <prefix>_telemetry.json written next to the generated C") from None
        if not isinstance(data, dict):
            raise ModelError(str(path), "is not a telemetry schema (not a JSON object)",
                             "pass the <prefix>_telemetry.json written next to the generated C")
        try:
            return cls.from_dict(data, source=str(path))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(str(path), f"is not a telemetry schema ({type(exc).__name__}: {exc})",
                             "pass the <prefix>_telemetry.json written next to the generated C") from None


def validate(schema: Schema) -> None:
    """Names must be C identifiers, unique, not reserved; types known; scales finite and non-zero."""
    if not is_c_identifier(schema.name):
        raise ModelError("telemetry.name", f"{schema.name!r} is not a C identifier", "use [A-Za-z_][A-Za-z0-9_]*")
    if not 0 <= schema.version <= 255:
        raise ModelError("telemetry.version", f"{schema.version} does not fit in a u8", "use 0..255")
    if not schema.fields:
        raise ModelError("telemetry.fields", "the schema has no fields", "add at least one field")
    seen = set()
    for f in schema.fields:
        where = f"telemetry.fields.{f.name}"
        if not is_c_identifier(f.name):
            raise ModelError(where, f"{f.name!r} is not a C identifier", "rename the field")
        if f.name in _RESERVED:
            raise ModelError(where, f"{f.name!r} is reserved (seq is in the header, t is computed)",
                             "rename the field")
        if f.name in seen:
            raise ModelError(where, "the name appears twice", "give each field a unique name")
        seen.add(f.name)
        if f.ctype not in CTYPES:
            raise ModelError(where, f"unknown type {f.ctype!r}", f"use one of {', '.join(CTYPES)}")
        if not (f.scale == f.scale and f.scale not in (0.0, float("inf"), float("-inf"))):
            raise ModelError(where, f"scale {f.scale!r} is not a finite non-zero number", "use e.g. 1.0 or 0.001")
        if f.bits and f.ctype.startswith("f"):
            raise ModelError(where, "bit names on a float field", "use u8/u16/u32 for flags")
        if len(f.bits) > 8 * f.size:
            raise ModelError(where, f"{len(f.bits)} bit names do not fit in {f.ctype}", "use a wider type")


def bytes_per_period(period_s: float, baud: int, bits_per_byte: int = 10) -> int:
    """Bytes a UART moves in one period: 8N1 is 10 bits per byte (start, 8 data, stop)."""
    return int(baud * period_s / bits_per_byte + 1e-9)


def check_budget(schema: Schema, period_s: float, baud: int) -> int:
    """Raise ModelError if one frame (COBS + delimiter, worst case) does not fit the period.

    The error names the first field at which the frame leaves the budget and says by
    how many bytes the whole frame is over.  Returns the spare bytes otherwise.
    """
    if period_s <= 0 or baud <= 0:
        raise ModelError("telemetry.period_s" if period_s <= 0 else "telemetry.baud",
                         f"must be positive (period_s={period_s}, baud={baud})", "use e.g. 0.01 s and 115200")
    budget = bytes_per_period(period_s, baud)
    total = schema.wire_len
    if total <= budget:
        return budget - total
    size = HEADER_LEN + CRC_LEN
    culprit = schema.fields[-1]
    for f in schema.fields:
        size += f.size
        if max_encoded_len(size) + 1 > budget:
            culprit = f
            break
    raise ModelError(
        f"telemetry.fields.{culprit.name}",
        f"frame of schema {schema.name!r} is {total} bytes on the wire (payload {schema.payload_len} + COBS "
        f"{total - 1 - schema.payload_len} + delimiter 1) but {period_s} s at {baud} baud 8N1 moves only "
        f"{budget} bytes: {total - budget} bytes over; the frame leaves the budget at field {culprit.name!r}",
        "drop or narrow fields (f32 -> i16 with a scale), lengthen the telemetry period or raise the baud rate",
    )


def pack_payload(schema: Schema, seq: int, raw: dict) -> bytes:
    """Unencoded payload with CRC, from raw (unscaled) wire values; for tests and simulators."""
    from lnoc_codegen.telemetry.crc import crc16_ccitt_false

    body = struct.pack("<BHH", schema.version, schema.schema_id, seq & 0xFFFF)
    body += struct.pack(schema.struct_format, *(raw[f.name] for f in schema.fields))
    return body + struct.pack("<H", crc16_ccitt_false(body))


def encode_frame(schema: Schema, seq: int, raw: dict) -> bytes:
    """The complete frame on the wire: COBS(payload) + 0x00."""
    from lnoc_codegen.telemetry.cobs import encode

    return encode(pack_payload(schema, seq, raw)) + b"\x00"
