"""The status bits have one definition, lnoc_codegen.telemetry.FLAG_BITS: the firmware's schema carries
them, the generated packer defines their masks (<MODEL>_TELEMETRY_FLAGS_<NAME>), the firmware's runtime
takes its LNOC_FLAG_<NAME> from those (firmware/telemetry.h defines no bit position of its own), the host
tools (host_tools.pil.frames) read them from the same tuple, and docs/telemetry.md shows them."""
from __future__ import annotations

import re
from pathlib import Path

from host_tools.pil import frames
from lnoc_codegen.telemetry import FAULT_BITS, FLAG_BITS, dc_motor_schema, emit_telemetry

ROOT = Path(__file__).resolve().parents[1]


def test_firmware_defines_no_bit_position():
    text = (ROOT / "firmware" / "telemetry.h").read_text()
    assert not re.search(r"1[uU]?\s*<<\s*\d", text), "firmware/telemetry.h must take the bits from the packer"
    used = re.findall(r"#define LNOC_FLAG_([A-Z0-9_]+) TLMU_\(_FLAGS_([A-Z0-9_]+)\)", text)
    assert sorted(a.lower() for a, _ in used) == sorted(FLAG_BITS)
    assert all(a == b for a, b in used)
    faults = re.search(r"#define LNOC_FAULTS \(([^)]*)\)", text).group(1)
    assert sorted(n.lower() for n in re.findall(r"LNOC_FLAG_([A-Z0-9_]+)", faults)) == sorted(FAULT_BITS)


def test_host_tools_use_the_same_tuple():
    assert frames.FLAG_BITS is FLAG_BITS
    assert frames.FLAG == {n: 1 << k for k, n in enumerate(FLAG_BITS)}
    assert frames.FLAG_NAMES == dict(enumerate(FLAG_BITS))
    assert dc_motor_schema().field("flags").bits == FLAG_BITS


def test_generated_packer_defines_the_masks(tmp_path):
    emit_telemetry(dc_motor_schema(), tmp_path, prefix="m", period_s=None)
    text = (tmp_path / "m_telemetry.h").read_text()
    got = {n.lower(): int(k) for n, k in re.findall(r"#define M_TELEMETRY_FLAGS_([A-Z0-9_]+) \(1u << (\d+)\)", text)}
    assert got == {n: k for k, n in enumerate(FLAG_BITS)}


def test_firmware_schema_carries_the_bits(tmp_path):
    from host_tools.pil import header
    from lnoc_codegen.api import generate
    from lnoc_codegen.loader import load

    from host_tools.logger.registry import builtin_schemas
    from lnoc_codegen.telemetry import DC_MOTOR_ESTIMATES

    gen = generate(load("dc_motor_thesis"), tmp_path)
    s = frames.schema_for(header.parse(gen.h_file))
    assert s.field("flags").bits == FLAG_BITS
    # the built-in frames are the firmware's: the thesis's estimates under either name, and the
    # shipped dc_motor's five
    assert s.schema_id == dc_motor_schema(name="dc_motor_thesis").schema_id
    gen = generate(load("dc_motor"), tmp_path / "designed")
    d = frames.schema_for(header.parse(gen.h_file))
    assert d.schema_id == dc_motor_schema(DC_MOTOR_ESTIMATES).schema_id
    assert {s.schema_id, d.schema_id} <= {b.schema_id for b in builtin_schemas()}


def test_docs_show_the_same_bits():
    doc = (ROOT / "docs" / "telemetry.md").read_text()
    listed = ", ".join(f"bit{k} {n}" for k, n in enumerate(FLAG_BITS))
    assert listed in doc
    assert f"0x{dc_motor_schema().schema_id:04X}" in doc
