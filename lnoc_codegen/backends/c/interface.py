"""The machine-readable contract of the generated C: `<name>.interface.json`.

Host tools (PIL harness, replay, telemetry packer) read this file instead of parsing
the generated header.  It is built from the template context of `emit` -- the very
lists the template walks to print `<name>_inputs_t`, `<name>_outputs_t`,
`<name>_state_t` and `<name>_params_t`, the ESTIMATES X-macro, the status enum, the
BLOCK enum and the input check (declared ranges) -- so the description and the C cannot
drift apart; tests/test_interface.py checks every offset against avr-gcc.

Layouts are those of avr-gcc on the ATmega328P: every type has alignment 1 (no
padding), `LNOC_REAL` is 4 bytes whether it is float or double (avr-gcc's double is
32-bit), `int`/`unsigned` are 2 bytes.
"""
from __future__ import annotations

import hashlib
import json

INTERFACE_VERSION = 1  # bump when a key changes meaning or disappears

# Sizes on avr-gcc -mmcu=atmega328p; alignment is 1 for every type.
AVR_SIZES = {"LNOC_REAL": 4, "float": 4, "double": 4, "uint32_t": 4, "int32_t": 4,
             "uint16_t": 2, "int16_t": 2, "uint8_t": 1, "int8_t": 1, "unsigned": 2, "int": 2}
AVR_LAYOUT = "avr-gcc -mmcu=atmega328p: alignment 1 (no padding), LNOC_REAL/float/double 4 bytes, int 2 bytes"


def file_name(prefix: str) -> str:
    return f"{prefix}.interface.json"


def struct_layout(typename: str, members: list[tuple]) -> dict:
    """A struct as the AVR lays it out.  members: (name, C type, array length or None, doc[, unit])
    in declaration order; unit is "" when the model declares none."""
    fields, offset = [], 0
    for name, ctype, count, doc, *unit in members:
        size = AVR_SIZES[ctype] * (count or 1)
        fields.append({"name": name, "ctype": ctype, "count": count or 1, "array": count is not None,
                       "doc": doc, "unit": unit[0] if unit else "", "offset": offset, "size": size})
        offset += size
    return {"type": typename, "size": offset, "fields": fields}


def _phase_doc(ph, turn: int) -> str:
    # the same comment the template prints after the phase field
    if ph.modulus == turn:
        return f"phase of omega = {ph.omega} rad/s; 2^32 = one turn"
    return f"phase of omega = {ph.omega} rad/s; {ph.modulus} = one turn, exact"


def describe(program, config, ctx: dict, header_text: str = "") -> dict:
    """The interface description of one emitted controller, as plain JSON-able data.

    program: the ir.StepProgram; config: the CConfig; ctx: the context `emit` renders
    model.h.j2 with; header_text: the rendered header (its SHA-256 is recorded so a
    reader can tell a stale interface file from the header it belongs to)."""
    real_members = [(s.name, "LNOC_REAL", None, s.doc) for s in ctx["states"]]
    real_members += [(a["name"], "LNOC_REAL", a["count"], a["doc"]) for a in ctx["arrays"]]
    # model.h.j2: `uint32_t tick` first (and `LNOC_REAL tick_base` when k is read), then one uint32_t
    # per phase, then the real states and arrays
    if ctx["tick_base"]:
        state_members = [("tick", "uint32_t", None, "samples since init, modulo 2^32"),
                         ("tick_base", "LNOC_REAL", None, "2^32 times its wraps: k = tick_base + tick never wraps "
                                                          "(2^32 samples: 49.7 days at 1 kHz)")]
    else:
        state_members = [("tick", "uint32_t", None, "samples since init")]
    state_members += [(ph.name, "uint32_t", None, _phase_doc(ph, ctx["turn"])) for ph in ctx["phases"]]
    meta = program.meta
    units = ctx["meta"].get("units", {})  # what model.h.j2 prints in the field comments
    return build(
        ctx["p"],
        inputs=[(i.name, "LNOC_REAL", None, i.doc, units.get(i.name, "")) for i in ctx["inputs"]],
        outputs=[(o["name"], "LNOC_REAL", None, o["doc"], units.get(o["name"], "")) for o in ctx["outputs"]],
        state=state_members + real_members,
        params=real_members,
        estimates=[s.name for s in ctx["estimates"]],
        blocks=ctx["block_ids"],
        status_bits=ctx["status_bits"],
        input_ranges=ctx["input_ranges"],
        h_seconds=program.h,
        u_max=program.u_max,
        scalar=config.real,
        model=meta.get("model", program.name),
        version=meta.get("version", ""),
        model_hash=meta.get("hash", ""),
        family=meta.get("family", ""),
        u=program.u_names,
        u_raw=[raw for _, raw in ctx["u_pairs"]],
        ref0=program.ref0_names,
        y=meta.get("y"),
        tunables=[{"id": k, "path": t.path, "field": t.name, "lo": t.lo, "hi": t.hi, "default": t.default,
                   "doc": t.doc} for k, t in enumerate(program.tunables)],
        header_text=header_text,
    )


