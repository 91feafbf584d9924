"""A streaming decoder: feed it byte chunks of any size, get decoded frames back.

It never raises on its input.  Every byte fed ends up either in an accepted frame or in
`garbage_bytes`; every rejected segment (bytes between two 0x00 delimiters) is counted
under exactly one reason, checked in this order: cobs_errors, bad_length (too short or
longer than any known frame), crc_errors, bad_version, unknown_schema, then bad_length
again when the length does not match the schema the id names.  The segment before the
first delimiter is usually the tail of a frame the logger joined half-way: if it does not
decode it counts only as garbage (`sync_bytes`), not as an error.
"""
from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, asdict

from lnoc_codegen.telemetry.cobs import CobsError, decode as cobs_decode, max_encoded_len
from lnoc_codegen.telemetry.crc import crc16_ccitt_false
from lnoc_codegen.telemetry.schema import CRC_LEN, HEADER_LEN, Schema


@dataclass
class DecoderStats:
    bytes_in: int = 0
    frames: int = 0
    garbage_bytes: int = 0
    sync_bytes: int = 0
    cobs_errors: int = 0
    crc_errors: int = 0
    bad_version: int = 0
    unknown_schema: int = 0
    bad_length: int = 0
    dropped_frames: int = 0     # frames missing according to sequence gaps
    seq_gaps: int = 0           # number of gaps
    duplicates: int = 0
    seq_resets: int = 0         # large backward jumps: the device restarted

    def as_dict(self) -> dict:
        return asdict(self)


class StreamDecoder:
    """Decode COBS/CRC telemetry frames of the given schemas from a byte stream."""

    RESET_GAP = 0x8000          # a forward jump of this much or more is a restart, not loss

    def __init__(self, schemas: Schema | Iterable[Schema]):
        schemas = [schemas] if isinstance(schemas, Schema) else list(schemas)
        self.schemas = {s.schema_id: s for s in schemas}
        self.versions = {s.version for s in schemas}
        self.max_segment = max(max_encoded_len(s.payload_len) for s in schemas)
        self.stats = DecoderStats()
        self.messages: list[str] = []       # distinct human-readable problems, first occurrence only
        self._buf = bytearray()
        self._overflow = 0                  # bytes dropped from an over-long segment
        self._synced = False
        self._last_seq: int | None = None

    # ------------------------------------------------------------------
    def feed(self, chunk: bytes) -> list[dict]:
        """Decode what `chunk` completes; returns the frames (dicts of field -> scaled value)."""
        return list(self.iter_feed(chunk))

    def iter_feed(self, chunk: bytes) -> Iterator[dict]:
        try:
            data = memoryview(chunk).tobytes()    # bytes-like only: bytes(5) would be five zeros
        except TypeError:                         # never raise on input, whatever it is
            return
        self.stats.bytes_in += len(data)
        start = 0
        while True:
            zero = data.find(b"\x00", start)
            if zero < 0:
                self._append(data[start:])
                return
            self._append(data[start:zero])
            segment, overflow = bytes(self._buf), self._overflow
            self._buf.clear()
            self._overflow = 0
            frame = self._segment(segment, overflow)
            if frame is not None:
                yield frame
            start = zero + 1

    @property
    def pending_bytes(self) -> int:
        return len(self._buf) + self._overflow

    # ------------------------------------------------------------------
    def _append(self, part: bytes) -> None:
        room = self.max_segment + 1 - len(self._buf)
        if len(part) > room:
            self._buf += part[:max(room, 0)]
            self._overflow += len(part) - max(room, 0)
        else:
            self._buf += part

    def _reject(self, size: int, reason: str | None, first: bool) -> None:
        self.stats.garbage_bytes += size
        if first:
            self.stats.sync_bytes += size
        elif reason is not None:
            setattr(self.stats, reason, getattr(self.stats, reason) + 1)

    def _note(self, text: str) -> None:
        if text not in self.messages:
            self.messages.append(text)

    def _segment(self, seg: bytes, overflow: int) -> dict | None:
        first, self._synced = not self._synced, True
        size = len(seg) + overflow + 1          # + the delimiter
        if not seg and not overflow:
            self._reject(size, None, first)     # idle delimiter: garbage, not an error
            return None
        if overflow or len(seg) > self.max_segment:
            self._reject(size, "bad_length", first)
            return None
        try:
            payload = cobs_decode(seg)
        except CobsError:
            self._reject(size, "cobs_errors", first)
            return None
        if len(payload) < HEADER_LEN + CRC_LEN:
            self._reject(size, "bad_length", first)
            return None
        if crc16_ccitt_false(payload[:-CRC_LEN]) != int.from_bytes(payload[-CRC_LEN:], "little"):
            self._reject(size, "crc_errors", first)
            return None
        version, schema_id, seq = struct.unpack_from("<BHH", payload)
        schema = self.schemas.get(schema_id)
        if version not in self.versions:
            self._note(f"frame with protocol version {version} refused: this decoder knows version(s) "
                       f"{sorted(self.versions)}; update lnoc or the firmware")
            self._reject(size, "bad_version", first)
            return None
        if schema is None or schema.version != version:
            known = ", ".join(f"{s.name} 0x{i:04X}" for i, s in self.schemas.items())
            self._note(f"frame with schema id 0x{schema_id:04X} refused: known schema(s) {known}; pass the "
                       f"<prefix>_telemetry.json generated with this firmware (--schema)")
            self._reject(size, "unknown_schema", first)
            return None
        if len(payload) != schema.payload_len:
            self._reject(size, "bad_length", first)
            return None
        raw = struct.unpack_from(schema.struct_format, payload, HEADER_LEN)
        self.stats.frames += 1
        self._track_seq(seq)
        frame = {"seq": seq}
        for f, value in zip(schema.fields, raw):
            frame[f.name] = value * f.scale if f.scale != 1.0 else value
        return frame

    def _track_seq(self, seq: int) -> None:
        last, self._last_seq = self._last_seq, seq
        if last is None:
            return
        gap = (seq - last - 1) & 0xFFFF
        if gap == 0xFFFF:
            self.stats.duplicates += 1
        elif gap >= self.RESET_GAP:
            self.stats.seq_resets += 1
        elif gap:
            self.stats.seq_gaps += 1
            self.stats.dropped_frames += gap
