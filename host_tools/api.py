"""The host tools' public API: simulate, replay, build firmware, run it in simavr.

Each function takes a model (an LnocModel, or a model reference as the CLI takes it:
a shipped example, path/to/model.py[:function], package.module:function) and returns
the same dict that the command's --json prints.

    host_tools.sil("plant.py", seconds=5)                  -> lnoc sil plant.py --json
    host_tools.replay("plant.py", rows, target="avr-sim")  -> rows of outputs and states
    host_tools.build_firmware("plant.py")                  -> lnoc build plant.py --json
    host_tools.pil("plant.py", seconds=2)                  -> lnoc pil plant.py --json
    host_tools.flash("plant.py", port="/dev/ttyACM0")      -> lnoc flash plant.py --port ... --json
"""
from __future__ import annotations

import math
import pathlib
import tempfile

from host_tools.board import upload
from lnoc_codegen import tick
from lnoc_codegen.errors import CheckFailed, ModelError
from lnoc_codegen.loader import load

TARGETS = ("host-float", "host-double", "python", "avr-sim")


def sil(model, seconds: float | None = None, seed: int = 0, sets=(), variants: bool = True,
        plot: str | None = None) -> dict:
    """Equivalence of the generated C with the reference, the closed loop in the model's
    scenario, the variants beside it; `plot` a PNG path."""
    from host_tools.sil.report import plot as plot_png
    from host_tools.sil.report import sil_report

    if seconds is not None and not (isinstance(seconds, (int, float)) and 0 < seconds <= 600):
        raise ModelError("--seconds", f"{seconds:g} s is out of range",
                         "give 0 < S <= 600 (the Python SIL keeps every sample; use lnoc soak for hours)")
    report, traj = sil_report(model, seconds, seed, variants=variants, sets=sets)
    if plot:
        plot_png(traj, report, str(plot))
    return report


def replay(model, inputs: list[dict], target: str = "host-float", seed: int = 0, sets=()) -> list[dict]:
    """The generated step on recorded controller inputs: one dict per step (outputs, `status`
    -- the step's status bits, lnoc_codegen.ir.STATUS; bad_input where it refused a NaN, inf or
    out-of-range input -- then the states after the step; on avr-sim also `cycles`)."""
    from host_tools.sil.build import generate
    from host_tools.sil.run import replay as replay_host

    if target not in TARGETS:
        raise ModelError("--target", f"unknown target {target!r}", f"use one of {', '.join(TARGETS)}")
    m = load(model, seed=seed, sets=sets)
    if target == "avr-sim":
        from host_tools.pil.replay import replay_avr

        return replay_avr(m, inputs)
    gen = generate(m)
    kind = {"host-float": "float", "host-double": "double", "python": "py"}[target]
    outs, states, status = replay_host(gen, inputs, kind, status=True)
    rows = []
    for i in range(len(inputs)):
        row = {k: float(v[i]) for k, v in outs.items()}
        row["status"] = int(status[i])
        row.update({k: float(v[i]) for k, v in states.items()})
        rows.append(row)
    return rows


def build_firmware(model, gen_dir=None, build_dir=None, telemetry_period_ms: int | None = None, baud: int = 115200,
                   seed: int = 0, sets=(), allow_overrun: bool = False) -> dict:
    """The UNO firmware: flash, static RAM, stack against the budgets, the telemetry's line load,
    and the controller step's cycles against the control period (`budget`, see step_budget):
    StepOverrun (exit 2) before avr-gcc runs when the step does not fit, unless allow_overrun."""
    from host_tools.pil import build, frames, header

    fw_model, name, gen_dir = _generated(model, gen_dir, build_dir, seed, sets)
    hdr = header.parse(gen_dir / f"{name}.h")
    # the cycle and UART checks need only the generated code: before spending time on avr-gcc;
    # the step's cycles first, a property of the model whatever the I/O and the telemetry
    budget = step_budget(fw_model, hdr, gen_dir, build_dir, allow_overrun)
    # the I/O map (the model's, else the thesis's rig for a one-input, one-output controller), checked
    # before anything is built; the frame is made from it; then the step with its I/O in the period
    from lnoc_codegen.backends import uno

    io, io_note = uno.resolve_io(fw_model, hdr.interface)
    telemetry_period_ms = build.telemetry_period(fw_model, telemetry_period_ms)
    schema = frames.schema_for(hdr, io=io)
    frame_len = schema.wire_len
    budget = board_budget(budget, fw_model, hdr, io, frame_len, baud, allow_overrun, telemetry_period_ms)
    uart = build.check_uart(frame_len, build.frame_period_ms(telemetry_period_ms, hdr.h_seconds), baud)
    uart.update(line_share(uart, budget))
    fw = build.build_firmware(fw_model if fw_model is not None else name, gen_dir=gen_dir, build_dir=build_dir,
                              telemetry_period_ms=telemetry_period_ms, baud=baud)
    sizes = build.sizes(fw.elf, fw.obj_dir)
    problems = build.check_budgets(sizes)
    return {"example": name, "elf": str(fw.elf), "hex": str(fw.elf.with_suffix(".hex")),
            "flash_bytes": sizes["flash_bytes"], "flash_budget": build.FLASH_BUDGET,
            "static_ram_bytes": sizes["static_ram_bytes"], "stack_bytes": sizes["stack_bytes"],
            "sram_budget": build.SRAM_BUDGET, "stack_path": sizes["main_path"],
            "stack_isr_path": sizes["isr_path"], "stack_is_lower_bound": sizes["lower_bound"],
            "telemetry": uart, "budget": budget, "io": io.describe({f.name: f.unit for f in schema.fields}), "io_note": io_note,
            "fits": not problems, "problems": problems}


