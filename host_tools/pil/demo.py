"""The firmware + PIL stage of `lnoc demo`: build the model's firmware, run its PIL in simavr
against the model's own plant (--seconds, default the scenario's) with UART0 on a pseudo-terminal, log it through pyserial like a real board
(`host_tools.logger.log_run`), and report on the log (`host_tools.report`).

One PIL run gives everything: the harness runs with `--pty` (paced to real time, so 8 s
of PIL take about 8 s) and also writes its own UART capture, the plant trajectory and the
firmware's cycle statistics; the logger writes the CSV and the raw bytes it received; the
report turns the CSV into Table 3.1, J(t) and the PNG.  The CSV is checked against the
harness's own capture (same frames, none lost).

    logged_pil(example, seconds, out_dir, fw=None) -> LoggedPil     (what tests call)
    demo_stage(args) -> {label: path}                                (what `lnoc demo` calls)
"""
from __future__ import annotations

import dataclasses
import json
import pathlib
import subprocess
import sys
import tempfile
import time


from lnoc_codegen.errors import ToolError

PIL_EXAMPLE = "dc_motor"
PIL_SECONDS = 8.0          # logged_pil's default
PTY_WAIT_S = 30.0          # for the harness to create the pty link
END_MARGIN_S = 60.0        # beyond the run's own length before we give up on the harness


@dataclasses.dataclass
class LoggedPil:
    run: object                # host_tools.pil.run.PilRun (plant, firmware statistics, harness frames)
    log: object                # host_tools.logger.LogSummary
    csv: pathlib.Path
    raw: pathlib.Path
    png: pathlib.Path | None
    report: dict | None        # host_tools.report.report() of the CSV
    harness_frames: int        # frames in the harness's own UART capture
    csv_matches_harness: bool  # the CSV's sequence numbers are exactly the harness's frames


def fw_name(model) -> str:
    return model if isinstance(model, str) else model.name


def _pty_supported() -> str | None:
    """Why the logged run cannot happen here, or None."""
    from . import build

    pil_c = build.PIL_DIR / "pil.c"
    if not pil_c.exists() or "--pty" not in pil_c.read_text():
        return "the PIL harness has no --pty mode"
    try:
        import serial  # noqa: F401  pyserial
    except ImportError:
        return "pyserial is not installed (pip install pyserial)"
    return None


def _firmware_stats(dump_hex: str, period_cycles: int) -> dict:
    """The firmware's struct lnoc_stats, read from its RAM at the end (as run.run_pil does)."""
    from . import run as pil_run

    return pil_run.parse_stats(bytes.fromhex(dump_hex), period_cycles)


