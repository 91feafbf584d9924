"""`lnoc log`: record telemetry frames from a serial port (or replay a raw capture) to CSV."""
from __future__ import annotations

import json
import sys

from host_tools.cli.common import positive, stdout
from lnoc_codegen.errors import CheckFailed, ModelError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "log", help="record telemetry from a serial port to CSV",
        description="Record telemetry frames to CSV (header `name [unit]`; rows reach the OS after every read "
                    "and the disk once a second; --out is replaced only when the first valid frame arrives). "
                    "The schema is found by the frames' id in the registry `lnoc build` writes (build/telemetry, "
                    "~/.cache/lnoc/telemetry, $LNOC_SCHEMA_PATH). Stops after --seconds/--frames, when the device "
                    "closes the port, or on Ctrl-C/SIGTERM (files closed, summary printed).")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--port", help="device path or pyserial URL: /dev/ttyACM0, loop://, socket://HOST:PORT, "
                                    "rfc2217://HOST:PORT")
    src.add_argument("--replay", metavar="RUN.bin", help="re-decode a raw capture written by --raw instead")
    p.add_argument("--baud", type=positive(int), default=115200, help="baud rate (default 115200)")
    p.add_argument("--out", required=True, metavar="RUN.csv", help="CSV file to write")
    p.add_argument("--seconds", type=positive(float), help="stop after this many wall-clock seconds "
                                                           "(default: run until stopped)")
    p.add_argument("--frames", type=positive(int), help="stop after this many frames (default: no limit)")
    p.add_argument("--raw", metavar="RUN.bin", help="also write every received byte to this file")
    p.add_argument("--schema", metavar="SCHEMA.json",
                   help="the <prefix>_telemetry.json generated with the firmware (default: found by the frames' "
                        "schema id in the registry of `lnoc build`, else the built-in dc_motor layout)")
    p.add_argument("--live", nargs="?", const="auto", choices=("auto", "terminal", "window"), metavar="MODE",
                   help="draw the signals while they are logged: y and y_d, u and the estimates, by the frame's "
                        "own names. MODE auto (the default): a matplotlib window when there is a display and a "
                        "GUI toolkit, else a plot in the terminal (stdout; stderr with --json); terminal; window. "
                        "Redraws a few times a second from its own thread: the logging never waits for it")
    p.add_argument("--quiet", action="store_true", help="no status line and no summary on stderr")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.logger import load_schema, log_run, replay

    schema = load_schema(args.schema)
    live = getattr(args, "live", None)
    if args.replay:
        if args.raw or args.seconds or args.frames or live:
            raise ModelError("--replay", "--raw, --seconds, --frames and --live only apply to a live --port run",
                             "drop them (`lnoc report RUN.csv --plot RUN.png` plots a whole run)")
        summary = replay(args.replay, args.out, schema, quiet=args.quiet)
    else:
        make_view = None                         # a view is made once the port is open
        if live:
            from functools import partial

            from host_tools.logger.live import LiveView, choose_mode

            choose_mode(live)                    # refuse `window` without a display before opening the port
            make_view = partial(LiveView, live, stream=sys.stderr if args.json else sys.stdout)  # JSON alone on stdout
        summary = log_run(args.port, args.out, seconds=args.seconds, raw_path=args.raw, schema=schema,
                          quiet=args.quiet, baud=args.baud, max_frames=args.frames, live=make_view)
    if args.json:
        print(json.dumps(summary.as_dict(), indent=2), file=stdout())
    if summary.frames == 0:
        raise CheckFailed(f"no valid frame received ({summary.stats['bytes_in']} bytes; {args.out} not written); "
                          f"check the port, the baud rate and --schema")
    return 0
