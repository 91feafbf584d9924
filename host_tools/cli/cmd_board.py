"""`lnoc board`: a virtual UNO on a serial port, the model's plant behind its I/O map."""
from __future__ import annotations

import json
import signal
import sys

from host_tools.cli.common import add_example, add_json, positive_float, stdout


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "board", help="a virtual UNO on a serial port (the chip in simavr with the UNO's bootloader)",
        description="Start a virtual Arduino UNO: the ATmega328P in simavr with the UNO's bootloader (optiboot, "
                    "from Debian's arduino-core-avr) in its boot section and MODEL's plant (its scenario's, else "
                    "its own) behind the I/O map's peripherals, paced to real time, UART0 on a pseudo-terminal. "
                    "To a host it is a USB-connected UNO: opening the port resets it (the UNO's auto-reset on DTR), "
                    "avrdude and `lnoc flash` upload through the bootloader, and once the bootloader times out "
                    "(about 1 s) the application's telemetry comes out of the port (`lnoc log`, `lnoc tune`). "
                    "It starts blank (or with --flash-file's application) and runs until Ctrl-C (exit 130) or "
                    "SIGTERM (exit 0), printing one line when it stops.  docs/firmware.md, \"The virtual UNO\".")
    add_example(p)
    p.add_argument("--port", metavar="LINK",
                   help="a path to link the board's pty at, e.g. /tmp/uno0 (default: print the pty's /dev/pts/N)")
    p.add_argument("--flash-file", metavar="FLASH.bin",
                   help="keep the application in this file (32,256 bytes): loaded at the start if it exists, written "
                        "at every reset after an upload and at the end (default: a blank chip each run)")
    p.add_argument("--seconds", type=positive_float,
                   help="stop after this many simulated seconds (default: run until stopped)")
    add_json(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.board import virtual

    b = virtual.start(args.example, port=args.port, flash_file=args.flash_file, seconds=args.seconds,
                      seed=args.seed, sets=args.sets)
    received = []

    def forward(signum, _frame):
        received.append(signum)
        if b.proc.poll() is None:
            b.proc.send_signal(signal.SIGTERM)

    signal.signal(signal.SIGINT, forward)
    signal.signal(signal.SIGTERM, forward)
    if b.bootloader_note:
        print(f"lnoc board: note: {b.bootloader_note}", file=sys.stderr)
    if args.json:
        print(json.dumps({"port": b.port, "pty": b.ready["pty"], "model": b.model, "plant": b.ready["plant"],
                          "io": b.io, "bootloader_note": b.bootloader_note}), file=stdout(), flush=True)
    else:
        print(f"{b.port}", flush=True)
        print(f"lnoc board: {b.model} on a virtual UNO at {b.port}" + (f" (-> {b.ready['pty']})" if b.port != b.ready["pty"] else "")
              + f"; plant: {b.ready['plant']}; I/O: {b.io}.  Opening the port resets the board; "
                f"`lnoc flash MODEL --port {b.port}` uploads, `lnoc log --port {b.port}` records; Ctrl-C stops",
              file=sys.stderr, flush=True)
    summary = b.wait()
    s = summary["board"]
    how = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}.get(received[0], "a signal") if received else "--seconds"
    if args.json:
        print(json.dumps(summary), file=stdout(), flush=True)
    print(f"lnoc board: stopped ({how}) after {summary['sim_seconds']:.1f} s simulated ({summary['wall_seconds']:.1f} s "
          f"wall): {s['uploads']} upload(s), {s['resets_by_port']} reset(s) by the port and {s['resets_other']} by the "
          f"watchdog, {s['bytes_to_host']:,} bytes to the port and {s['bytes_from_host']:,} from it", file=sys.stderr)
    return 130 if received and received[0] == signal.SIGINT else 0
