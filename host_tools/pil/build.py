"""Generate the controller, build the firmware and the PIL harness, check budgets."""
from __future__ import annotations

import contextlib
import dataclasses
import importlib.resources
import importlib.util
import os
import pathlib
import subprocess
import sys
from types import SimpleNamespace

from lnoc_codegen import board, budget, tick
from lnoc_codegen.errors import ModelError, ToolError

from . import header, telemetry_files


def _package_dir(package: str, checkout: pathlib.Path) -> pathlib.Path:
    """The directory of `package`, whose data are the sources make builds from: installed,
    the package (pyproject.toml's package data); in a source tree run without installing
    (or an editable install older than the package), `checkout`."""
    try:
        return pathlib.Path(os.fspath(importlib.resources.files(package))).resolve()
    except ModuleNotFoundError:
        return checkout


# Sources (read only): the firmware (the repository's firmware/, installed as host_tools.firmware)
# and the PIL harness (this package).  Outputs: ./build of the current directory, or $LNOC_BUILD_DIR;
# relative, so resolved when a build runs.
FIRMWARE_DIR = _package_dir("host_tools.firmware", pathlib.Path(__file__).resolve().parents[2] / "firmware")
PIL_DIR = _package_dir(__package__, pathlib.Path(__file__).resolve().parent)
DEFAULT_BUILD = pathlib.Path(os.environ.get("LNOC_BUILD_DIR") or "build")

F_CPU = board.F_CPU
FLASH_BUDGET = board.APP_FLASH_BYTES   # 32 KiB minus the UNO's 512 B bootloader section: 32,256
SRAM_BUDGET = board.SRAM_BYTES
BITS_PER_BYTE = 10          # 8N1: start + 8 data + stop
BAUD_ERROR_MAX = 0.025      # beyond ~2.5 % UART framing becomes unreliable
BITS_PER_BYTE_SIM = 11      # simavr counts a byte as 11 bit times (docs/network-pil.md)