def line_share(uart: dict, budget: dict) -> dict:
    """The firmware holds the UART's transmitter while the step runs (a clean cycle count), so the
    line carries a frame only in the rest of the period: {"bytes_beside_step": ..., "warning": ...}
    when the frame does not fit there (frames are then dropped now and then)."""
    share = budget.get("mean_share", budget.get("step_share", budget.get("share")))
    if not isinstance(share, (int, float)):
        return {}
    # the steps' mean share (the frame goes out over the whole period; a step whose length
    # varies, e.g. learning every 2nd step, leaves the line its mean), and ~5 % more for the
    # loop's own work around it (sensors, actuators, checks)
    beside = int(uart["byte_budget_per_period"] * max(0.0, 1.0 - share - 0.05)) + 2   # + two bytes in flight
    out = {"bytes_beside_step": beside}
    if uart["frame_bytes"] > beside:
        period = uart["period_ms"]
        need = period * uart["frame_bytes"] / max(beside, 1)
        out["warning"] = (f"a {uart['frame_bytes']}-byte frame every {period:g} ms does not fit the "
                          f"{beside} bytes the line carries beside a step of {share:.0%} of the period: frames "
                          f"will be dropped now and then; use --telemetry-period-ms {int(need) + 1} or more")
    return out


# --- the controller step against the control period ------------------------------------------

BENCH_STORE = "bench_cycles.json"  # in a firmware build directory: `lnoc bench`'s results by model hash
OVERRUN_FIX = "raise h, simplify the model (the costliest block first), or pass --allow-overrun"
NEAR_SHARE = 0.8  # above this share of the period (and within the limit) lnoc build warns


class StepOverrun(ModelError):
    """The controller step does not fit the control period (exit 2, before anything is built);
    `budget` is the figures, as build_firmware's report has them."""

    def __init__(self, name: str, budget: dict):
        self.budget = budget
        super().__init__(name, _budget_sentence(budget), _overrun_fix(budget))


def _overrun_fix(b: dict) -> str:
    """OVERRUN_FIX, or when the I/O is what does not fit: the shortest period that holds the step
    and its I/O, and the I/O's costliest part."""
    if "io_cycles" not in b or b["io_cycles"] is None or b["total_cycles"] is None:
        return OVERRUN_FIX
    from lnoc_codegen import budget as cycle_budget

    need = b["total_cycles"] / b["share_max"]
    near = [n for n in tick.nearest(math.ceil(need) - 1) if n >= need] or [math.ceil(need)]
    parts = dict(b["io"]["parts"])
    for k, v in b["io"]["interrupts"].items():
        parts[k] = (v["count"] or 0) * v["cycles_each"]
    part = max(("read", "post", b["io"]["telemetry"], *b["io"]["interrupts"]), key=parts.get)
    what = {"read": f"the sensors' {parts['read']:,} cycles (each ADC conversion ~{cycle_budget.IO_COSTS['read']['analog_conversion']:,}: "
                    "less oversampling)",
            "post": f"the actuators' {parts['post']:,} cycles",
            "frame": f"the telemetry frame's {parts['frame']:,} cycles (fewer fields)",
            "params": f"the parameter frame's {parts['params']:,} cycles",
            "encoder": f"the encoder's {parts.get('encoder', 0):,} cycles of interrupts at {b['encoder_rate'] or 0:,.0f} "
                       "counts a second: fewer counts a unit, or a lower declared top speed",
            }.get(part, f"the {part} interrupts' {parts[part]:,} cycles")
    return (f"raise h to {near[0] / cycle_budget.F_CPU * 1e3:.7g} ms or more, lighten the I/O ({what}) or the step "
            f"(the costliest block first), or pass --allow-overrun")


