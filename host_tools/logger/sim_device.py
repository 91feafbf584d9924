"""A stand-in device for trying `lnoc log` without a board or simavr: closes the SIL loop of
an example, packs every `every`-th step as a telemetry frame, and serves the bytes on a
pseudo-terminal (or writes them to a file).  `--synthetic` skips the SIL and sends frames of a
sine at `--rate` frames/s, with its own sequence numbers (optionally restarting, as a device
after a reset does).

    python -m host_tools.logger.sim_device [dc_motor] [--seconds 8] [--speed 1.0] [--raw OUT.bin]
    python -m host_tools.logger.sim_device --synthetic [--rate 100] [--seconds 8] [--seq0 N] [--restart-after N]

prints the pty's path on stdout; `lnoc log --port THAT_PATH --out run.csv` reads it (the schema
goes into the registry, so no --schema is needed).

From Python (tests): `PacedDevice(rate_hz=100).start()` writes frames on a pty from a thread;
`.port` is the path to log, `.sent` how many frames it has written so far.
"""
from __future__ import annotations

import argparse
import fcntl
import math
import os
import struct
import sys
import termios
import threading
import time
import tty

from lnoc_codegen.telemetry import FLAG_BITS, Schema, dc_motor_schema, encode_frame

RUNNING = 1 << FLAG_BITS.index("running")
SATURATED = 1 << FLAG_BITS.index("saturated")


def sil_frames(example: str = "dc_motor", seconds: float = 8.0, every: int = 10) -> tuple[bytes, object]:
    """Frames of a SIL closed-loop run of `example` (one per `every` steps), in the firmware's frame
    for that controller (lnoc_codegen.telemetry.rig_schema: its own signals), and the schema."""
    from host_tools.pil.header import parse
    from host_tools.sil.build import generate
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.backends.uno import rate_names
    from lnoc_codegen.examples import load
    from lnoc_codegen.telemetry import rig_schema, rig_signals

    model = load(example)
    gen = generate(model)
    traj = run_closed_loop(model, seconds, gen=gen)
    prog = gen.program
    interface = parse(gen.h_file).interface
    names = rate_names(model.io) if model.io is not None else {"theta": "omega_e"}
    schema = rig_schema(interface, names)
    est = [s.name for s in prog.estimates()]
    out = bytearray()
    umax = float(prog.u_max)
    u0 = prog.u_names[0]
    for seq, k in enumerate(range(0, len(traj.t), every)):
        u = float(traj.outputs[u0][k])
        raw = {f.name: 0 for f in schema.fields}
        raw.update(tick=k, flags=RUNNING | (SATURATED if umax and abs(u) >= umax - 1e-6 else 0))
        for sig in rig_signals(interface, names):
            raw[sig.name] = float(traj.inputs[k][sig.source] if sig.role == "input" else traj.outputs[sig.source][k])
        raw.update({name: float(traj.states[name][k]) for name in est})
        out += encode_frame(schema, seq & 0xFFFF, raw)
    return bytes(out), schema


def synthetic_frame(schema: Schema, seq: int, tick: int, tick_period_s: float = 0.001) -> bytes:
    """One frame of a sine tracking run at `tick` (e = 0.05 sin 2πt), sequence number `seq`."""
    t = tick * tick_period_s
    raw = {f.name: 0 for f in schema.fields}
    raw.update(tick=tick & 0xFFFFFFFF, theta=math.sin(t) - 0.05 * math.sin(2 * math.pi * t), theta_d=math.sin(t),
               omega_e=math.cos(t), u=3.0 * math.cos(t), cycles_last=7000, cycles_max=8000, flags=RUNNING)
    return encode_frame(schema, seq & 0xFFFF, raw)


def wait_read(slave_fd: int, quiet_s: float = 0.1, timeout: float = 30.0) -> bool:
    """Wait until nothing has waited on the pty's input side (`slave_fd`) for `quiet_s`: the
    reader has taken every byte written.  A pty loses what is unread when its master closes
    (Linux flushes it on hang-up), so a stand-in device closes after this, not after a fixed
    sleep that a loaded machine outruns.  False if `timeout` passed first."""
    buf = bytearray(4)
    deadline, since = time.monotonic() + timeout, None
    while time.monotonic() < deadline:
        fcntl.ioctl(slave_fd, termios.FIONREAD, buf)
        if struct.unpack("i", buf)[0] == 0:
            since = since or time.monotonic()
            if time.monotonic() - since >= quiet_s:
                return True
        else:
            since = None
        time.sleep(0.005)
    return False


