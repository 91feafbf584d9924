"""lnoc tune: change a running controller's tunable parameters over its serial port."""
from __future__ import annotations

import json

from host_tools.cli.common import positive, positive_float, stdout


def register(sub) -> None:
    p = sub.add_parser(
        "tune", help="set tunable parameters on a running board (or PIL) and wait for the acknowledgement",
        description="Send FIELD=VALUE assignments (the model's tunables, e.g. law.T=0.02) as one parameter-write "
                    "frame to the device on --port; the firmware applies them between two steps, all or nothing, "
                    "and acknowledges in telemetry with a new revision, which this prints.  While lnoc log runs "
                    "on the same device, the frame goes through it (its local socket) and the device is not "
                    "opened a second time; else the port is opened here.  The device's schema "
                    "(and so its tunables and their ranges) is found by its frames' id.  Exit 2 for an unknown "
                    "field or a bad value (nothing is sent), 3 when the port fails, no telemetry arrives, or no "
                    "acknowledgement comes within --timeout.")
    p.add_argument("assignments", nargs="+", metavar="FIELD=VALUE", help="e.g. law.T=0.02 saturation=5")
    p.add_argument("--port", required=True, help="serial port or pyserial URL (a PIL pty link works too)")
    p.add_argument("--baud", type=positive(int), default=115200, help="baud rate, an integer > 0 (default 115200)")
    p.add_argument("--timeout", type=positive_float, default=2.0, help="seconds to wait for the acknowledgement")
    p.add_argument("--json", action="store_true", help="print the acknowledgement as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.tune import tune

    r = tune(args.port, args.assignments, baud=args.baud, timeout=args.timeout)
    if args.json:
        print(json.dumps(r, indent=2), file=stdout())
    else:
        values = ", ".join(f"{k}={v:g}" for k, v in r["values"].items())
        via = " (through the running lnoc log)" if r["via"] == "logger" else ""
        print(f"revision {r['revision']} (request {r['request']}) at tick {r['tick']}: {values}; "
              f"acknowledged after {r['ack_seconds'] * 1e3:.0f} ms{via}")
    return 0