def _code_sha256(gen_dir: pathlib.Path, name: str) -> str:
    """The digest of the generated step's code, <name>.h and <name>.c (what `lnoc bench` timed)."""
    import hashlib

    digest = hashlib.sha256()
    for suffix in (".h", ".c"):
        path = pathlib.Path(gen_dir) / f"{name}{suffix}"
        digest.update(path.read_bytes() if path.exists() else b"")
        digest.update(b"\0")
    return digest.hexdigest()


def record_bench(fw, result: dict) -> pathlib.Path:
    """Keep `lnoc bench`'s result for fw's generated code (a pil.build.FirmwareBuild) in
    <fw.build_dir>/bench_cycles.json, keyed by the model hash of the header, with the digest
    of the code, so that `lnoc build` uses the measurement for exactly that code."""
    import json
    import os

    path = pathlib.Path(fw.build_dir) / BENCH_STORE
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        doc = {}
    if not isinstance(doc, dict):
        doc = {}
    doc[fw.header.model_hash or "-"] = {
        "example": fw.example, "code_sha256": _code_sha256(fw.gen_dir, fw.example),
        "h_seconds": result["h_seconds"], "period_cycles": result["period_cycles"], "steps": result["steps"],
        "step": result["step"], "blocks": result["blocks"]}
    tmp = path.with_name(f".{path.name}.{os.getpid()}")
    tmp.write_text(json.dumps(doc, indent=2))
    os.replace(tmp, path)
    return path


def _measurement(hdr, gen_dir: pathlib.Path, build_dir) -> tuple[dict, pathlib.Path] | None:
    """`lnoc bench`'s stored result for this exact generated code: in the build directory, or in
    the default one (build/firmware/<name>, where `lnoc bench` builds)."""
    import json

    from host_tools.pil import build

    dirs = [pathlib.Path(build_dir or build.DEFAULT_BUILD / "firmware" / hdr.name).resolve(),
            (build.DEFAULT_BUILD / "firmware" / hdr.name).resolve()]
    digest = None
    for d in dict.fromkeys(dirs):
        path = d / BENCH_STORE
        try:
            entry = json.loads(path.read_text()).get(hdr.model_hash or "-")
        except (OSError, ValueError, AttributeError):
            continue
        digest = digest or _code_sha256(gen_dir, hdr.name)
        try:
            if entry["code_sha256"] == digest and int(entry["step"]["max"]) > 0 and entry["blocks"]:
                return entry, path
        except (KeyError, TypeError, ValueError):
            continue
    return None


