"""The packer built with avr-gcc (avr-libc CRC path) and run in simavr sends the same bytes
as the Python encoder: the firmware's frames decode on the host."""
from __future__ import annotations

import random
import re
import shutil
import struct
import subprocess

import pytest

from lnoc_codegen.telemetry import Field, Schema, StreamDecoder, dc_motor_schema, emit_telemetry, encode_frame

pytestmark = pytest.mark.skipif(not (shutil.which("avr-gcc") and shutil.which("simavr")),
                                reason="avr-gcc and simavr needed")

def all_types_schema() -> Schema:
    return Schema("mixed", (
        Field("a", "u8"), Field("b", "u16"), Field("c", "u32", "ticks"), Field("d", "i16", "rad", 0.001),
        Field("e", "i32", "mm", 0.5), Field("f", "f32", "V"), Field("g", "u8", "bits", bits=("x", "y")),
    ))


MAIN = r"""
#include <avr/io.h>
#include <avr/interrupt.h>
#include <avr/sleep.h>
#include "{p}_telemetry.h"
static void tx(char c) {{ while (!(UCSR0A & (1 << UDRE0))) {{}} UDR0 = (uint8_t)c; }}
int main(void)
{{
    static const char hex[] = "0123456789abcdef";
    static const {p}_telemetry_sample_t samples[] = {{ {samples} }};
    static const uint16_t seqs[] = {{ {seqs} }};
    uint8_t out[{P}_TELEMETRY_FRAME_MAX];
    size_t n, i, k;
    UCSR0B = (1 << TXEN0);
    for (k = 0; k < sizeof seqs / sizeof seqs[0]; ++k) {{
        n = {p}_telemetry_pack(&samples[k], seqs[k], out, sizeof out);
        for (i = 0; i < n; ++i) {{ tx(hex[out[i] >> 4]); tx(hex[out[i] & 15]); }}
        tx('\n');   /* one line per frame: simavr prints the UART line by line */
    }}
    cli();
    sleep_cpu();
    return 0;
}}
"""


def c_literal(ctype, v):
    if ctype == "f32":
        return f"{v!r}f" if v == v else "0.0f"
    return f"{v}" + ("u" if ctype[0] == "u" else "") if v != -2 ** 31 else "(-2147483647 - 1)"


def random_raw(schema, rng):
    raw = {}
    for f in schema.fields:
        if f.ctype == "f32":
            raw[f.name] = struct.unpack("<f", struct.pack("<f", rng.uniform(-1e4, 1e4)))[0]
        else:
            bits = int(f.ctype[1:])
            lo, hi = (0, 2 ** bits - 1) if f.ctype[0] == "u" else (-2 ** (bits - 1), 2 ** (bits - 1) - 1)
            raw[f.name] = rng.choice([lo, hi, 0, rng.randint(lo, hi)])
    return raw


@pytest.mark.parametrize("flags", [(), ("-DLNOC_TELEMETRY_PORTABLE_LAYOUT", "-DLNOC_TELEMETRY_PORTABLE_CRC")],
                         ids=["memcpy+avr-libc-crc", "portable"])
@pytest.mark.parametrize("schema", [dc_motor_schema(), all_types_schema()], ids=lambda s: s.name)
def test_avr_packer_in_simavr_matches_python(schema, flags, tmp_path):
    rng = random.Random(99)
    raws = [random_raw(schema, rng) for _ in range(6)]
    seqs = [rng.randint(0, 0xFFFF) for _ in raws]
    p = schema.name
    emit_telemetry(schema, tmp_path, period_s=None)
    samples = ", ".join("{" + ", ".join(c_literal(f.ctype, r[f.name]) for f in schema.fields) + "}" for r in raws)
    (tmp_path / "main.c").write_text(MAIN.format(p=p, P=p.upper(), samples=samples,
                                                 seqs=", ".join(map(str, seqs))))
    elf = tmp_path / "t.elf"
    subprocess.run(["avr-gcc", "-mmcu=atmega328p", "-Os", "-std=c99", "-Wall", "-Wextra", "-Werror", *flags, "-o", str(elf),
                    str(tmp_path / "main.c"), str(tmp_path / f"{p}_telemetry.c")], check=True, capture_output=True)
    run = subprocess.run(["simavr", "-m", "atmega328p", "-f", "16000000", str(elf)], capture_output=True, text=True,
                         timeout=30)
    found = re.findall(r"[0-9a-f]{20,}", run.stdout + run.stderr)
    assert len(found) == len(raws), run.stdout + run.stderr
    avr = b"".join(bytes.fromhex(x) for x in found)
    assert avr == b"".join(encode_frame(schema, s, r) for s, r in zip(seqs, raws))
    frames = StreamDecoder(schema).feed(avr)
    assert [f["seq"] for f in frames] == seqs