def logged_pil(example: str = PIL_EXAMPLE, seconds: float = PIL_SECONDS, out_dir: pathlib.Path | str = "build/demo",
               fw=None, name: str | None = None, plot: bool = True, status_stream=None) -> LoggedPil:
    """Run the firmware of `example` in simavr for `seconds` with UART0 on a pty, log it with
    pyserial into OUT/NAME.csv (+ NAME.bin, the raw bytes), report on it into NAME.png.

    `status_stream`: where the logger's live status line and summary go (None: quiet)."""
    from host_tools.logger import log_run
    from lnoc_codegen.telemetry import StreamDecoder

    from . import build, frames
    from . import run as pil_run

    why = _pty_supported()
    if why:
        raise ToolError(f"logged PIL run not possible: {why}")
    fw = fw or build.build_firmware(example)
    if fw.model is None:
        raise ToolError(f"logged PIL run of {fw.example}: the firmware was built from generated C alone, and the PIL "
                        "simulates the model's own plant; give the model (a shipped name or a model file)")
    harness = build.build_harness(model=fw.model, io=fw.io)
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or f"pil_{fw.example}"
    csv, raw, png = out_dir / f"{name}.csv", out_dir / f"{name}.bin", out_dir / f"{name}.png"
    period_cycles = round(build.F_CPU * fw.header.h_seconds)
    stats_addr, stats_size = build.symbol_address(fw.elf, "lnoc_stats")

    with tempfile.TemporaryDirectory(prefix="lnoc_demo_pil_") as tmp:
        wd = pathlib.Path(tmp)
        link, uart, plant = wd / "uart0", wd / "uart.bin", wd / "plant.bin"
        out_path, err_path = wd / "harness.out", wd / "harness.err"
        cmd = [str(harness), "--elf", str(fw.elf), "--seconds", repr(float(seconds)), "--uart", str(uart),
               "--plant", str(plant), "--dump", f"{stats_addr},{stats_size}",
               "--period-cycles", str(period_cycles), "--pty", str(link)]
        with open(out_path, "w") as hout, open(err_path, "w") as herr:
            proc = subprocess.Popen(cmd, stdout=hout, stderr=herr)
            try:
                deadline = time.monotonic() + PTY_WAIT_S
                while not link.exists():
                    if proc.poll() is not None:
                        raise ToolError(f"PIL harness exited ({proc.returncode}) before opening its pty: "
                                        f"{err_path.read_text()[-2000:]}")
                    if time.monotonic() > deadline:
                        raise ToolError(f"the PIL harness did not create its pty link {link} in {PTY_WAIT_S:g} s")
                    time.sleep(0.02)
                # the harness closes the pty at the end: the logger stops on "device went away";
                # the wall-clock limit is only a safety net
                log = log_run(str(link), csv, seconds=seconds + END_MARGIN_S, raw_path=raw, schema=fw.schema,
                              quiet=status_stream is None, status_stream=status_stream)
                proc.wait(timeout=END_MARGIN_S)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
        if proc.returncode != 0:
            raise ToolError(f"PIL harness failed (exit {proc.returncode}): {err_path.read_text()[-2000:]}")
        summary = json.loads(out_path.read_text().strip().splitlines()[-1])
        uart_bytes = uart.read_bytes()
        fr = frames.decode(uart_bytes, fw.schema)
        plant_log = plant.read_bytes()
    stats = _firmware_stats(summary["dumps"][0], period_cycles)
    r = pil_run.make_run(fw, seconds, fr, plant_log, stats, summary)

    # as the logger decodes the stream: a last frame complete but for its delimiter counts (finish())
    decoder = StreamDecoder(fw.schema)
    expected = [f["seq"] for f in decoder.feed(uart_bytes) + decoder.finish()]
    rows = csv.read_text().splitlines()[1:]
    matches = [int(row.split(",")[1]) for row in rows] == expected

    rep = None
    if log.frames:
        from host_tools.report import report
        from host_tools.report.settings import resolve

        # the model's T, Q and u_max, as lnoc report --model takes them (not the thesis's T = 1 ms)
        settings = resolve([csv], fw.model, fw.example, {"tick_period_s": fw.header.h_seconds})
        rep = report([csv], T=settings["T"], Q=settings["Q"], u_max=settings["u_max"], plot=png if plot else None,
                     tick_period_s=settings["tick_period_s"], settings=settings)
    return LoggedPil(r, log, csv, raw, png if rep is not None and plot else None, rep, len(expected), matches)


def pil_problem(model) -> str | None:
    """Why the firmware and the PIL cannot run this model (its I/O map, its plant), or None."""
    from lnoc_codegen.errors import ModelError
    from lnoc_codegen.loader import load

    from . import build

    try:
        build.harness_plant(load(model))
    except ModelError as exc:
        return str(exc)
    return None


