"""Parameter writes to a running controller (docs/tuning.md): the frame, and `lnoc tune`.

    COBS( [version u8 = 1][schema id u16][kind u8 = 'P'][request id u8][n u8]
          n x ([tunable id u8][value f32]) [CRC-16/CCITT-FALSE u16] ) 0x00

little-endian, the telemetry's framing, addressed by the telemetry schema's id and the
tunables' ids (the schema's meta `tunables`, from the generated interface).  The firmware
(firmware/params.c) applies a frame between two steps, all or nothing, and acknowledges in
telemetry: `param_rev` counts up and `param_req` is the frame's request id; a refused frame
is counted by reason (`param_rej_<reason>`).

    tune(port, {"law.T": 0.02}) -> {"revision": ..., "request": ..., ...}

While `lnoc log` runs on the port, the frame goes through it (host_tools/logger/share.py: the
logger's socket, which copies the device's bytes to this client and writes its frame to the
device) and the port is not opened a second time; the acknowledgement is then in the log too.
With no logger running, the port is opened here.
"""
from __future__ import annotations

import math
import struct
import time

import serial  # pyserial

from host_tools.logger import share
from host_tools.logger.run import HELD_BY_ANOTHER, port_held
from lnoc_codegen.errors import ModelError, ToolError
from lnoc_codegen.telemetry import StreamDecoder
from lnoc_codegen.telemetry.cobs import encode as cobs_encode
from lnoc_codegen.telemetry.crc import crc16_ccitt_false

VERSION = 1
KIND = 0x50            # 'P'
ACK_TIMEOUT_S = 2.0


def tunables_of(schema) -> list[dict]:
    tun = (schema.meta or {}).get("tunables") or []
    if not tun:
        raise ModelError("--port", f"the device's controller {schema.name!r} has no tunable parameters",
                         'declare them in the model (tunable={"law.T": (lo, hi)}) and rebuild the firmware')
    return tun


def parse_assignments(schema, assignments) -> dict[int, float]:
    """["law.T=0.02", ...] or {"law.T": 0.02} -> {tunable id: value}, checked against the schema
    (name, number, finite, range) before anything is sent."""
    tun = tunables_of(schema)
    by = {t["path"]: t for t in tun} | {t["field"]: t for t in tun}
    if isinstance(assignments, dict):
        items = list(assignments.items())
    else:
        items = []
        for a in assignments:
            name, eq, value = str(a).partition("=")
            if not eq:
                raise ModelError(a, "is not FIELD=VALUE", "write e.g. law.T=0.02")
            items.append((name.strip(), value.strip()))
    out = {}
    for name, value in items:
        if name not in by:
            raise ModelError(name, "is not tunable on this device", f"tunable: {', '.join(t['path'] for t in tun)}")
        t = by[name]
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ModelError(name, f"{value!r} is not a number", f"give a number in [{t['lo']:g}, {t['hi']:g}]") from None
        if not math.isfinite(v) or not t["lo"] <= v <= t["hi"]:
            raise ModelError(name, f"{v!r} is outside [{t['lo']:g}, {t['hi']:g}]", "give a value within the range")
        out[int(t["id"])] = v
    if not out:
        raise ModelError("FIELD=VALUE", "nothing to set", "give at least one, e.g. law.T=0.02")
    return out


def encode_param_frame(schema_id: int, request: int, values: dict[int, float]) -> bytes:
    body = struct.pack("<BHBBB", VERSION, schema_id & 0xFFFF, KIND, request & 0xFF, len(values))
    body += b"".join(struct.pack("<Bf", int(i), float(v)) for i, v in values.items())
    body += struct.pack("<H", crc16_ccitt_false(body))
    return cobs_encode(body) + b"\x00"


def open_locked(port: str, baud: int, wait_s: float):
    """(the line, "logger" or "port"): a client of the lnoc log running on the port
    (host_tools/logger/share.py; one tune at a time through it), else the port opened with its
    lock (host_tools.logger.run.open_port's).  While another program holds the lock -- another lnoc
    tune, or an lnoc log whose socket is not there yet -- both are tried again, for up to `wait_s`:
    concurrent tunes run one after the other, each reading the device's state after the one
    before it.  The input is flushed on open (pyserial's default): what counts is the state now,
    not frames from before the lock was taken."""
    deadline = time.monotonic() + wait_s
    while True:
        client = share.connect(port)
        if client is not None:
            client.take_turn()
            return client, "logger"
        try:
            return serial.serial_for_url(port, baudrate=baud, timeout=0.02, exclusive=True), "port"
        except (serial.SerialException, OSError, ValueError) as exc:
            if not port_held(exc):
                raise ToolError(f"--port {port}: cannot open the serial port ({exc}). Fix: check the device path or "
                                f"URL (e.g. /dev/ttyACM0, socket://host:port)") from exc
            if time.monotonic() >= deadline:
                raise ToolError(f"--port {port}: {HELD_BY_ANOTHER} (its lock was still held after {wait_s:g} s, "
                                f"and no lnoc log shares it: another lnoc tune, or a program that is not lnoc). "
                                f"Fix: stop that program, or tune when it has finished") from exc
        time.sleep(0.02)


