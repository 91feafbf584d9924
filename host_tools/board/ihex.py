"""Intel hex, as avr-objcopy writes it and avrdude reads it: data (00), end (01), extended segment
(02) and linear (04) addresses; start addresses (03, 05) carry no data and are skipped.

Bytes from a file are input: a malformed line, a wrong checksum or two records that give one
address different bytes is refused with the file, the line and the fix."""
from __future__ import annotations

import pathlib

from lnoc_codegen.errors import ModelError


def read(path, field: str = "HEX", overlaps: list | None = None) -> dict[int, int]:
    """{address: byte} of an Intel hex file.  With `overlaps` (a list), an address that two records
    give different bytes is appended to it (the later record's byte kept) instead of refused."""
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="ascii")
    except UnicodeDecodeError:
        raise ModelError(field, f"{path} is not an Intel hex file (not ASCII)",
                         "give the .hex that avr-objcopy -O ihex wrote (lnoc build writes lnoc_fw.hex)") from None
    mem: dict[int, int] = {}
    base, ended = 0, False
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line:
            continue

        def bad(why: str):
            return ModelError(field, f"{path} line {number}: {why}",
                              "give the .hex that avr-objcopy -O ihex wrote (lnoc build writes lnoc_fw.hex)")

        if ended:
            raise bad("data after the end-of-file record")
        if not line.startswith(":") or len(line) < 11 or len(line) % 2 == 0:
            raise bad("not an Intel hex record")
        try:
            rec = bytes.fromhex(line[1:])
        except ValueError:
            raise bad("not hexadecimal") from None
        count, addr, kind, data = rec[0], rec[1] << 8 | rec[2], rec[3], rec[4:-1]
        if len(data) != count:
            raise bad(f"the record says {count} data bytes and has {len(data)}")
        if sum(rec) & 0xFF:
            raise bad("wrong checksum")
        if kind == 0:
            for i, b in enumerate(data):
                a = base + addr + i
                if mem.get(a, b) != b:
                    if overlaps is None:
                        raise bad(f"address 0x{a:04X} given twice, as 0x{mem[a]:02X} and 0x{b:02X}")
                    overlaps.append(a)
                mem[a] = b
        elif kind == 1:
            ended = True
        elif kind in (2, 4):
            if count != 2:
                raise bad("an address record without a 2-byte address")
            base = (data[0] << 8 | data[1]) << (4 if kind == 2 else 16)
        elif kind not in (3, 5):
            raise bad(f"unknown record type {kind:02X}")
    if not ended:
        raise ModelError(field, f"{path} has no end-of-file record (cut short?)",
                         "give the .hex that avr-objcopy -O ihex wrote (lnoc build writes lnoc_fw.hex)")
    return mem


def span(mem: dict[int, int]) -> tuple[int, int]:
    """(lowest address, highest address + 1); (0, 0) for no data."""
    return (min(mem), max(mem) + 1) if mem else (0, 0)


def image(mem: dict[int, int], start: int, size: int, fill: int = 0xFF) -> bytes:
    """The bytes start .. start + size - 1 (erased flash is 0xFF); every address must lie inside."""
    out = bytearray([fill]) * size
    for a, b in mem.items():
        if not start <= a < start + size:
            raise ValueError(f"address 0x{a:04X} outside 0x{start:04X} .. 0x{start + size - 1:04X}")
        out[a - start] = b
    return bytes(out)
