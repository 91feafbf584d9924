"""`lnoc export arduino MODEL --out DIR`: the controller as an Arduino (and PlatformIO) library."""
from __future__ import annotations

import json
import pathlib

from host_tools.cli.common import add_example, info, load_model, positive, stdout


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "export", help="export the controller into another tool's project (arduino: an Arduino library)",
        description="arduino: an Arduino library in the library specification's layout (library.properties, "
                    "src/ with the generated controller, a C++ class, and the firmware's generated I/O adapter, "
                    "drivers and control loop; examples/ with a sketch that runs the controller on the model's "
                    "I/O map as the firmware does: the same sensors, actuators and safe values, the same tick on "
                    "Timer2, telemetry frames on Serial that lnoc log reads and parameter writes from lnoc tune) "
                    "and a library.json for PlatformIO.  --test-signal: the sketch feeds the controller a "
                    "triangle test signal and prints Serial Plotter lines instead (a bare board), on the same tick "
                    "(Timer2, the firmware's tick plan).  "
                    "With --build, the example is compiled for arduino:avr:uno against the Arduino core "
                    "(arduino-builder) and its flash and RAM checked against the UNO's budgets.")
    p.add_argument("target", choices=("arduino",), help="what to export to (arduino)")
    add_example(p)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("build/arduino"),
                   help="directory that receives the library folder (default build/arduino)")
    p.add_argument("--name", help="library name (default Lnoc<Model>, e.g. LnocDcMotor): letters, numbers, "
                                  "_ . -; not starting with 'Arduino'; no spaces")
    p.add_argument("--version", default="0.1.0", help="library version, semver (default 0.1.0)")
    p.add_argument("--author", default="lnoc user", help="author and maintainer (default 'lnoc user')")
    p.add_argument("--test-signal", action="store_true",
                   help="the example sketch drives the controller with a triangle test signal and prints Serial "
                        "Plotter lines, instead of running it on the I/O map (default: the I/O map)")
    p.add_argument("--telemetry-period-ms", type=positive(int), default=None,
                   help="the I/O sketch's telemetry: one frame every this many ms (default: the I/O map's "
                        "telemetry_ms, else 10, as lnoc build)")
    p.add_argument("--baud", type=positive(int), default=115200,
                   help="the I/O sketch's Serial baud rate (default 115200, as lnoc build)")
    p.add_argument("--build", action="store_true", help="also compile the example sketch with arduino-builder")
    p.add_argument("--json", action="store_true", help="print what was written as JSON on stdout")
    p.set_defaults(func=run)


def run(args) -> int:
    from host_tools.export.arduino import arduino_cli_command, export
    from host_tools.pil.build import FLASH_BUDGET, SRAM_BUDGET, check_budgets

    model = load_model(args)
    r = export(model, args.out, name=args.name, version=args.version, author=args.author, force=True,
               test_signal=args.test_signal, telemetry_period_ms=args.telemetry_period_ms, baud=args.baud)
    r["arduino_cli"] = arduino_cli_command(r["library"])
    problems = []
    if args.build:
        from host_tools.export.arduino.build import build_example

        b = build_example(r["library"], pathlib.Path("build") / "sketch" / r["name"])
        r["build"] = {k: v for k, v in b.items() if k != "command"}
        problems = check_budgets({"flash_bytes": b["flash_bytes"], "static_ram_bytes": b["static_ram_bytes"],
                                  "stack_bytes": 0})
    if args.json:
        print(json.dumps(r, indent=2), file=stdout())
    else:
        print(f"Arduino library {r['name']} in {r['library']}")
        for f in r["files"]:
            print(f"  {f}")
        if r["sketch"] == "test-signal":
            print(f"  example: {r['example']} (a test signal; Serial Plotter: {', '.join(r['series'])})")
        else:
            print(f"  example: {r['example']} ({r['io']}; {r['tick']}; a {r['frame_bytes']}-byte frame every "
                  f"{r['telemetry_period_ms']} ms at {r['baud']} baud: lnoc log --port PORT)")
            if r["io_note"]:
                info(r["io_note"])
        if "build" in r:
            b = r["build"]
            print(f"  built for arduino:avr:uno: flash {b['flash_bytes']} / {FLASH_BUDGET} B, "
                  f"static RAM {b['static_ram_bytes']} / {SRAM_BUDGET} B -> {b['hex']}")
        info(f"with arduino-cli: {r['arduino_cli']}")
    if problems:
        from lnoc_codegen.errors import CheckFailed

        raise CheckFailed("; ".join(problems))
    return 0
