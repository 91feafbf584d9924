"""firmware/wire.c (the COBS, CRC and parameter-frame code every received byte reaches) compiled
for the host and called through ctypes, differentially against the Python side: the decoder the
logger uses (lnoc_codegen/telemetry/cobs.py), the frames `lnoc tune` sends (host_tools/tune.py)
and docs/tuning.md's checks written out again here.  Every buffer handed to the C has guard bytes
behind it that must come back untouched."""
from __future__ import annotations

import ctypes
import struct

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from host_tools.fuzz.build import build_shared
from host_tools.tune import encode_param_frame
from lnoc_codegen.telemetry import cobs
from lnoc_codegen.telemetry.crc import crc16_ccitt_false

REASONS = ("crc", "frame", "schema", "field", "value", "overflow")   # firmware/wire.h PARAM_REJ_*, in order
OK, COBS_BAD, GUARD = 0xFF, 0xFF, 0xCC
SCHEMA_ID = 0xBEEF
SETTINGS = settings(max_examples=400, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
u8p = ctypes.POINTER(ctypes.c_uint8)


@pytest.fixture(scope="module")
def wire(tmp_path_factory):
    lib = ctypes.CDLL(str(build_shared(tmp_path_factory.mktemp("wire"))))
    lib.wire_cobs_decode.argtypes = [u8p, ctypes.c_uint8]
    lib.wire_cobs_decode.restype = ctypes.c_uint8
    lib.wire_cobs_encode.argtypes = [u8p, ctypes.c_uint8, u8p]
    lib.wire_cobs_encode.restype = ctypes.c_uint8
    lib.wire_crc16.argtypes = [u8p, ctypes.c_uint8]
    lib.wire_crc16.restype = ctypes.c_uint16
    lib.wire_param_take.argtypes = [u8p, ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint8, u8p, u8p]
    lib.wire_param_take.restype = ctypes.c_uint8
    return lib


def guarded(data: bytes, room: int | None = None):
    """A ctypes buffer holding data (room bytes, default len(data)) followed by 16 guard bytes."""
    room = len(data) if room is None else room
    buf = (ctypes.c_uint8 * (room + 16))(*(list(data) + [0] * (room - len(data)) + [GUARD] * 16))
    return buf, room


def guards_intact(buf, room: int) -> bool:
    return bytes(buf[room:room + 16]) == bytes([GUARD]) * 16


def c_decode(lib, data: bytes):
    buf, room = guarded(data)
    n = lib.wire_cobs_decode(buf, len(data))
    assert guards_intact(buf, room)
    return None if n == COBS_BAD else bytes(buf[:n])


def py_decode(data: bytes):
    try:
        return cobs.decode(data)
    except cobs.CobsError:
        return None


def c_take(lib, wire_bytes: bytes, n_tunables: int, schema: int = SCHEMA_ID):
    """(reason or "ok", the values buffer, request id) for the frame's bytes before the delimiter."""
    frame, room = guarded(wire_bytes)
    values, vroom = guarded(b"\xA5" * 4 * n_tunables)
    request = ctypes.c_uint8(0x5A)
    v = lib.wire_param_take(frame, len(wire_bytes), schema, n_tunables, values, ctypes.byref(request))
    assert guards_intact(frame, room) and guards_intact(values, vroom)
    return ("ok" if v == OK else REASONS[v]), bytes(values[:vroom]), request.value


def reference_verdict(wire_bytes: bytes, n_tunables: int, schema: int = SCHEMA_ID) -> str:
    """docs/tuning.md's checks, in the firmware's order."""
    body = py_decode(wire_bytes)
    if body is None or len(body) < 8:
        return "frame"
    if int.from_bytes(body[-2:], "little") != crc16_ccitt_false(body[:-2]):
        return "crc"
    count = body[5]
    if body[0] != 1 or body[3] != 0x50 or count == 0 or count > n_tunables or len(body) != 8 + 5 * count:
        return "frame"
    if int.from_bytes(body[1:3], "little") != schema:
        return "schema"
    if any(body[6 + 5 * k] >= n_tunables for k in range(count)):
        return "field"
    return "ok"


def framed(body_without_crc: bytes) -> bytes:
    """COBS of body + its CRC, no delimiter."""
    crc = crc16_ccitt_false(body_without_crc)
    return cobs.encode(body_without_crc + struct.pack("<H", crc))


# -- COBS and CRC ---------------------------------------------------------------------------------

@SETTINGS
@given(st.binary(max_size=255))
def test_cobs_decode_agrees_with_the_python_decoder_on_any_bytes(wire, data):
    assert c_decode(wire, data) == py_decode(data)


def test_a_code_byte_near_255_is_refused_without_writing_past_the_frame(wire):
    # the old 8-bit bound: in + code - 1 wrapped to a small number for code 0xFE at offset 2, and
    # the decode copied 253 bytes past a 20-byte frame
    for code in range(0xF0, 0x100):
        for at in range(0, 19):
            data = bytes([1] * at + [code] + [0x11] * (19 - at))
            assert c_decode(wire, data) is None is py_decode(data), (code, at)


@SETTINGS
@given(st.binary(max_size=253))
def test_cobs_encode_is_the_python_encoder_and_decodes_back(wire, data):
    src, _ = guarded(data)
    dst, room = guarded(b"", len(data) + 2)
    n = wire.wire_cobs_encode(src, len(data), dst)
    assert guards_intact(dst, room)
    assert n == len(data) + 2 and bytes(dst[:n]) == cobs.encode(data) + b"\x00"
    assert c_decode(wire, bytes(dst[:n - 1])) == data


def test_cobs_encode_refuses_a_payload_past_253_bytes_and_writes_nothing(wire):
    src, _ = guarded(b"\x01" * 254)
    dst, room = guarded(b"", 0)
    assert wire.wire_cobs_encode(src, 254, dst) == 0 and guards_intact(dst, room)


@SETTINGS
@given(st.binary(max_size=255))
def test_crc_is_the_python_crc(wire, data):
    buf, _ = guarded(data)
    assert wire.wire_crc16(buf, len(data)) == crc16_ccitt_false(data)


# -- the parameter frame --------------------------------------------------------------------------

@SETTINGS
@given(st.integers(1, 48).flatmap(lambda n: st.tuples(
    st.just(n), st.dictionaries(st.integers(0, n - 1), st.floats(width=32, allow_nan=False), min_size=1,
                                max_size=n), st.integers(0, 255))))
def test_the_frames_lnoc_tune_sends_are_taken_with_exactly_their_values(wire, case):
    n, values, request = case
    frame = encode_param_frame(SCHEMA_ID, request, values)
    assert frame[-1] == 0 and 0 not in frame[:-1]
    verdict, got, req = c_take(wire, frame[:-1], n)
    assert verdict == "ok" and req == request
    want = bytearray(b"\xA5" * 4 * n)
    for i, v in values.items():
        want[4 * i:4 * i + 4] = struct.pack("<f", v)
    assert got == bytes(want)


def test_a_field_id_equal_to_the_number_of_tunables_is_refused_and_nothing_written(wire):
    for n in (1, 2, 5, 48):
        frame = framed(bytes([1, SCHEMA_ID & 0xFF, SCHEMA_ID >> 8, 0x50, 3, 1, n]) + struct.pack("<f", 1.5))
        verdict, values, req = c_take(wire, frame, n)
        assert (verdict, values, req) == ("field", b"\xA5" * 4 * n, 0x5A), n
        # and a good id beside the bad one does not get written either (all or nothing)
        frame = framed(bytes([1, SCHEMA_ID & 0xFF, SCHEMA_ID >> 8, 0x50, 3, 2, 0]) + struct.pack("<f", 1.5)
                       + bytes([n]) + struct.pack("<f", 2.5)) if n > 1 else frame
        assert c_take(wire, frame, n)[:2] == ("field", b"\xA5" * 4 * n)


def test_a_crc_whose_low_byte_is_right_and_high_byte_wrong_is_refused(wire):
    good = cobs.decode(encode_param_frame(SCHEMA_ID, 9, {0: 0.02})[:-1])
    for flip in (0x01, 0x80, 0xFF):
        bad = good[:-1] + bytes([good[-1] ^ flip])
        assert c_take(wire, cobs.encode(bad), 2)[0] == "crc"
        bad = good[:-2] + bytes([good[-2] ^ flip]) + good[-1:]
        assert c_take(wire, cobs.encode(bad), 2)[0] == "crc"
    assert c_take(wire, cobs.encode(good), 2)[0] == "ok"


@st.composite
def damaged_frames(draw):
    """A frame lnoc tune would send, then bytes changed, cut or added; the CRC made right again
    (or not), so that the checks behind it are reached too."""
    n = draw(st.integers(1, 48))
    values = draw(st.dictionaries(st.integers(0, n + 2), st.floats(width=32), min_size=1, max_size=n + 1))
    body = bytearray(cobs.decode(encode_param_frame(SCHEMA_ID, draw(st.integers(0, 255)), values)[:-1])[:-2])
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["set", "cut", "add"]))
        at = draw(st.integers(0, max(len(body) - 1, 0)))
        if kind == "set" and body:
            body[at] = draw(st.integers(0, 255))
        elif kind == "cut" and body:
            del body[at]
        else:
            body.insert(at, draw(st.integers(0, 255)))
    data = bytes(body) + struct.pack("<H", crc16_ccitt_false(bytes(body)))
    if draw(st.booleans()):
        data = data[:-1] + bytes([data[-1] ^ draw(st.integers(1, 255))])
    return n, cobs.encode(data)[:255]


@SETTINGS
@given(damaged_frames())
def test_every_damaged_frame_gets_the_reference_verdict_and_a_refused_one_writes_nothing(wire, case):
    n, frame = case
    verdict, values, req = c_take(wire, frame, n)
    assert verdict == reference_verdict(frame, n)
    if verdict != "ok":
        assert values == b"\xA5" * 4 * n and req == 0x5A