def _members(members) -> list[tuple[str, str, int | None, str]]:
    # a bare name is a scalar LNOC_REAL without a comment
    return [(m, "LNOC_REAL", None, "") if isinstance(m, str) else tuple(m) + (None, "")[len(m) - 2:]
            for m in members]


def build(prefix: str, *, inputs, outputs, state, params=None, estimates=(), blocks=(), status_bits=None,
          input_ranges=None, h_seconds: float, u_max: float = 0.0, scalar: str = "float", model: str | None = None,
          version: str = "", model_hash: str = "", family: str = "", u=("u",), u_raw=("u_raw",),
          ref0=("ref0",), y=None, tunables=(), header_text: str = "") -> dict:
    """The interface dict from its parts.  `describe` calls it for generated code; a test's
    hand-written stand-in for a generated controller can call it too.  Members of a struct:
    (name, C type[, array length or None[, doc[, unit]]]) or a bare name (a scalar LNOC_REAL);
    blocks: the block names in id order ("end" is appended); status_bits: names of bit 0, 1, ...
    (default lnoc_codegen.ir.STATUS_BITS); input_ranges: input name -> (lower, upper) the step
    checks (default none: the finite check only)."""
    from lnoc_codegen.ir import STATUS_DOCS

    if status_bits is None:
        from lnoc_codegen.ir import STATUS_BITS as status_bits
    P = prefix.upper()
    state = _members(state)
    if params is None:
        params = [m for m in state if m[1] == "LNOC_REAL"]
    structs = {
        "inputs": struct_layout(f"{prefix}_inputs_t", _members(inputs)),
        "outputs": struct_layout(f"{prefix}_outputs_t", _members(outputs)),
        "state": struct_layout(f"{prefix}_state_t", state),
        "params": struct_layout(f"{prefix}_params_t", _members(params)),
    }
    status = [{"name": "ok", "macro": f"{P}_OK", "value": 0}]
    status += [{"name": b, "macro": f"{P}_{b.upper()}", "bit": i, "value": 1 << i, "doc": STATUS_DOCS.get(b, "")}
               for i, b in enumerate(status_bits)]
    block_ids = [{"name": b, "macro": f"{P}_BLOCK_{b.upper()}", "id": i} for i, b in enumerate(blocks)]
    block_ids.append({"name": "end", "macro": f"{P}_BLOCK_END", "id": len(block_ids)})
    return {
        "interface_version": INTERFACE_VERSION,
        "model": model or prefix,
        "prefix": prefix,
        "version": version,
        "model_hash": model_hash,
        "family": family,
        "h_seconds": float(h_seconds),
        "u_max": float(u_max),
        "scalar": scalar,
        "header": f"{prefix}.h",
        "header_sha256": hashlib.sha256(header_text.encode()).hexdigest() if header_text else "",
        "layout": AVR_LAYOUT,
        "structs": structs,
        "estimates": list(estimates),
        "blocks": block_ids,
        "status": status,
        # what the step refuses besides NaN, inf and |x| > FLT_MAX (status bad_input)
        "input_ranges": {name: [float(lo), float(hi)] for name, (lo, hi) in (input_ranges or {}).items()},
        "signals": {"u": list(u), "u_raw": list(u_raw), "ref0": list(ref0),
                    # per reference, the controller input that measures its output (None: none does)
                    **({"y": list(y)} if y is not None else {})},
        # parameters that can change at run time (<prefix>_tune), by id: path, state field, range
        **({"tunables": list(tunables)} if tunables else {}),
    }


def to_json(interface: dict) -> str:
    return json.dumps(interface, indent=2) + "\n"
