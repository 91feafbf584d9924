"""Decoder of the firmware's telemetry frames (layout: docs/firmware.md)."""
from __future__ import annotations

import dataclasses
import struct

import numpy as np

SYNC = b"\xA5\x5A"
FLAG_NAMES = {0: "running", 1: "saturated", 2: "fault_nonfinite", 3: "fault_stall",
              4: "encoder_error", 5: "tx_dropped", 6: "wdt_reset"}
FLAG = {name: 1 << bit for bit, name in FLAG_NAMES.items()}


def frame_size(n_estimates: int) -> int:
    """Bytes on the wire per frame; the firmware's TELEMETRY_FRAME_MAX."""
    return 2 + 2 + 4 + 4 * 4 + 4 * n_estimates + 4 * 2 + 1 + 2


def crc16_ccitt_false(data: bytes) -> int:
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


@dataclasses.dataclass
class Frames:
    """One array per field, one entry per good frame."""
    seq: np.ndarray
    tick: np.ndarray
    theta: np.ndarray
    theta_d: np.ndarray
    omega_e: np.ndarray
    u: np.ndarray
    estimates: np.ndarray          # shape (n, n_estimates)
    cycles_last: np.ndarray
    cycles_max: np.ndarray
    overruns: np.ndarray
    dropped: np.ndarray
    flags: np.ndarray
    bad_crc: int
    skipped_bytes: int

    def __len__(self) -> int:
        return len(self.seq)


def decode(data: bytes, n_estimates: int) -> Frames:
    n = frame_size(n_estimates)
    fmt = "<HIffff" + "f" * n_estimates + "HHHHB"
    rows, bad, skipped, i = [], 0, 0, 0
    while i + n <= len(data):
        if data[i:i + 2] != SYNC:
            i += 1
            skipped += 1
            continue
        body = data[i + 2:i + n - 2]
        if crc16_ccitt_false(body) != int.from_bytes(data[i + n - 2:i + n], "big"):
            bad += 1
            i += 1
            continue
        rows.append(struct.unpack(fmt, body))
        i += n
    cols = list(zip(*rows)) if rows else [()] * (10 + n_estimates)
    k = 6 + n_estimates
    est = np.array(cols[6:k], dtype=float).T if rows else np.zeros((0, n_estimates))
    arr = [np.array(c) for c in cols]
    return Frames(seq=arr[0], tick=arr[1], theta=arr[2], theta_d=arr[3], omega_e=arr[4], u=arr[5],
                  estimates=est.reshape(len(rows), n_estimates), cycles_last=arr[k], cycles_max=arr[k + 1],
                  overruns=arr[k + 2], dropped=arr[k + 3], flags=arr[k + 4], bad_crc=bad,
                  skipped_bytes=skipped)