def step_budget(fw_model, hdr, gen_dir: pathlib.Path, build_dir=None, allow_overrun: bool = False) -> dict:
    """The step's cycles against the period 16e6 h (lnoc_codegen.budget.step_budget: at most
    STEP_SHARE_MAX of it): `lnoc bench`'s worst step when it measured this exact code, else the
    generation-time estimate.  Raises StepOverrun when the step alone does not fit, unless
    allow_overrun (board_budget then adds the I/O).  Returns {"source": "measured"|"estimate"|None,
    "cycles_max" or "cycles_estimate", "step_cycles", "period_cycles", "share", "share_max", "fits",
    "costliest_block": {"name", "cycles"}, "allowed_overrun", "warning", "mean_share": the mean
    step's share, measured or estimated} (source None, nothing checked: generated files whose model
    is not at hand, never benched)."""
    from lnoc_codegen import budget as cycle_budget

    period = round(cycle_budget.F_CPU * hdr.h_seconds)
    out = {"source": None, "period_cycles": period, "h_seconds": hdr.h_seconds}
    found = _measurement(hdr, gen_dir, build_dir)
    if found is not None:
        entry, path = found
        cycles = int(entry["step"]["max"])
        blocks = {b: int(c["max"]) for b, c in entry["blocks"].items()}
        out.update(source="measured", cycles_max=cycles, bench_steps=entry.get("steps"), measurement=str(path))
        mean = entry["step"].get("mean") if isinstance(entry["step"], dict) else None
    elif fw_model is not None and fw_model.fingerprint() == hdr.model_hash:
        from lnoc_codegen.compose import compose

        est = cycle_budget.estimate_cycles(compose(fw_model))
        cycles = int(est["step"])
        blocks = dict(est["blocks"])
        out.update(source="estimate", cycles_estimate=cycles)
        mean = est["step_mean"]
    else:
        out.update(step_cycles=None, share=None, fits=None, costliest_block=None, allowed_overrun=False,
                   warning=f"{hdr.name}: step cycles not checked against the period: the model of these generated "
                           f"files is not at hand and `lnoc bench` has not measured them")
        return out
    decision = cycle_budget.step_budget(cycles, period)
    costliest = max(blocks, key=blocks.get) if blocks else None
    if isinstance(mean, (int, float)) and mean > 0:   # the line carries bytes over many steps: their mean
        out["mean_share"] = round(float(mean) / period, 4)
    out.update(step_cycles=cycles, share=round(decision["share"], 4), share_max=decision["share_max"],
               fits=decision["fits"],
               costliest_block={"name": costliest, "cycles": blocks[costliest]} if costliest else None,
               allowed_overrun=bool(not decision["fits"] and allow_overrun), warning=None)
    if not decision["fits"]:
        if not allow_overrun:
            raise StepOverrun(hdr.name, out)
        out["warning"] = (f"{hdr.name}: {_budget_sentence(out)}; built anyway (--allow-overrun): on the chip the "
                          f"loop overruns, about {cycle_budget.F_CPU / cycles:.0f} Hz are achievable, and "
                          f"overruns in a row latch the overrun fault (drive off)")
    return out


def board_budget(step: dict, fw_model, hdr, io, frame_len: int, baud: int = 115200,
                 allow_overrun: bool = False, telemetry_ms: int | None = None) -> dict:
    """step_budget's result with the firmware's I/O in the period (lnoc_codegen.budget.board_budget):
    the period holds the step and its I/O within STEP_SHARE_MAX, else StepOverrun naming both
    (unless allow_overrun); the worst case (the step's bound and the I/O) is reported beside,
    with a warning when it is above the period.  Adds "step_cycles", "step_bound_cycles",
    "io_cycles", "total_cycles", "worst_case_cycles", "worst_case_share", "io" and "notes"; "share"
    and "fits" become the step's and the I/O's; "step_share" keeps the step's alone."""
    from lnoc_codegen import budget as cycle_budget
    from lnoc_codegen.compose import compose

    if step["source"] is None:
        return step
    program = compose(fw_model) if fw_model is not None and fw_model.fingerprint() == hdr.model_hash else None
    plan = tick.plan(hdr.h_seconds)
    tunables = bool(hdr.interface.get("tunables"))
    b = cycle_budget.board_budget(program, io, frame_len, step["step_cycles"], plan.period_cycles,
                                  plan.hardware_cycles, plan.divider, baud, tunables,
                                  hdr.interface.get("input_ranges"), telemetry_ms=telemetry_ms)
    out = dict(step, step_share=step["share"], **{k: v for k, v in b.items() if k not in ("share_max",)})
    out["allowed_overrun"] = bool(not b["fits"] and allow_overrun)
    if not b["fits"] and step["fits"]:
        if not allow_overrun:
            raise StepOverrun(hdr.name, out)
        out["warning"] = (f"{hdr.name}: {_budget_sentence(out)}; built anyway (--allow-overrun): on the chip the "
                          f"loop overruns, and overruns in a row latch the overrun fault (actuators safe)")
    elif b["fits"] and b["share"] > NEAR_SHARE:
        out["warning"] = (f"{hdr.name}: the step and its I/O take {b['share']:.0%} of the period ({_cycles_phrase(out)} "
                          f"and {b['io_cycles']:,} of I/O): little room left; check with lnoc pil")
    if b["fits"] and b["worst_case_cycles"] is not None and b["worst_case_cycles"] > plan.period_cycles:
        out["worst_case_warning"] = (
            f"{hdr.name}: the worst case, {b['worst_case_cycles']:,} cycles (the step's bound "
            f"{b['step_bound_cycles']:,}: every float routine at its slowest, and the I/O), is above the "
            f"{plan.period_cycles:,}-cycle period: a period whose operands all take the slow paths overruns")
    return out


