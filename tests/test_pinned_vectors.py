"""Fixed, hand-written vectors that pin the telemetry wire format, the sequence-number rules and
the report's measures.  Nothing expected here is re-derived from the code under test: the frame,
COBS and CRC bytes were worked out by hand (and cross-checked once with an independent bitwise
CRC and the stdlib's binascii.crc_hqx), the J values from the definition (3.3) / the integral.

Each test names, in a `mutation:` comment, a one-line change of the guarded code it was shown to
fail on.
"""
from __future__ import annotations

import binascii
import math

import numpy as np
import pytest

from host_tools.report import load_run, measures, performance_index
from lnoc_codegen.telemetry import Field, Schema, StreamDecoder, encode_frame, pack_payload
from lnoc_codegen.telemetry.cobs import decode as cobs_decode, encode as cobs_encode
from lnoc_codegen.telemetry.crc import crc16_ccitt_false
from lnoc_codegen.telemetry.decoder import classify_step

# --------------------------------------------------------------------------------------------
# 1. telemetry frame, CRC, COBS
# --------------------------------------------------------------------------------------------

PIN = Schema("pin", (Field("a", "u8"), Field("b", "i16", unit="V", scale=0.01), Field("c", "f32", unit="A")))

# schema_id = first two bytes (little-endian) of SHA-256("a:u8:1:1.0:;b:i16:V:0.01:;c:f32:A:1.0:")
PIN_ID = 0x71D2

# seq = 0x0100, a = 200, b = raw -1234 (-12.34 V), c = 1.5 A:
#   01        version
#   d2 71     schema id 0x71D2, LE
#   00 01     seq 0x0100, LE            (a zero byte in the header)
#   c8        a = 200
#   2e fb     b = -1234 = 0xFB2E, LE
#   00 00 c0 3f   c = 1.5f = 0x3FC00000, LE   (two zero bytes)
#   38 1a     CRC-16/CCITT-FALSE of the 12 bytes above = 0x1A38, LE
PAYLOAD_HEX = "01d27100" "01c82efb" "0000c03f" "381a"
# COBS: blocks [01 d2 71] 00 [01 c8 2e fb] 00 [] 00 [c0 3f 38 1a] -> codes 04, 05, 01, 05; then 0x00
WIRE_HEX = "0401d271" "0501c82efb" "01" "05c03f381a" "00"


def _crc_bitwise(data: bytes, crc: int = 0xFFFF) -> int:
    """Independent reference: MSB-first, poly 0x1021, init 0xFFFF, no reflection, no final xor."""
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc16_ccitt_false_check_value_and_frame_crc():
    # mutation: crc.py `crc: int = 0xFFFF` -> `crc: int = 0x0000` (XMODEM, check 0x31C3) fails here;
    # mutation: crc.py poly `^ 0x1021` -> `^ 0x8005` fails here.
    assert crc16_ccitt_false(b"123456789") == 0x29B1                 # the catalogue check value
    assert crc16_ccitt_false(b"") == 0xFFFF                          # init, no final xor
    body = bytes.fromhex(PAYLOAD_HEX)[:-2]
    assert crc16_ccitt_false(body) == 0x1A38
    # the independent references agree on the same literals
    assert _crc_bitwise(b"123456789") == 0x29B1 == binascii.crc_hqx(b"123456789", 0xFFFF)
    assert _crc_bitwise(body) == 0x1A38 == binascii.crc_hqx(body, 0xFFFF)


def test_frame_packs_to_the_literal_bytes():
    # mutation: schema.py struct_format `"<"` -> `">"` (big-endian fields) fails here;
    # mutation: schema.py pack_payload `struct.pack("<H", crc...)` -> `">H"` fails here.
    assert PIN.schema_id == PIN_ID
    assert PIN.payload_len == 14 and PIN.wire_len == 14 + 1 + 0 + 1
    raw = {"a": 200, "b": -1234, "c": 1.5}
    assert pack_payload(PIN, 0x0100, raw).hex() == PAYLOAD_HEX
    assert encode_frame(PIN, 0x0100, raw).hex() == WIRE_HEX