def byte_cycles(baud: int) -> int:
    """Cycles a byte takes on a line in simavr (11 bits, whole microseconds): the network harness's
    byte time (net_pil.c) and the rate of `lnoc pil --rx-noise`."""
    return -(-BITS_PER_BYTE_SIM * 1_000_000 // baud) * (F_CPU // 1_000_000)


@dataclasses.dataclass
class FirmwareBuild:
    example: str
    gen_dir: pathlib.Path
    build_dir: pathlib.Path
    header: header.ModelHeader
    elf: pathlib.Path          # the control firmware
    obj_dir: pathlib.Path
    telemetry_period_ms: int
    baud: int
    schema: object = None      # lnoc_codegen.telemetry.Schema of the control firmware's frames
    model: object = None       # the LnocModel, when the firmware was built from one
    io: object = None          # the validated lnoc_codegen.iomap.IoMap the adapter was made from
    io_note: str | None = None # set when the I/O map is the default rig (the model has none)

    def io_line(self) -> str | None:
        """The I/O map in one line, each number with its signal's unit (the frame's)."""
        if self.io is None:
            return None
        return self.io.describe({f.name: f.unit for f in self.schema.fields} if self.schema is not None else None)

    @property
    def replay_elf(self) -> pathlib.Path:
        return self.build_dir / "replay.elf"

    @property
    def bench_elf(self) -> pathlib.Path:
        return self.build_dir / "bench.elf"


def _run(cmd: list[str], what: str, cwd: pathlib.Path | None = None) -> str:
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise ToolError(f"{what}: {cmd[0]} not found ({exc}); run scripts/setup.sh") from exc
    if p.returncode != 0:
        raise ToolError(f"{what} failed ({' '.join(cmd)}):\n{p.stdout[-3000:]}{p.stderr[-3000:]}")
    return p.stdout


def generate(model, out_dir: pathlib.Path) -> pathlib.Path:
    """The generated C of a model (an LnocModel or a reference) into out_dir, as `lnoc generate` writes it."""
    from lnoc_codegen.api import generate as codegen_generate
    from lnoc_codegen.loader import load

    model = load(model)
    out_dir.mkdir(parents=True, exist_ok=True)
    with contextlib.redirect_stdout(sys.stderr):
        codegen_generate(model, out_dir)
    if not (out_dir / f"{model.name}.h").exists():
        raise ToolError(f"generating {model.name} wrote no {model.name}.h into {out_dir}")
    return out_dir


def model_and_name(model, gen_dir) -> tuple[object, str]:
    """(LnocModel or None, file name of the generated C).  With gen_dir, a plain name
    of generated files (no model behind them) is enough."""
    from lnoc_codegen.loader import is_file_ref, load

    if isinstance(model, str) and gen_dir is not None and not is_file_ref(model.partition(":")[0]) \
            and ":" not in model and (pathlib.Path(gen_dir) / f"{model}.h").exists():
        try:
            return load(model), model
        except ModelError:
            return None, model
    m = load(model)
    return m, m.name


def check_uart(frame_bytes: int, period_ms: float, baud: int) -> dict:
    """The telemetry must fit the line: frame_bytes per period at baud, 8N1."""
    if period_ms <= 0:
        raise ModelError("--telemetry-period-ms", f"{period_ms} is not positive", "give a period >= 1 ms")
    ubrr = round(F_CPU / 8 / baud) - 1
    if ubrr < 0 or ubrr > 4095:
        raise ModelError("--baud", f"{baud} baud is outside what UBRR0 can make at 16 MHz",
                         "use 2,400 .. 2,000,000 baud")
    actual = F_CPU / 8 / (ubrr + 1)
    error = actual / baud - 1
    if abs(error) > BAUD_ERROR_MAX:
        raise ModelError("--baud", f"{baud} baud is {error:+.1%} off at 16 MHz (UBRR0={ubrr} gives "
                         f"{actual:.0f})", "use 115200, 250000, 500000 or 1000000")
    budget = int(baud / BITS_PER_BYTE * period_ms / 1000)
    info = {"frame_bytes": frame_bytes, "period_ms": period_ms, "baud": baud,
            "byte_budget_per_period": budget, "line_load": frame_bytes / budget if budget else float("inf")}
    if frame_bytes > budget:
        need = frame_bytes * BITS_PER_BYTE * 1000 / period_ms
        raise ModelError("--telemetry-period-ms/--baud",
                         f"a {frame_bytes}-byte telemetry frame every {period_ms:g} ms needs {need:.0f} baud, "
                         f"but {baud} baud carries only {budget} bytes per period",
                         f"use a period >= {frame_bytes * BITS_PER_BYTE * 1000 / baud:.1f} ms or a faster baud rate")
    return info


STEP_OPTS = ("-O2", "-Os", "-O3", "-O1")  # what the environment's STEP_OPT may set (firmware/Makefile)


DEFAULT_TELEMETRY_MS = budget.DEFAULT_TELEMETRY_MS   # section 3.6: a frame every 10 ms


def telemetry_period(model, given: int | None = None) -> int:
    """The telemetry period in ms: `given` (--telemetry-period-ms), else the model's I/O map's
    telemetry_ms, else DEFAULT_TELEMETRY_MS."""
    if given is not None:
        return given
    io = getattr(model, "io", None)
    return int(io.telemetry_ms) if getattr(io, "telemetry_ms", None) is not None else DEFAULT_TELEMETRY_MS


def build_firmware(model, gen_dir: pathlib.Path | None = None, build_dir: pathlib.Path | None = None,
                   targets: tuple[str, ...] = ("all",), telemetry_period_ms: int | None = None,
                   baud: int = 115200) -> FirmwareBuild:
    """model: an LnocModel or a model reference (with gen_dir, the name of generated files);
    telemetry_period_ms None: telemetry_period's (the I/O map's, else 10 ms)."""
    step_opt = os.environ.get("STEP_OPT")
    if step_opt is not None and step_opt not in STEP_OPTS:
        raise ModelError("STEP_OPT", f"{step_opt!r} is not an optimisation level for the generated step",
                         f"use one of {', '.join(STEP_OPTS)} (firmware/Makefile's default is -O2), or unset it")
    model, example = model_and_name(model, gen_dir)
    telemetry_period_ms = telemetry_period(model, telemetry_period_ms)
    build_dir = pathlib.Path(build_dir or DEFAULT_BUILD / "firmware" / example).resolve()
    if gen_dir is None:
        gen_dir = generate(model, build_dir / "gen")
    gen_dir = pathlib.Path(gen_dir).resolve()
    for option, path in (("--build-dir", build_dir), ("--gen-dir", gen_dir)):
        if any(c in str(path) for c in " \t#$:;"):
            raise ModelError(option, f"{path} has a space or a character make cannot take in a path",
                             "choose a directory whose path has no spaces, tabs, #, $, : or ;")
    hdr = header.parse(gen_dir / f"{example}.h")
    every = tick.frames_every(telemetry_period_ms, round(F_CPU * hdr.h_seconds))
    if every > 65535:
        raise ModelError("--telemetry-period-ms", f"{telemetry_period_ms} ms is {every} control periods of "
                         f"{hdr.h_seconds * 1e3:g} ms; the firmware counts up to 65,535",
                         f"give 1 .. {int(65535 * hdr.h_seconds * 1e3)} ms")
    schema = io = io_note = None
    if "all" in targets:
        schema, io, io_note = telemetry_files.emit(gen_dir, example, model)
    cflags = f"-DLNOC_TELEMETRY_PERIOD_MS={int(telemetry_period_ms)} -DLNOC_BAUD={int(baud)}UL"
    if f"#define {example.upper()}_OUTPUT_FIRST 1" in (gen_dir / f"{example}.h").read_text():
        cflags += " -DLNOC_OUTPUT_FIRST"   # its step's length varies: the actuators after the output part
    _run(["make", "-s", "-C", str(FIRMWARE_DIR), f"GEN_DIR={gen_dir}", f"MODEL={example}", f"PYTHON={sys.executable}",
          f"BUILD={build_dir}", f"CFLAGS_EXTRA={cflags}", *targets], f"firmware build of {example}")
    return FirmwareBuild(example, gen_dir, build_dir, hdr, build_dir / "lnoc_fw.elf", build_dir / "fw",
                         telemetry_period_ms, baud, schema, model, io, io_note)


def _size_report_module():
    spec = importlib.util.spec_from_file_location("lnoc_size_report", FIRMWARE_DIR / "tools" / "size_report.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def sizes(elf: pathlib.Path, obj_dir: pathlib.Path) -> dict:
    try:
        return _size_report_module().report(str(elf), str(obj_dir))
    except (OSError, subprocess.CalledProcessError) as exc:
        raise ToolError(f"size report of {elf} failed: {exc}") from exc


def check_budgets(report: dict, flash_budget: int | None = None, sram_budget: int | None = None) -> list[str]:
    """Messages for every exceeded budget (empty when it fits); defaults: the UNO's."""
    flash_budget = FLASH_BUDGET if flash_budget is None else flash_budget
    sram_budget = SRAM_BUDGET if sram_budget is None else sram_budget
    problems = []
    if report["flash_bytes"] > flash_budget:
        problems.append(f"flash {report['flash_bytes']} B > {flash_budget} B")
    ram = report["static_ram_bytes"] + report["stack_bytes"]
    if ram > sram_budget:
        problems.append(f"static RAM {report['static_ram_bytes']} B + stack {report['stack_bytes']} B "
                        f"= {ram} B > {sram_budget} B")
    return problems


def build_harness(build_dir: pathlib.Path | None = None, model=None, io=None) -> pathlib.Path:
    """The PIL harness for `model`'s plant (its scenario's: the sympy plant as C, or a registered
    plant) behind the peripherals of `io` (default: the model's I/O map, validated); with no
    model, the reference DC motor of docs/reference-motor.md on the thesis's rig (the replay
    and open-loop uses).  One binary per plant, in build_dir (default build/pil/<plant hash>)."""
    from host_tools.pil import plant as pil_plant

    cp, io, ins, outs = harness_plant(model, io)
    stage = DEFAULT_BUILD.resolve() / "pil" / "plants"
    c_file, tag = pil_plant.write(cp, io, ins, outs, stage / "tmp")
    build_dir = pathlib.Path(build_dir or DEFAULT_BUILD / "pil" / tag).resolve()
    build_dir.mkdir(parents=True, exist_ok=True)
    final = build_dir / "pil_plant.c"
    if not final.exists() or final.read_text() != c_file.read_text():
        final.write_text(c_file.read_text())
    extra = " ".join(str(src) for src, _ in cp.sources)
    inc = " ".join(str(d) for d in cp.include_dirs)
    _run(["make", "-s", "-C", str(PIL_DIR), f"BUILD={build_dir}", f"PLANT_C={final}", f"EXTRA_SRC={extra}",
          f"EXTRA_INC={inc}"], "PIL harness build (gcc + libsimavr)")
    return build_dir / "pil"


def harness_plant(model=None, io=None):
    """(C plant, validated I/O map, controller inputs, controller outputs) the PIL couples."""
    from host_tools.pil import plant as pil_plant
    from host_tools.scenario import Scenario, scenario_of
    from host_tools.sil.cloop_plant import C_PLANTS
    from lnoc_codegen.backends.uno import resolve_io_for
    from lnoc_codegen.compose import compose

    if model is None:
        from lnoc_codegen.iomap import dc_motor_rig, validate_io

        program = SimpleNamespace(inputs=[SimpleNamespace(name="theta")])   # what the motor reads of it
        io = validate_io(io or dc_motor_rig(), ["theta"], ["u"])
        return C_PLANTS["reference_dc_motor"](None, program), io, ["theta"], ["u"]
    program = compose(model)
    ins, outs = [i.name for i in program.inputs], list(program.u_names)
    if io is None:
        io, _ = resolve_io_for(model, model.name, ins, outs)
    sc = scenario_of(model)
    cp = pil_plant.c_plant_for(model, program, sc if isinstance(sc, Scenario) else Scenario())
    if cp.n_u != len(outs):
        raise ModelError("scenario.plant", f"the plant takes {cp.n_u} inputs but the controller has outputs {outs}",
                         "give the plant one input per controller output")
    return cp, io, ins, outs


def symbol_address(elf: pathlib.Path, name: str) -> tuple[int, int]:
    """(data-space address, size) of a RAM symbol."""
    out = _run(["avr-nm", "-S", str(elf)], "avr-nm")
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3] == name:
            return int(parts[0], 16) - 0x800000, int(parts[1], 16)
    raise ToolError(f"symbol {name} not found in {elf}")


def frame_period_ms(telemetry_period_ms: int, h_seconds: float) -> float:
    """The period of the firmware's frames: the telemetry period in whole control periods (at
    least one; tick.frames_every), in ms."""
    period = round(F_CPU * h_seconds)
    ms = round(tick.frames_every(telemetry_period_ms, period) * period * 1e3 / F_CPU, 9)
    return int(ms) if ms == int(ms) else ms


def uart_info(fw: FirmwareBuild) -> dict:
    return check_uart(fw.schema.wire_len, frame_period_ms(fw.telemetry_period_ms, fw.header.h_seconds), fw.baud)