def _cycles_phrase(b: dict) -> str:
    if b["source"] == "measured":
        return f"{b['cycles_max']:,} cycles (the worst of {b.get('bench_steps') or '?'} steps lnoc bench measured)"
    return f"{b['cycles_estimate']:,} cycles (estimated; lnoc bench measures it)"


def _budget_sentence(b: dict) -> str:
    from lnoc_codegen.budget import io_phrase

    cb = b["costliest_block"]
    block = f"; the costliest block is {cb['name']} with {cb['cycles']:,} cycles" if cb else ""
    head = (f"the period is {b['period_cycles']:,} cycles (16 MHz x h, h = {b['h_seconds'] * 1e3:g} ms)")
    if "io_cycles" not in b:   # the step alone does not fit
        return (f"the step needs {_cycles_phrase(b)}, but {head}: {b['share']:.0%} of it, above the "
                f"{b['share_max']:.0%} the step may use (the rest is the firmware's I/O and telemetry){block}")
    return (f"the step needs {_cycles_phrase(b)} and its I/O {b['io_cycles']:,} ({io_phrase(b)}): "
            f"{b['total_cycles']:,} cycles, but {head}: {b['share']:.0%} of it, above the {b['share_max']:.0%} a "
            f"period may hold{block}")


def pil(model, seconds: float = 8.0, gen_dir=None, compare_sil: bool = True, seed: int = 0, sets=(),
        telemetry_period_ms: int | None = None, rx_noise_seed: int | None = None) -> dict:
    """The firmware on a simulated ATmega328P against the model's own plant (its scenario's),
    through the peripherals of its I/O map: cycles per step, overruns, sizes, tracking, and the
    SIL beside it.  rx_noise_seed: random bytes on the receive line at its full rate for the whole
    run (RX_NOISE_FRAME_BYTES, then 0x00, over and over), and the summary's "rx_noise" accounts for
    every frame they made: refused by reason, or applied."""
    from host_tools.pil import build, compare
    from host_tools.pil import run as pil_run

    if not (isinstance(seconds, (int, float)) and 0.1 <= seconds <= 600):
        raise ModelError("--seconds", f"{seconds:g} s is out of range",
                         "give 0.1 <= S <= 600 (the PIL needs a few telemetry frames; use lnoc soak for hours)")
    fw_model, name, gen_dir = _generated(model, gen_dir, None, seed, sets)
    if rx_noise_seed is not None and fw_model is not None and not getattr(fw_model, "tunable", None):
        _no_receiver(name)
    fw = build.build_firmware(fw_model if fw_model is not None else name, gen_dir=gen_dir,
                              telemetry_period_ms=telemetry_period_ms)
    sizes = build.sizes(fw.elf, fw.obj_dir)
    noise = None
    if rx_noise_seed is not None:
        if not (fw.schema.meta or {}).get("tunables"):
            _no_receiver(fw.example)
        noise = pil_run.RxNoise(RX_NOISE_MARGIN_S, seconds - RX_NOISE_MARGIN_S, RX_NOISE_FRAME_BYTES, rx_noise_seed)
    r = pil_run.run_pil(fw.example, seconds, fw=fw, rx_noise=noise)
    sil_e = delayed = None
    latency = r.stats["latency_mean"]
    if compare_sil and fw.model is not None and r.stats["steps"] > 0:
        sil_e = compare.sil_mean_abs_error(fw.model, seconds)
        # the SIL delays the input by the PIL's latency, which it can only do within a period: a
        # step and its I/O longer than that overran, which the summary's board failure says
        if latency < r.stats["period_cycles"]:
            delayed = compare.sil_mean_abs_error(fw.model, seconds, latency / build.F_CPU)
    s = pil_run.summarise(r, sizes, sil_e, delayed)
    if noise is not None:
        s["rx_noise"] = pil_run.rx_noise_summary(r, noise)
    return s


def _no_receiver(name: str) -> None:
    raise ModelError("--rx-noise", f"{name} has no tunable parameters, so its firmware does not listen on UART0",
                     'declare some in the model (tunable={"law.T": (lo, hi)})')


RX_NOISE_FRAME_BYTES = 20   # the pattern: 20 random bytes, then 0x00
RX_NOISE_MARGIN_S = 0.02    # no noise in the first and last 20 ms: the receiver is on, and the ring drained