def test_decoder_decodes_the_literal_frame():
    # mutation: decoder.py `frame[name] = value * scale ...` -> `value / scale ...` fails here (b);
    # mutation: cobs.py decode `if code != 0xFF and i < n:` -> `if code != 0xFF:` (a trailing zero
    # appended) fails here (the payload comes out one byte too long, the CRC no longer matches: no frame).
    dec = StreamDecoder(PIN)
    frames = dec.feed(bytes.fromhex(WIRE_HEX))
    assert len(frames) == 1
    f = frames[0]
    assert f["seq"] == 256 and f["a"] == 200 and isinstance(f["a"], int)
    assert f["b"] == pytest.approx(-12.34, rel=1e-12)
    assert f["c"] == 1.5
    assert dec.stats.frames == 1 and dec.stats.garbage_bytes == 0 and dec.stats.crc_errors == 0
    # one flipped bit in the CRC's low byte (0x38 -> 0x39): a CRC error, no frame (after a leading
    # delimiter: a bad segment before the first 0x00 would count only as sync garbage)
    bad = bytearray.fromhex(WIRE_HEX)
    bad[-3] ^= 0x01
    dec2 = StreamDecoder(PIN)
    assert dec2.feed(b"\x00" + bytes(bad)) == [] and dec2.stats.crc_errors == 1


# Hand-worked COBS vectors with zero bytes (the Cheshire & Baker / Wikipedia examples)
COBS_ZERO_VECTORS = [
    ("00", "0101"),
    ("0000", "010101"),
    ("112200 33".replace(" ", ""), "0311220233"),
    ("11000000", "0211010101"),
    ("11223344", "0511223344"),
]


@pytest.mark.parametrize("raw_hex, enc_hex", COBS_ZERO_VECTORS)
def test_cobs_vectors_with_zero_bytes(raw_hex, enc_hex):
    # mutation: cobs.py encode `out[code_pos] = code` (the one inside `if byte == 0:`) -> `out[code_pos] = code + 1`
    # fails here; mutation: cobs.py decode `if code != 0xFF and i < n:` -> `if code != 0xFF:` fails here.
    raw, enc = bytes.fromhex(raw_hex), bytes.fromhex(enc_hex)
    assert cobs_encode(raw) == enc
    assert cobs_decode(enc) == raw


def test_cobs_254_byte_run():
    # 254 non-zero bytes 01..FE: one full block, code 0xFF, with no implied zero after it.  This encoder
    # (the reference code of the paper) then closes with an empty block 0x01, so 256 bytes
    # = max_encoded_len(254); the minimal form without the trailing 0x01 (Wikipedia's) decodes the same.
    # mutation: cobs.py encode `if code == 0xFF:` -> `if code == 0xFE:` fails here;
    # mutation: cobs.py decode `if code != 0xFF and i < n:` -> `if i < n:` fails here.
    run = bytes(range(1, 255))
    assert len(run) == 254
    assert cobs_encode(run) == b"\xff" + run + b"\x01"
    assert cobs_decode(b"\xff" + run + b"\x01") == run
    assert cobs_decode(b"\xff" + run) == run
    # 255 bytes 01..FF: FF <01..FE> 02 FF
    assert cobs_encode(bytes(range(1, 256))) == b"\xff" + run + b"\x02\xff"
    assert cobs_decode(b"\xff" + run + b"\x02\xff") == bytes(range(1, 256))
    # 00 01..FE: 01 FF <01..FE> 01
    assert cobs_encode(b"\x00" + run) == b"\x01\xff" + run + b"\x01"
    assert cobs_decode(b"\x01\xff" + run) == b"\x00" + run


# --------------------------------------------------------------------------------------------
# 2. sequence numbers
# --------------------------------------------------------------------------------------------

def _stats(seqs):
    dec = StreamDecoder(PIN)
    wire = b"".join(encode_frame(PIN, s, {"a": 1, "b": 2, "c": 3.0}) for s in seqs)
    frames = dec.feed(wire)
    assert [f["seq"] for f in frames] == list(seqs)
    st = dec.stats
    return st.dropped_frames, st.seq_gaps, st.seq_resets, st.segments


