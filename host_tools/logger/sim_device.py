"""A stand-in device for trying `lnoc log` without a board or simavr: closes the SIL loop of
an example, packs every `every`-th step as a telemetry frame, and serves the bytes on a
pseudo-terminal (or writes them to a file).

    python -m host_tools.logger.sim_device [dc_motor] [--seconds 8] [--speed 1.0] [--raw OUT.bin]

prints the pty's path on stdout; `lnoc log --port THAT_PATH --out run.csv` reads it.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import tty

from lnoc_codegen.telemetry import dc_motor_schema, encode_frame


def sil_frames(example: str = "dc_motor", seconds: float = 8.0, every: int = 10) -> tuple[bytes, object]:
    """Frames of a SIL closed-loop run of `example` (one per `every` steps), and the schema."""
    from host_tools.sil.build import generate
    from host_tools.sil.run import run_closed_loop
    from lnoc_codegen.examples import load

    model = load(example)
    gen = generate(model)
    traj = run_closed_loop(model, seconds, gen=gen)
    prog = gen.program
    est = [s.name for s in prog.estimates()]
    schema = dc_motor_schema(est, name=example, tick_period_s=float(model.h), u_max=float(prog.u_max))
    y = traj.y if traj.y.ndim == 1 else traj.y[:, 0]
    out = bytearray()
    umax = float(prog.u_max)
    for seq, k in enumerate(range(0, len(traj.t), every)):
        u = float(traj.outputs["u"][k])
        raw = {f.name: 0 for f in schema.fields}
        raw.update(tick=k, theta=float(y[k]), theta_d=float(traj.outputs[prog.ref0_names[0]][k]),
                   omega_e=float(traj.outputs.get("dy1", traj.outputs["u"] * 0)[k]), u=u,
                   flags=8 | (1 if umax and abs(u) >= umax - 1e-6 else 0))
        raw.update({name: float(traj.states[name][k]) for name in est})
        out += encode_frame(schema, seq & 0xFFFF, raw)
    return bytes(out), schema


def serve_pty(data: bytes, frame_period_s: float, frame_len: int, speed: float = 1.0) -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    print(os.ttyname(slave), flush=True)
    time.sleep(1.0)                                   # time to start the logger
    for k in range(0, len(data), frame_len):
        os.write(master, data[k:k + frame_len])
        time.sleep(frame_period_s / speed)
    time.sleep(0.2)
    os.close(master)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m host_tools.logger.sim_device", description=__doc__.splitlines()[0])
    p.add_argument("example", nargs="?", default="dc_motor")
    p.add_argument("--seconds", type=float, default=8.0, help="simulated time (default 8)")
    p.add_argument("--speed", type=float, default=1.0, help="real-time factor of the pty stream (default 1)")
    p.add_argument("--raw", help="write the bytes to this file instead of serving a pty")
    args = p.parse_args(argv)
    data, schema = sil_frames(args.example, args.seconds)
    if args.raw:
        with open(args.raw, "wb") as f:
            f.write(data)
        print(f"{len(data)} bytes, schema 0x{schema.schema_id:04X}", file=sys.stderr)
        return 0
    serve_pty(data, 0.01, len(encode_frame(schema, 0, {f.name: 0 for f in schema.fields})), args.speed)
    return 0


if __name__ == "__main__":
    sys.exit(main())