def _read(ser, port: str) -> bytes:
    try:
        return ser.read(256)
    except (serial.SerialException, OSError) as exc:
        if "returned no data" in str(exc):   # readable, then empty: another reader took the bytes
            raise ToolError(f"--port {port}: {HELD_BY_ANOTHER} (it reads the bytes this tune waits for). Fix: "
                            f"stop the other program (a serial monitor, a logger without the lock) and tune "
                            f"again") from exc
        raise ToolError(f"--port {port}: reading the port failed ({exc}). Fix: check the cable and that the "
                        f"device is running") from exc


def tune(port: str, assignments, baud: int = 115200, timeout: float = ACK_TIMEOUT_S, schema=None,
         request: int | None = None) -> dict:
    """Send the assignments to the device on `port` (a pyserial URL or path) and wait for the
    acknowledgement in telemetry; returns the new revision and the frames seen.  The schema is
    found by the frames' id (the registry) unless given.  The exchange goes through the running
    lnoc log on the port when there is one ("via": "logger"), else the port is held with its lock
    for the whole exchange (waiting up to `timeout` for another holder; "via": "port"), so the
    revision returned is the one the device applied for this frame."""
    from host_tools.logger.registry import Resolver

    ser, via = open_locked(port, baud, timeout)
    try:
        return _exchange(ser, port, assignments, timeout, schema, request, Resolver) | {"via": via}
    except share.LoggerGone as exc:
        raise ToolError(f"--port {port}: the lnoc log this tune went through stopped ({exc}). Fix: tune again "
                        f"(with no logger running, lnoc tune opens the port itself)") from exc
    finally:
        ser.close()


def _exchange(ser, port: str, assignments, timeout: float, schema, request: int | None, Resolver) -> dict:
    """The first frame (schema, revision), the parameter frame, the acknowledgement."""
    dec = StreamDecoder(schema) if schema is not None else StreamDecoder(resolver=Resolver())
    deadline = time.monotonic() + timeout
    first = None
    while first is None:                       # a frame first: the device's schema and revision
        for f in dec.feed(_read(ser, port)):
            first = f
        if first is None and time.monotonic() > deadline:
            raise ToolError(f"--port {port}: no telemetry frame within {timeout:g} s. Fix: check that the "
                            f"device is running and sending telemetry, and --baud")
    schema = dec.last_schema
    values = parse_assignments(schema, assignments)
    req = (int(first.get("param_req", 0)) + 1) & 0xFF if request is None else request & 0xFF
    rev0 = int(first["param_rev"])
    rejects0 = {k: int(v) for k, v in first.items() if k.startswith("param_rej_")}
    ser.write(encode_param_frame(schema.schema_id, req, values))
    ser.flush()
    t_sent = time.monotonic()
    deadline = t_sent + timeout
    while True:
        for f in dec.feed(_read(ser, port)):
            if int(f["param_rev"]) != rev0 and int(f["param_req"]) == req:
                return {"revision": int(f["param_rev"]), "request": req, "tick": int(f["tick"]),
                        "values": {next(t["path"] for t in tunables_of(schema) if t["id"] == i): v
                                   for i, v in values.items()},
                        "ack_seconds": time.monotonic() - t_sent}
            rej = {k: int(v) for k, v in f.items() if k.startswith("param_rej_")}
            grew = [k[len("param_rej_"):] for k in rej if rej[k] > rejects0.get(k, 0)]
            if grew:
                raise ToolError(f"--port {port}: the device refused the parameters ({', '.join(grew)}); "
                                f"nothing was applied (revision still {rev0})")
        if time.monotonic() > deadline:
            raise ToolError(f"--port {port}: no acknowledgement within {timeout:g} s (revision still {rev0} in "
                            f"the telemetry). Fix: a longer --timeout, or check that the device reads its "
                            f"receive line")