# (seqs, (dropped_frames, seq_gaps, seq_resets, segments)), worked out from the rules in the
# classify_step docstring: d = (seq - last) mod 2**16; d == 1 next; seq < last and d > 4096, or
# d >= 0x8000: restart; else a gap of d - 1.
SEQ_CASES = [
    ((1, 3), (1, 1, 0, 1)),                        # one frame (2) missing
    ((1, 2, 3), (0, 0, 0, 1)),
    ((0xFFFE, 0xFFFF, 0x0000, 0x0001), (0, 0, 0, 1)),   # the 16-bit wrap: not a drop, not a restart
    ((0xFFFF, 0x0001), (1, 1, 0, 1)),              # a gap across the wrap: 0x0000 missing
    ((0x7FFF, 0x8000), (0, 0, 0, 1)),              # numerically adjacent: just the next frame
    ((0x0000, 0x7FFF), (0x7FFE, 1, 0, 1)),         # forward d = 0x7FFF: still a gap, 32766 lost
    ((0x0000, 0x8000), (0, 0, 1, 2)),              # forward d = 0x8000 = RESET_GAP: a restart
    ((0x0001, 0x8001), (0, 0, 1, 2)),              # the same d at another offset
    ((0x8000, 0x0000), (0, 0, 1, 2)),              # back by 0x8000: a restart
    ((0x7FFF, 0x0000), (0, 0, 1, 2)),              # back by 0x7FFF (d = 0x8001): a restart
    ((0x0005, 0x0003), (0, 0, 1, 2)),              # back by 2: a restart, never 65533 lost frames
    ((0xFFFF, 0x0FFF), (4095, 1, 0, 1)),           # across the wrap d = 4096: a gap (4095 lost)
    ((0xFFFF, 0x1000), (0, 0, 1, 2)),              # across the wrap d = 4097: a restart
    ((0xC000, 0x3FFF), (0, 0, 1, 2)),              # across the wrap d = 0x7FFF > 4096: a restart
]


@pytest.mark.parametrize("seqs, expect", SEQ_CASES, ids=[" ".join(f"{s:04X}" for s in c[0]) for c in SEQ_CASES])
def test_sequence_numbers_drops_wraps_and_restarts(seqs, expect):
    # mutation: decoder.py classify_step `return ("next", 0) if d == 1 else ("gap", d - 1)` -> `("gap", d)`
    #   fails (1, 3) and others;
    # mutation: `d = (seq - last_seq) % SEQ_MOD` -> `d = seq - last_seq` fails the wrap cases;
    # mutation: `or d >= RESET_GAP` -> `or d > RESET_GAP` fails (0, 0x8000) and (1, 0x8001);
    # mutation: `d > MAX_WRAP_GAP` -> `d >= MAX_WRAP_GAP` fails (0xFFFF, 0x0FFF).
    assert _stats(seqs) == expect


def test_classify_step_at_the_boundaries():
    # the same rules straight from classify_step (the report's find_segments uses it too)
    assert classify_step(0xFFFF, 0x0000) == ("next", 0)
    assert classify_step(0x7FFF, 0x8000) == ("next", 0)
    assert classify_step(0x0000, 0x7FFF) == ("gap", 0x7FFE)
    assert classify_step(0x0000, 0x8000) == ("restart", 0)
    assert classify_step(0x8000, 0x0000) == ("restart", 0)
    assert classify_step(0xFFFF, 0x0FFF) == ("gap", 4095)
    assert classify_step(0xFFFF, 0x1000) == ("restart", 0)
    assert classify_step(0x1234, 0x1234) == ("duplicate", 0)


# --------------------------------------------------------------------------------------------
# 3. report: non-finite samples, J(t) on a non-uniform grid
# --------------------------------------------------------------------------------------------

# e = y_d - y = [0.5, -0.25, nan, 1.0, nan, -0.5] on t = 0, 1, 3, 4, 7, 9 ms (non-uniform)
NAN_CSV = """t [s],seq [1],y [rad],y_d [rad]
0.0,0,0.5,1.0
0.001,1,1.25,1.0
0.003,2,nan,1.0
0.004,3,0.0,1.0
0.007,4,0.25,nan
0.009,5,1.5,1.0
"""


def test_report_nan_rows_are_counted_and_left_out(tmp_path):
    # mutation: measures.py _error_measures `ef = e[np.isfinite(e)]` -> `ef = e` fails (the means become nan);
    # mutation: measures.py `"nonfinite_samples": int((~finite).sum())` -> `int(finite.sum())` fails.
    p = tmp_path / "nan.csv"
    p.write_text(NAN_CSV)
    m = measures(load_run(p), T=0.0035, Q=1000.0)
    assert m["samples"] == 6 and m["nonfinite_samples"] == 2
    assert m["log_dropped_frames"] == 0 and m["segments"] == 1
    # over the finite e = 0.5, -0.25, 1.0, -0.5
    assert m["mean_error"] == pytest.approx(0.1875, abs=1e-15)        # 0.75 / 4
    assert m["mean_abs_error"] == pytest.approx(0.5625, abs=1e-15)    # 2.25 / 4
    assert m["max_abs_error"] == 1.0 and m["min_abs_error"] == 0.25
    assert m["std_error"] == pytest.approx(math.sqrt(0.35546875), abs=1e-15)   # 1.421875 / 4, ddof 0
    assert m["rms_error"] == pytest.approx(0.625, abs=1e-15)          # sqrt(1.5625 / 4)
    # J (3.3) over the finite rows only, t = 0, 1, 4, 9 ms: widths 1, 3 (spans the nan row), 5 ms and
    # the median 3 ms for the last; T = 3.5 ms, Q = 1000:
    #   J(0)  = 1000 (0.25*0.001 + 0.0625*0.0025)                = 0.40625
    #   J(1)  = 1000 (0.0625*0.003 + 1*0.0005)                   = 0.6875
    #   J(4)  = 1000 (1*0.0035)                                  = 3.5
    #   J(9)  = 1000 (0.25*min(0.003, 0.0035))                   = 0.75
    # mutation: measures.py performance_index_segments `idx = np.arange(sl.start, sl.stop)[finite[sl]]`
    #   -> `idx = np.arange(sl.start, sl.stop)` fails (J over nan rows: nan means).
    assert m["J_mean"] == pytest.approx((0.40625 + 0.6875 + 3.5 + 0.75) / 4, rel=1e-12)
    assert m["J_max"] == pytest.approx(3.5, rel=1e-12)
    assert m["J_final"] == pytest.approx(0.75, rel=1e-12)