def _open_pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


class PacedDevice:
    """Writes frames at `rate_hz` on a pseudo-terminal from a thread, like a board: sequence
    numbers from `seq0` (wrapping at 2**16), tick advancing `ticks_per_frame` a frame; after
    `restart_after` frames it restarts (seq and tick from 0).  `sent` counts the frames written."""

    def __init__(self, schema: Schema | None = None, rate_hz: float = 100.0, frames: int | None = None,
                 seq0: int = 0, restart_after: int | None = None, ticks_per_frame: int = 10):
        self.schema = schema or dc_motor_schema()
        self.rate_hz, self.frames, self.seq0 = rate_hz, frames, seq0
        self.restart_after, self.ticks_per_frame = restart_after, ticks_per_frame
        self.master, self.slave, self.port = _open_pty()
        self.sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def frame(self, k: int) -> bytes:
        """The k-th frame this device sends."""
        if self.restart_after is not None and k >= self.restart_after:
            j = k - self.restart_after
            return synthetic_frame(self.schema, j, j * self.ticks_per_frame)
        return synthetic_frame(self.schema, self.seq0 + k, (self.seq0 + k) * self.ticks_per_frame)

    def start(self) -> "PacedDevice":
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        t0 = time.monotonic()
        k = 0
        while not self._stop.is_set() and (self.frames is None or k < self.frames):
            data = self.frame(k)
            with self._lock:
                if self._stop.is_set():
                    break
                os.write(self.master, data)
                self.sent = k + 1
            k += 1
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)

    def stop(self) -> int:
        """Stop writing; returns the frames written (none is written after this returns)."""
        with self._lock:
            self._stop.set()
            return self.sent

    def close(self) -> None:
        self.stop()
        if self._thread is not None:
            self._thread.join(timeout=5)
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


def serve_pty(data: bytes, frame_period_s: float, frame_len: int, speed: float = 1.0) -> None:
    master, slave, port = _open_pty()
    print(port, flush=True)
    time.sleep(1.0)                                   # time to start the logger
    for k in range(0, len(data), frame_len):
        os.write(master, data[k:k + frame_len])
        time.sleep(frame_period_s / speed)
    time.sleep(0.2)
    os.close(master)


def _register(schema: Schema) -> None:
    from host_tools.logger.registry import register

    register(schema)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m host_tools.logger.sim_device", description=__doc__.splitlines()[0])
    p.add_argument("example", nargs="?", default="dc_motor")
    p.add_argument("--seconds", type=float, default=8.0, help="simulated time (default 8)")
    p.add_argument("--speed", type=float, default=1.0, help="real-time factor of the pty stream (default 1)")
    p.add_argument("--raw", help="write the bytes to this file instead of serving a pty")
    p.add_argument("--synthetic", action="store_true", help="no SIL: a sine at --rate frames/s")
    p.add_argument("--rate", type=float, default=100.0, help="frames per second with --synthetic (default 100)")
    p.add_argument("--seq0", type=int, default=0, help="first sequence number with --synthetic (default 0)")
    p.add_argument("--restart-after", type=int, help="with --synthetic: restart (seq, tick from 0) after N frames")
    args = p.parse_args(argv)
    if args.synthetic:
        schema = dc_motor_schema()
        _register(schema)
        n = int(args.seconds * args.rate)
        dev = PacedDevice(schema, args.rate, frames=n, seq0=args.seq0, restart_after=args.restart_after)
        if args.raw:
            with open(args.raw, "wb") as f:
                f.write(b"".join(dev.frame(k) for k in range(n)))
            dev.close()
            return 0
        print(dev.port, flush=True)
        time.sleep(1.0)
        dev.start()
        dev._thread.join()
        time.sleep(0.2)
        dev.close()
        return 0
    data, schema = sil_frames(args.example, args.seconds)
    _register(schema)
    if args.raw:
        with open(args.raw, "wb") as f:
            f.write(data)
        print(f"{len(data)} bytes, schema 0x{schema.schema_id:04X}", file=sys.stderr)
        return 0
    serve_pty(data, 0.01, len(encode_frame(schema, 0, {f.name: 0 for f in schema.fields})), args.speed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