def _generated(model, gen_dir, build_dir, seed, sets):
    """(LnocModel or None, name, directory of the generated C): generated now, or
    already there (gen_dir, where a plain name of the files is enough)."""
    from host_tools.pil import build

    if gen_dir is None:
        m = load(model, seed=seed, sets=sets)
        tick.plan(m.h)   # an h the control tick cannot make is refused before anything is written
        bdir = pathlib.Path(build_dir or build.DEFAULT_BUILD / "firmware" / m.name).resolve()
        return m, m.name, build.generate(m, bdir / "gen")
    m, name = build.model_and_name(model, gen_dir)
    return m, name, pathlib.Path(gen_dir).resolve()


def check_budget(model, baud: int = 115200) -> dict | None:
    """`lnoc check`'s budget of a one-board model: the estimated step and its I/O in the period, the
    worst case (lnoc_codegen.budget.board_budget; the same figures lnoc build holds against the
    period, before anything is generated).  None when the model has no I/O map the firmware can
    take (lnoc build names the field); ModelError("h", ...) when the tick cannot make h."""
    from lnoc_codegen import budget as cycle_budget
    from lnoc_codegen.backends.uno import resolve_io_for
    from lnoc_codegen.compose import compose

    plan = tick.plan(model.h)
    program = compose(model)
    try:
        io, note = resolve_io_for(model, program.name, [i.name for i in program.inputs], list(program.u_names))
    except ModelError:
        return None
    est = cycle_budget.estimate_cycles(program)
    costliest = est["costliest"]
    b = cycle_budget.board_budget(program, io, cycle_budget.frame_bytes(program, io), est["step"], plan.period_cycles,
                                  plan.hardware_cycles, plan.divider, baud, bool(program.tunables),
                                  model.declared_input_ranges([i.name for i in program.inputs]))
    return {"source": "estimate", "cycles_estimate": int(est["step"]), "h_seconds": float(model.h),
            "step_share": round(est["step"] / plan.period_cycles, 4), "tick": plan.describe(),
            "costliest_block": {"name": costliest, "cycles": est["blocks"][costliest]} if costliest else None,
            "allowed_overrun": False, "io_note": note, **b}


# --- the board on a serial port ---------------------------------------------------------------

FLASH_OVER_BUDGET_FIX = ("a smaller model (`lnoc build MODEL` shows where the bytes go), or the generated step "
                         "compiled for size: STEP_OPT=-Os lnoc flash ...")


def flash(target, port: str, seed: int = 0, sets=(), telemetry_period_ms: int | None = None, baud: int = 115200,
          attempts: int = 3, allow_overrun: bool = False) -> dict:
    """A model's firmware (built when needed, as build_firmware builds it: refused over its budget)
    or a .hex/.elf, uploaded through the bootloader of the UNO on `port` (a real one, or the link of
    `lnoc board`) with avrdude, which reads it back to verify.  The port is checked before anything
    is built, the image before anything is sent."""
    upload.check_port(port)
    if not 1 <= attempts <= 99:
        raise ModelError("--attempts", f"{attempts} is outside 1 .. 99", "give 1 .. 99 (avrdude's range)")
    out = {"port": port}
    suffix = pathlib.Path(str(target)).suffix.lower()
    field = suffix[1:].upper() if suffix in (".hex", ".elf") else "HEX"
    with tempfile.TemporaryDirectory(prefix="lnoc_flash_") as tmp:
        if suffix in (".hex", ".elf"):
            path = pathlib.Path(target)
            if not path.is_file():
                raise ModelError(field, f"{target} does not exist", f"give the path of the firmware's {suffix} "
                                 "(lnoc build prints it)")
            hex_path = upload.elf_to_hex(path, pathlib.Path(tmp)) if suffix == ".elf" else path
        else:
            report = build_firmware(target, telemetry_period_ms=telemetry_period_ms, baud=baud, seed=seed, sets=sets,
                                    allow_overrun=allow_overrun)
            if report["problems"]:
                raise CheckFailed(f"{report['example']} is over budget, nothing flashed: "
                                  f"{'; '.join(report['problems'])}. Fix: {FLASH_OVER_BUDGET_FIX}")
            hex_path, out["build"] = pathlib.Path(report["hex"]), report
        out.update({"hex": str(hex_path), **upload.check_image(hex_path, field)})
        out.update(upload.avrdude(hex_path, port, attempts))
    return out