# A non-uniform grid: steps of 1, 3, 2 ms repeated 20 times, t = 0 .. 0.120 s (61 samples); the median
# step is 2 ms, the largest h_max = 3 ms.  T = 12.5 ms is not a multiple of 1 ms, so the window ends
# inside a step for every sample.
STEPS = np.array([0.001, 0.003, 0.002] * 20)
GRID = np.concatenate([[0.0], np.cumsum(STEPS)])
T_WIN, Q = 0.0125, 1000.0


def test_J_of_a_constant_error_is_Q_T_except_at_the_end():
    # e = 1: every window [t_k, t_k + T) lies inside the log (t_k + T <= t_last + median step = 0.122)
    # for t_k <= 0.109, and there J = Q T = 12.5 exactly up to rounding (tolerance 1e-9, roundoff of
    # ~60 cumulative sums of 1e-3 terms is ~1e-14).  At the end the window is cut at t_last plus the
    # median step 2 ms: t_k = 0.112, 0.114, 0.115, 0.118, 0.120 -> Q (0.120 - t_k + 0.002) = 10, 8, 7, 4, 2.
    # mutation: measures.py performance_index `part = Q * e[j] ** 2 * np.minimum(dt[j], t + T - t[j])`
    #   -> `part = Q * e[j] ** 2 * dt[j]` fails (J > Q T);
    # mutation: `last = float(np.median(dt)) if n > 1 else T` -> `last = T` fails (the end values).
    J = performance_index(GRID, np.ones_like(GRID), T=T_WIN, Q=Q)
    assert len(J) == 61
    interior = GRID <= 0.109 + 1e-9
    assert interior.sum() == 56
    np.testing.assert_allclose(J[interior], 12.5, rtol=0, atol=1e-9)
    np.testing.assert_allclose(GRID[~interior], [0.112, 0.114, 0.115, 0.118, 0.120], atol=1e-12)
    np.testing.assert_allclose(J[~interior], [10.0, 8.0, 7.0, 4.0, 2.0], rtol=0, atol=1e-9)


def test_J_of_e_equal_t_against_the_integral():
    # e(t) = t: J(t) -> Q int_t^{t+T} s^2 ds = Q ((t+T)^3 - t^3) / 3.  J is the left-rectangle sum of
    # the increasing e^2 with per-sample widths, so on each step [t_j, t_j + h_j] it undercounts by at
    # most h_j (e^2(t_j + h_j) - e^2(t_j)); these telescope, so
    #     0 <= exact - J(t) <= Q h_max ((t+T)^2 - t^2),   h_max = 3 ms,
    # for every window inside the log (t_k + T <= t_last).  Slack 1e-12 for rounding.
    # mutation: measures.py performance_index `w = Q * e * e * dt` -> `w = Q * e * dt` fails;
    # mutation: `part = ... np.minimum(dt[j], t + T - t[j])` -> `... dt[j]` fails (J > exact).
    e = GRID.copy()
    J = performance_index(GRID, e, T=T_WIN, Q=Q)
    inside = GRID + T_WIN <= GRID[-1]
    t = GRID[inside]
    exact = Q * ((t + T_WIN) ** 3 - t ** 3) / 3
    tol = Q * 0.003 * ((t + T_WIN) ** 2 - t ** 2)
    under = exact - J[inside]
    assert np.all(under >= -1e-12), under.min()
    assert np.all(under <= tol + 1e-12), (under - tol).max()
    # and the bound is not vacuous: on the last window the error is under 20 % of the value
    assert tol[-1] < 0.2 * exact[-1]
