"""Property tests of the streaming decoder: it never raises, never yields a frame that fails
its CRC, and recovers every frame that reaches it intact (its bytes and both delimiters
untouched)."""
from __future__ import annotations

import struct

from hypothesis import HealthCheck, given, settings, strategies as st

from lnoc_codegen.telemetry import StreamDecoder, dc_motor_schema, encode_frame
from lnoc_codegen.telemetry.schema import Field, Schema

SCHEMA = dc_motor_schema()
SMALL = Schema("small", (Field("a", "u8"), Field("b", "i16", "rad", 0.001)))
SETTINGS = settings(max_examples=300, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])

f32 = st.floats(width=32, allow_nan=False)


@st.composite
def frames(draw, schema=SCHEMA):
    raw = {}
    for f in schema.fields:
        if f.ctype == "f32":
            raw[f.name] = draw(f32)
        else:
            fmt = {"u8": "B", "u16": "H", "u32": "I", "i16": "h", "i32": "i"}[f.ctype]
            size = struct.calcsize(fmt)
            raw[f.name] = struct.unpack("<" + fmt, draw(st.binary(min_size=size, max_size=size)))[0]
    seq = draw(st.integers(0, 0xFFFF))
    return seq, raw


def build(items):
    """items: list of ('frame', (seq, raw)) or ('garbage', bytes) -> stream, frame spans."""
    stream, spans = bytearray(), []
    for kind, value in items:
        if kind == "frame":
            enc = encode_frame(SCHEMA, *value)
            spans.append((len(stream), len(stream) + len(enc), value))
            stream += enc
        else:
            stream += value
    return bytes(stream), spans


def decode_all(data, chunk):
    dec = StreamDecoder([SCHEMA, SMALL])
    out = []
    for k in range(0, len(data), chunk):
        out += dec.feed(data[k:k + chunk])
    return dec, out


def intact(stream, spans, touched):
    """Frames whose bytes, trailing delimiter and preceding delimiter (or stream start) are untouched."""
    keep = []
    for start, end, value in spans:
        lo = start - 1 if start else 0
        if end <= len(stream) and not any(p in touched for p in range(lo, end)) \
                and (start == 0 or stream[start - 1] == 0):
            keep.append(value)
    return keep


def is_subsequence(needles, hay):
    it = iter(hay)
    return all(any(n == h for h in it) for n in needles)


def check_all_valid(dec, out, data):
    """Every yielded frame was received intact: its exact encoding -- fields, sequence number and a
    CRC that matches them -- is in the bytes fed.  (Re-encoding alone would not tell: it computes a
    fresh CRC, so a decoder that skipped the CRC check would pass.)"""
    for frame in out:
        raw = {f.name: frame[f.name] for f in SCHEMA.fields}
        enc = encode_frame(SCHEMA, frame["seq"], raw)
        assert enc[:-1] in data, frame
    assert dec.stats.bytes_in == len(data)


def as_value(frame):
    return frame["seq"], {f.name: frame[f.name] for f in SCHEMA.fields}


items = st.lists(st.one_of(st.tuples(st.just("frame"), frames()),
                           st.tuples(st.just("garbage"), st.binary(max_size=80))), max_size=12)


@SETTINGS
@given(st.binary(max_size=2000), st.integers(1, 64))
def test_random_bytes_never_raise(data, chunk):
    dec, out = decode_all(data, chunk)
    check_all_valid(dec, out, data)
    s = dec.stats
    assert s.bytes_in == len(data)
    assert s.garbage_bytes + dec.pending_bytes + sum(len(encode_frame(SCHEMA, *as_value(f))) for f in out) == len(data)


@SETTINGS
@given(items, st.integers(1, 97))
def test_garbage_between_frames(seq_items, chunk):
    stream, spans = build(seq_items)
    dec, out = decode_all(stream, chunk)
    check_all_valid(dec, out, stream)
    got = [as_value(f) for f in out]
    assert is_subsequence(intact(stream, spans, set()), got)


@SETTINGS
@given(st.lists(frames(), min_size=1, max_size=8), st.data())
def test_truncation(fs, data):
    stream, spans = build([("frame", f) for f in fs])
    cut = data.draw(st.integers(0, len(stream)))
    dec, out = decode_all(stream[:cut], data.draw(st.integers(1, 64)))
    got = [as_value(f) for f in out]
    assert got == intact(stream[:cut], spans, set())


@SETTINGS
@given(st.lists(frames(), min_size=1, max_size=8), st.data())
def test_bit_flips(fs, data):
    stream, spans = build([("frame", f) for f in fs])
    flips = data.draw(st.lists(st.tuples(st.integers(0, len(stream) - 1), st.integers(0, 7)), max_size=6))
    corrupted = bytearray(stream)
    for pos, bit in flips:
        corrupted[pos] ^= 1 << bit
    touched = {pos for pos, _ in flips if corrupted[pos] != stream[pos]}
    dec, out = decode_all(bytes(corrupted), data.draw(st.integers(1, 64)))
    check_all_valid(dec, out, bytes(corrupted))
    got = [as_value(f) for f in out]
    want = intact(stream, spans, touched)
    # CRC-16 detects every 1-3 bit error in frames this short; with up to 6 flips a corrupted
    # frame passing is ~2^-16 per frame, which a fixed-seed run does not hit.
    assert got == want


@SETTINGS
@given(st.lists(st.tuples(st.integers(0, 255), st.integers(-32768, 32767), st.integers(0, 0xFFFF)), max_size=20))
def test_second_schema_scaled(values):
    stream = b"".join(encode_frame(SMALL, seq, {"a": a, "b": b}) for a, b, seq in values)
    dec = StreamDecoder([SCHEMA, SMALL])
    out = dec.feed(stream)
    assert [(f["a"], f["b"], f["seq"]) for f in out] == [(a, b * 0.001, seq) for a, b, seq in values]


@SETTINGS
@given(items, st.integers(1, 97), st.booleans())
def test_finish_decodes_the_tail_and_every_byte_is_accounted_for(seq_items, chunk, drop_last_delimiter):
    """At the end of a stream finish() decodes what follows the last delimiter: a frame whose
    delimiter never came is still a frame; anything else is garbage (`truncated`).  Then every
    byte fed is in a frame or in garbage_bytes, none pending."""
    stream, spans = build(seq_items)
    ends_with_frame = bool(spans) and spans[-1][1] == len(stream)
    if drop_last_delimiter and stream.endswith(b"\x00"):
        stream = stream[:-1]
    dec, out = decode_all(stream, chunk)
    tail = dec.finish()
    check_all_valid(dec, out + tail, stream)
    assert dec.pending_bytes == 0 and dec.finish() == []
    used = sum(len(encode_frame(SCHEMA, *as_value(f))) for f in out) + \
        sum(len(encode_frame(SCHEMA, *as_value(f))) - 1 for f in tail)          # no delimiter for the tail
    assert dec.stats.garbage_bytes + used == len(stream)
    if drop_last_delimiter and ends_with_frame and (spans[-1][0] == 0 or stream[spans[-1][0] - 1] == 0):
        assert [as_value(f) for f in tail] == [spans[-1][2]]