def demo_stage(args) -> dict:
    """Firmware build, the logged PIL run, its report; returns the files written, by label."""
    from host_tools.logger.run import status_line
    from host_tools.report import format_table

    from . import build, compare
    from . import run as pil_run

    out = pathlib.Path(getattr(args, "out", None) or "build/demo")
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, pathlib.Path] = {}
    pil_model = getattr(args, "model", None) or PIL_EXAMPLE
    why_not = pil_problem(pil_model)
    if why_not:
        print("\n=== firmware and PIL: skipped " + "=" * 40)
        print(f"  {why_not}")
        return files

    print(f"\n=== firmware: {fw_name(pil_model)} (ATmega328P, avr-gcc -Os, the step -O2) " + "=" * 22)
    fw = build.build_firmware(pil_model, telemetry_period_ms=getattr(args, "telemetry_period_ms", None))
    sizes = build.sizes(fw.elf, fw.obj_dir)
    uart = build.uart_info(fw)
    print(f"  {fw.elf.with_suffix('.hex')}")
    print(f"  flash {sizes['flash_bytes']} / {build.FLASH_BUDGET} B, static RAM {sizes['static_ram_bytes']} B, "
          f"stack {sizes['stack_bytes']} B (SRAM {build.SRAM_BUDGET} B)")
    for problem in build.check_budgets(sizes):
        print(f"  OVER BUDGET: {problem}")
    print(f"  telemetry {uart['frame_bytes']} B / {fw.telemetry_period_ms} ms at {fw.baud} baud "
          f"(budget {uart['byte_budget_per_period']} B)")

    if fw.io_note:
        print(f"  {fw.io_note}")
    print(f"  I/O: {fw.io_line()}")
    seconds = getattr(args, "seconds", None)
    if seconds is None:
        from host_tools.scenario import scenario_of

        seconds = float(scenario_of(fw.model).seconds)
    plant_name = build.harness_plant(fw.model, fw.io)[0].kind
    plant_name = "its own sympy plant" if plant_name == "symbolic" else f"the {plant_name} plant"
    why = _pty_supported()
    logged = None
    if why is None:
        print(f"\n=== PIL: {seconds:g} s in simavr against {plant_name}, UART0 on a pty "
              f"read by `lnoc log` (real time) " + "=" * 2)
        sys.stdout.flush()
        logged = logged_pil(pil_model, seconds, out, fw=fw, status_stream=sys.stdout)
        r = logged.run
    else:
        print(f"\n=== PIL: {seconds:g} s in simavr against {plant_name} " + "=" * 22)
        print(f"  (no logged run: {why}; PIL without the logger)")
        sys.stdout.flush()
        r = pil_run.run_pil(pil_model, seconds, fw=fw)

    s = pil_run.summarise(r, sizes, compare.sil_mean_abs_error(pil_model, seconds) if r.stats["steps"] else None)
    if not s["ok"]:   # lnoc demo exits 3 naming it, after the results (host_tools/cli/cmd_demo.py)
        args.board_failure = f"{fw.example}: {s['board_failure']}"
    c = s["cycles_per_step"]
    print(f"  cycles/step min {c['min']} mean {c['mean']:.0f} max {c['max']} of {r.stats['period_cycles']} "
          f"(CPU load {s['cpu_load']:.1%}); overruns {s['overruns']}")
    if s["overrun_risk"]:
        print(f"  OVERRUN RISK: achievable rate {s['achievable_rate_hz']:.0f} Hz")
    tr = s["tracking"]
    unit = (fw.schema.field(fw.schema.meta["roles"]["tracking"][0][0]).unit
            if fw.schema.meta.get("roles", {}).get("tracking") else "")
    if tr is not None and "pil_vs_sil" in s:
        print(f"  tracking max|e| {tr['max_abs_error']:.4f} mean|e| {tr['mean_abs_error']:.4f} {unit}; "
              f"PIL/SIL mean|e| ratio {s['pil_vs_sil']['mean_abs_error_ratio']:.3f}")
    if not s["ok"]:
        print(f"  BOARD FAILED {s['board_failure']}")
    js = out / f"pil_{fw.example}.json"
    if logged is not None:
        lg = logged.log
        s["log"] = {"csv": str(logged.csv), "raw": str(logged.raw), "png": str(logged.png) if logged.png else None,
                    "frames": lg.frames, "stop_reason": lg.stop_reason, "stats": lg.stats,
                    "harness_frames": logged.harness_frames, "csv_matches_harness": logged.csv_matches_harness}
    js.write_text(json.dumps(s, indent=2))
    files["PIL summary (JSON)"] = js
    if logged is None:
        return files

    lg = logged.log
    print(f"\n=== logged PIL run: {lg.frames} frames through pyserial " + "=" * 30)
    print(f"  status: {status_line(lg.stats, lg.elapsed_s)}")
    same = "identical to" if logged.csv_matches_harness else "DIFFERENT FROM"
    print(f"  CSV rows {same} the {logged.harness_frames} frames the harness captured itself")
    if logged.report is None:
        print("  no frame was logged: no report")
    else:
        print(f"\n=== report: lnoc report {logged.csv} --plot {logged.png} " + "=" * 5)
        print(format_table(logged.report))
    files["logged PIL run (CSV)"] = logged.csv
    files["raw capture"] = logged.raw
    if logged.png is not None:
        files["report plot (PNG)"] = logged.png
    return files
