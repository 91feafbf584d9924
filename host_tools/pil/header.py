"""What the PIL needs to know about a generated header: field names and AVR offsets
of its structs, the estimates X-macro, the block ids."""
from __future__ import annotations

import dataclasses
import pathlib
import re

# Sizes on avr-gcc (ints are 16-bit, no padding: every type has alignment 1).
AVR_SIZES = {"LNOC_REAL": 4, "float": 4, "double": 4, "uint32_t": 4, "int32_t": 4,
             "uint16_t": 2, "int16_t": 2, "uint8_t": 1, "int8_t": 1, "unsigned": 2, "int": 2}


@dataclasses.dataclass(frozen=True)
class Field:
    name: str
    ctype: str
    offset: int
    size: int


@dataclasses.dataclass(frozen=True)
class ModelHeader:
    name: str
    inputs: tuple[Field, ...]
    outputs: tuple[Field, ...]
    state: tuple[Field, ...]
    estimates: tuple[str, ...]
    blocks: dict[int, str]
    h_seconds: float
    u_max: float

    def state_field(self, name: str) -> Field:
        for f in self.state:
            if f.name == name:
                return f
        raise KeyError(f"{self.name}_state_t has no field {name!r}; it has {[f.name for f in self.state]}")


def _struct(text: str, typename: str) -> tuple[Field, ...]:
    m = re.search(r"typedef\s+struct\s*\{([^{}]*)\}\s*" + re.escape(typename) + r"\s*;", text)
    if not m:
        raise ValueError(f"no struct {typename} in the generated header")
    body = re.sub(r"/\*.*?\*/", "", m.group(1), flags=re.S)
    fields, offset = [], 0
    for decl in body.split(";"):
        decl = decl.strip()
        if not decl:
            continue
        ctype, names = decl.split(None, 1)
        size = AVR_SIZES[ctype]
        for name in (n.strip() for n in names.split(",")):
            arr = re.fullmatch(r"(\w+)\[(\d+)\]", name)
            if arr:  # a learnt array (a network's output weights): one field per element
                for j in range(int(arr.group(2))):
                    fields.append(Field(f"{arr.group(1)}_{j}", ctype, offset, size))
                    offset += size
                continue
            fields.append(Field(name, ctype, offset, size))
            offset += size
    return tuple(fields)


def parse(path: str | pathlib.Path) -> ModelHeader:
    path = pathlib.Path(path)
    text = path.read_text()
    name = path.stem
    up = name.upper()
    est = re.search(rf"#define\s+{up}_ESTIMATES\(X\)\s*(.*)", text)
    estimates = tuple(re.findall(r"X\((\w+)\)", est.group(1))) if est else ()
    blocks = {int(v): k[len(up) + 7:].lower()
              for k, v in re.findall(rf"\b({up}_BLOCK_\w+)\s*=\s*(\d+)", text)}
    h = re.search(rf"#define\s+{up}_H_SECONDS\s+([0-9.eE+-]+)", text)
    umax = re.search(rf"#define\s+{up}_U_MAX\s+([0-9.eE+-]+)", text)
    return ModelHeader(
        name=name,
        inputs=_struct(text, f"{name}_inputs_t"),
        outputs=_struct(text, f"{name}_outputs_t"),
        state=_struct(text, f"{name}_state_t"),
        estimates=estimates,
        blocks=blocks,
        h_seconds=float(h.group(1)) if h else 0.001,
        u_max=float(umax.group(1)) if umax else 0.0,
    )
