"""Consistent Overhead Byte Stuffing (Cheshire & Baker 1999), 0x00 as the frame delimiter.

The encoded form of n bytes contains no 0x00 and is at most n + 1 + n // 254 bytes long.
"""
from __future__ import annotations


class CobsError(ValueError):
    """The bytes between two delimiters are not a valid COBS encoding."""


def max_encoded_len(n: int) -> int:
    """Worst-case length of the COBS encoding of n bytes, delimiter not included."""
    return n + 1 + n // 254


def encode(data: bytes) -> bytes:
    """COBS-encode `data` (no delimiter appended)."""
    out = bytearray([0])
    code_pos, code = 0, 1
    for byte in data:
        if byte == 0:
            out[code_pos] = code
            code_pos, code = len(out), 1
            out.append(0)
            continue
        out.append(byte)
        code += 1
        if code == 0xFF:
            out[code_pos] = code
            code_pos, code = len(out), 1
            out.append(0)
    out[code_pos] = code
    return bytes(out)


def decode(data: bytes) -> bytes:
    """Inverse of `encode`; raises CobsError on a zero byte or a code running past the end."""
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise CobsError(f"zero byte at offset {i}")
        end = i + code
        if end > n:
            raise CobsError(f"code {code} at offset {i} runs past the end ({n} bytes)")
        block = data[i + 1:end]
        if 0 in block:
            raise CobsError(f"zero byte inside the block at offset {i}")
        out += block
        i = end
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
