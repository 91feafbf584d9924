"""`lnoc flash`: upload a model's firmware (or a .hex) through the UNO's bootloader with avrdude."""
from __future__ import annotations

import json

from host_tools.cli.common import add_example, model_help, positive, stdout


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "flash", help="upload the firmware to an UNO (or `lnoc board`) through its bootloader, and verify",
        description="Build MODEL's firmware when needed (as `lnoc build`: a build over the flash or RAM budget is "
                    "refused, exit 1, nothing sent) -- or take a .hex / .elf -- and upload it through the UNO's "
                    "bootloader with avrdude (-p m328p -c arduino -b 115200 -U flash:w:FILE:i), which reads the "
                    "flash back and compares it (avrdude's verify).  The image must leave the bootloader's section "
                    "(0x7E00 ..) free.  Opening the port resets the board into its bootloader, so no other program "
                    "may hold it.  Exit 2 for a port that does not exist or is not a serial device, or a bad image "
                    "(checked before anything is built or sent); 3 when the bootloader does not answer or avrdude "
                    "fails.  Works the same on a real UNO (/dev/ttyACM0) and on `lnoc board MODEL --port LINK`.")
    add_example(p, metavar="MODEL|HEX", help=f"{model_help('flash')}; or a firmware image, FILE.hex (Intel hex) or FILE.elf")
    p.add_argument("--port", required=True, help="the UNO's serial device (/dev/ttyACM0, /dev/ttyUSB0) or the LINK "
                                                 "of `lnoc board`")
    p.add_argument("--attempts", type=positive(int), default=3,
                   help="times avrdude tries to reach the bootloader before giving up, 1 .. 99 (default 3: about "
                        "6 s each on a port nothing answers)")
    p.add_argument("--telemetry-period-ms", type=positive(int), default=None,
                   help="for a MODEL: one telemetry frame every this many ms (default: the I/O map's telemetry_ms, "
                        "else 10, as lnoc build)")
    p.add_argument("--baud", type=positive(int), default=115200,
                   help="for a MODEL: the firmware's UART0 baud rate, 8N1 (default 115200; the upload itself runs "
                        "at the bootloader's 115200)")
    p.add_argument("--allow-overrun", action="store_true",
                   help="for a MODEL: build even when the step does not fit the control period (as lnoc build)")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.api import flash

    r = flash(args.example, args.port, seed=args.seed, sets=args.sets, telemetry_period_ms=args.telemetry_period_ms,
              baud=args.baud, attempts=args.attempts, allow_overrun=args.allow_overrun)
    if args.json:
        print(json.dumps(r, indent=2), file=stdout())
        return 0
    b = r.get("build")
    what = f"{b['example']} ({r['hex']})" if b else r["hex"]
    print(f"{what}: {r['written']:,} bytes written to {r['port']} and {r['verified']:,} verified by avrdude "
          f"({' '.join(r['command'])})")
    if b:
        print(f"  flash {b['flash_bytes']:,} / {b['flash_budget']:,} B; telemetry {b['telemetry']['frame_bytes']} B "
              f"every {b['telemetry']['period_ms']} ms at {b['telemetry']['baud']} baud")
    return 0
