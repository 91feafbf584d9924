"""Cycles per step on the ATmega328P, estimated at generation time.

The estimate prices the operations `flops.count_program` counts per block
(`counts["ops"]`) at the costs measured on the chip (docs: /work/shared/avr-facts.md,
avr-libc's float routines, 16 MHz, including call and return):

    + or -  120     x  130     /  470     <, >, ==  45
    sqrtf 480   expf 2,500   sinf 1,730   cosf 1,750   logf 2,500   atan2f 2,900   tanhf 3,200
    int -> float 50, float -> int 70;  fabsf, negation, copysignf and isfinite inline (a few cycles)
    x by +-2^k 30 (the float build's exponent add, _fastpaths.j2)

and adds what the float routines do not include, calibrated once against
`lnoc bench` (simavr, Timer1) on the shipped examples:

- MOVE_PER_FLOP: moving each operation's operands into the argument registers
  and its result out (4-byte loads and stores through the state, input and stack
  pointers);
- CALL_SETUP: the same for a math call;
- phases: the angle of a phase, (float)(int32_t)count * 2 pi / modulus, is one
  int -> float conversion and one multiplication; sin/cos from a flash table are
  two pgm_read_float;
- loops (LayerBlock): per iteration the loop control and the j-indexed
  addresses (LOOP_ITERATION), each flash-table entry (TABLE_READ); the learning
  loop of the arrays is a second loop of the same trip count;
- per step (STEP_FIXED): the call, prologue and epilogue, the sample counter and
  the phase advances; per scalar state its commit (PER_STATE); per output its copy
  into the output and work structs (PER_OUTPUT); per control signal the
  isfinite() check and, with saturation, the saturated compare.

A Piecewise counts its costliest branch (as the FLOP counter does), so the
estimate leans to the worst case; libm times depend on the argument a little.
The model is per operation, not per example: the same constants for every
program.  `tests/test_budget_estimate.py` checks it against `lnoc bench`.

The same model at the float routines' maxima is the step's worst-case bound
(`step_bound`): every +, -, x, / and libm call at the most cycles the chip took for
it over its input range (lnoc_codegen/data/uno.json, measured by
the command in its "measured" section: an addition that cancels 23 bits takes 298 cycles,
a typical one ~120), every Piecewise -- saturation, the box projection, the dead
zone, the bad-input guard's comparisons -- in its costliest branch, every product by
2^k on its slow path.  `io_budget` adds what the firmware does around the step in
one period (the sensors, the actuators, the telemetry frame or a parameter frame,
the loop's own work and the interrupts that fall into it), from the same file.
"""
from __future__ import annotations

import math

from lnoc_codegen import board, ir, tick
from lnoc_codegen.backends.c.interface import build as interface_of
from lnoc_codegen.design import Finding
from lnoc_codegen.telemetry.rig import rig_schema

F_CPU = board.F_CPU  # Hz, the UNO's crystal
DEFAULT_TELEMETRY_MS = 10   # a frame every 10 ms (section 3.6) when the I/O map's telemetry_ms is None

# measured cycles of the float routines (avr-libc 2.0, avr-gcc 5.4; avr-facts.md)
OP_CYCLES = {"add": 120, "mul": 130, "div": 470, "cmp": 15}  # cmp: against a constant on the bit pattern (_fastpaths.j2)
CALL_CYCLES = {"sqrt": 480, "exp": 2500, "sin": 1730, "cos": 1750, "log": 2500, "atan2": 2900, "tanh": 3200,
               "pow": 5000,  # not measured: about expf + logf, which powf computes
               "copysign": 4}  # inlined by avr-gcc as a sign-bit operation, like fabsf and negation
SCALE_CYCLES = 30  # a product by +-2^k in the float build (LNOC_MUL2K: the exponent byte, a range check)
INT_TO_FLOAT = 50
UDIV16 = 220  # a 16-bit unsigned division and remainder (__udivmodhi4, with the call)
FLOAT_TO_INT = 70

# calibrated against `lnoc bench` (see the module docstring)
MOVE_PER_FLOP = 16  # operand and result moves around each +, -, x, /, compare
CALL_SETUP = 40  # argument and result moves around a math call
TABLE_READ = 12  # pgm_read_float: four lpm and the address
LOOP_ITERATION = 30  # loop counter, compare and branch, j-indexed addresses, the sigma store/load
STEP_FIXED = 300  # call, prologue/epilogue, tick++, phase advances
PER_STATE = 20  # committing a scalar state's next value
PER_OUTPUT = 16  # copying an output into the output (and work) struct
ISFINITE = 10  # isfinite(u) per control signal: inline, a few instructions on the exponent byte

COSTS = {"ops": OP_CYCLES, "calls": CALL_CYCLES, "scale": SCALE_CYCLES, "int_to_float": INT_TO_FLOAT,
         "float_to_int": FLOAT_TO_INT,
         "move_per_flop": MOVE_PER_FLOP, "call_setup": CALL_SETUP, "table_read": TABLE_READ,
         "loop_iteration": LOOP_ITERATION, "step_fixed": STEP_FIXED, "per_state": PER_STATE,
         "per_output": PER_OUTPUT, "isfinite": ISFINITE}

MEASURED = board.FACTS.get("measured", {})
ROUTINES = MEASURED.get("float_routines", {})


def _routine_max(name: str, typical: int) -> int:
    """The measured maximum of a float routine (data/uno.json), the typical cost when not measured."""
    return int(ROUTINES[name]["max"]) if name in ROUTINES else typical


# the prices of the worst case: every routine at its measured maximum over its input range; an
# addition and a subtraction are one routine (__addsf3); a product by 2^k may take the slow path
# (a zero, a subnormal, an overflow: a real multiplication after the exponent test)
WORST_COSTS = dict(COSTS,
                   ops={"add": max(_routine_max("add", 120), _routine_max("sub", 120)),
                        "mul": _routine_max("mul", 130), "div": _routine_max("div", 470),
                        "cmp": OP_CYCLES["cmp"]},   # the fast path is inline integer code
                   calls={**CALL_CYCLES, **{f: _routine_max(f, c) for f, c in CALL_CYCLES.items() if f != "copysign"}},
                   scale=SCALE_CYCLES + _routine_max("mul", 130),
                   int_to_float=_routine_max("int_to_float", INT_TO_FLOAT),
                   float_to_int=_routine_max("float_to_int", FLOAT_TO_INT))


def _used_symbols(program: ir.StepProgram) -> set:
    used = set()
    for b in program.blocks:
        for _, e in b.assigns + b.updates:
            used |= e.free_symbols
        if isinstance(b, ir.LayerBlock):
            used |= set().union(*(e.free_symbols for e in b.forward_exprs()))
            for _, e in b.sums + b.array_updates:
                used |= e.free_symbols
    return used


def _phase_cycles(program: ir.StepProgram, costs: dict = COSTS) -> int:
    """The angles and table reads of the phases (the C computes them before the first block)."""
    used = _used_symbols(program)
    op, i2f = costs["ops"], costs["int_to_float"]
    cycles = 0
    for ph in program.phases:
        if ph.symbol in used:
            cycles += i2f + op["mul"] + MOVE_PER_FLOP
        if ph.two_level and (ph.sin_symbol in used or ph.cos_symbol in used):   # ir.TWO_LEVEL_DOC, float
            cycles += 4 * TABLE_READ + i2f + 7 * op["mul"] + 4 * op["add"] + 11 * MOVE_PER_FLOP
        elif ph.split and (ph.sin_symbol in used or ph.cos_symbol in used):    # ir.SPLIT_DOC
            cycles += 4 * TABLE_READ + UDIV16 + 4 * op["mul"] + 2 * op["add"] + 6 * MOVE_PER_FLOP
        elif ph.tabulated and (ph.sin_symbol in used or ph.cos_symbol in used):
            cycles += 2 * TABLE_READ
    return cycles


def block_cycles(ops: dict, costs: dict = COSTS) -> dict:
    """One block's estimate from its `count_program(...)["ops"]` entry, at `costs` (COSTS, the
    typical cycles; WORST_COSTS, the maxima):
    {"ops": cycles of + - x / and compares, "calls": of math calls, "overhead": moves, loops, tables,
    "total": their sum}, and for a LayerBlock "learning": the part of "total" that is its learning loop."""
    op, call = costs["ops"], costs["calls"]
    n_ops = sum(ops[k] for k in OP_CYCLES)
    arith = sum(op[k] * ops[k] for k in OP_CYCLES)
    arith -= (op["mul"] - costs["scale"]) * ops.get("scaled", 0)   # x 2^k: an exponent add
    calls = sum(call.get(f, call["pow"]) * n for f, n in ops["calls"].items())
    n_calls = sum(n for f, n in ops["calls"].items() if f != "copysign")
    overhead = MOVE_PER_FLOP * n_ops + CALL_SETUP * n_calls
    overhead += TABLE_READ * ops.get("table_reads", 0)
    # a layer runs two loops of `iterations` trips: the forward pass and the learning
    overhead += 2 * LOOP_ITERATION * ops.get("iterations", 0)
    out = {"ops": arith, "calls": calls, "overhead": overhead, "total": arith + calls + overhead}
    if "learning" in ops:  # the part of the total that runs when the state advances
        out["learning"] = block_cycles(ops["learning"], costs)["total"] + LOOP_ITERATION * ops.get("iterations", 0)
    return out


def estimate_cycles(program: ir.StepProgram, counts: dict | None = None, costs: dict = COSTS) -> dict:
    """Estimated ATmega328P cycles of one `<name>_step` at 16 MHz, at `costs` (COSTS: the typical
    cycles of each operation, the estimate; WORST_COSTS: their maxima, the bound of step_bound).

    Returns {"blocks": {block: cycles}, "detail": {block: {"ops", "calls", "overhead", "total"}},
    "overhead": cycles outside the blocks' arithmetic (call, state commits, output copies, status),
    "step": cycles per step (every block: the worst step), "step_mean": the mean step (a gated
    block, ir.Block.every, counted on its share of the steps), "period_cycles": 16e6 h,
    "load": step / period, "load_mean": step_mean / period, "costliest": block,
    "costs": the cycle constants used}.  `counts` is `flops.count_program(program)` (computed
    when None); a LayerBlock's learning loop is counted with the block, as the FLOP counter does."""
    if counts is None:
        from lnoc_codegen.flops import count_program

        counts = count_program(program)
    detail = {name: block_cycles(ops, costs) for name, ops in counts["ops"].items()}
    phases = _phase_cycles(program, costs)
    if detail and phases:  # the angles are computed right after the first block's hook
        first = detail[next(iter(detail))]
        first["overhead"] += phases
        first["total"] += phases
    n_u = len(program.u_names)
    overhead = (STEP_FIXED + PER_STATE * len(program.states) + PER_OUTPUT * len(program.outputs)
                + n_u * (ISFINITE + (OP_CYCLES["cmp"] + MOVE_PER_FLOP if program.u_max > 0 else 0)))
    blocks = {name: d["total"] for name, d in detail.items()}
    step = sum(blocks.values()) + overhead
    every = {b.name: max(1, int(getattr(b, "every", 1))) for b in program.blocks}
    step_mean = round(sum(c / every.get(name, 1) for name, c in blocks.items()) + overhead)
    period = F_CPU * float(program.h)
    return {"blocks": blocks, "detail": detail, "overhead": overhead, "step": step, "step_mean": step_mean,
            "period_cycles": round(period), "load": step / period if period > 0 else float("inf"),
            "load_mean": step_mean / period if period > 0 else float("inf"),
            "costliest": max(blocks, key=blocks.get) if blocks else None, "costs": costs}


def step_bound(program: ir.StepProgram, counts: dict | None = None) -> dict:
    """The step's worst-case cycles: estimate_cycles at WORST_COSTS (see the module docstring)."""
    return estimate_cycles(program, counts, WORST_COSTS)


def _breakdown(ops: dict, d: dict) -> str:
    parts = []
    for f, n in sorted(ops["calls"].items(), key=lambda kv: -CALL_CYCLES.get(kv[0], 0) * kv[1]):
        if f != "copysign":
            parts.append(f"{n} {f}")
    for k, word in (("div", "divisions"), ("mul", "multiplications"), ("add", "additions"), ("cmp", "comparisons")):
        if ops[k]:
            parts.append(f"{ops[k]} {word}")
    if ops.get("iterations"):
        parts.append(f"a loop of {ops['iterations']} iterations")
    return ", ".join(parts)


def budget_findings(program: ir.StepProgram, counts: dict | None = None, fraction: float = 0.8) -> list[Finding]:
    """A warning when the estimated cycles per step exceed `fraction` of the sampling period
    (16e6 h cycles), naming the costliest block and the numbers; [] when it fits."""
    if counts is None:
        from lnoc_codegen.flops import count_program

        counts = count_program(program)
    est = estimate_cycles(program, counts)
    budget = fraction * est["period_cycles"]
    if est["step"] <= budget:
        return []
    name = est["costliest"]
    cyc = est["blocks"][name]
    h_min = est["step"] / (fraction * F_CPU)
    msg = (f"estimated {est['step']:,} cycles per step on the ATmega328P at 16 MHz, {est['load']:.0%} of the "
           f"{est['period_cycles']:,}-cycle period at h = {float(program.h):g} s (budget {fraction:.0%}); "
           f"the costliest block is {name} with {cyc:,} cycles ({cyc / est['step']:.0%}: "
           f"{_breakdown(counts['ops'][name], est['detail'][name])}); "
           f"this step needs h >= {h_min:.3g} s, or a cheaper {name} (divisions and math calls cost most)")
    return [Finding("warning", "budget.cycles", msg)]


# The share of the control period the controller step may take: `lnoc build` refuses more
# (unless --allow-overrun); the rest is for the firmware's own work in each period:
# encoder read, finite and saturation checks, PWM write, statistics, the interrupts (tick,
# encoder, UART), and every LNOC_TELEMETRY_PERIOD_MS a telemetry frame.  Measured in the PIL
# (dc_motor, h = 1 ms, against `lnoc bench`): the timed window from encoder read to PWM write
# is ~870 cycles longer than the step on average (5 % of the period), ~1,270 at worst, and a
# telemetry frame adds ~4,600 cycles to its tick.  A step at the limit therefore makes some
# ticks late -- above all the telemetry ticks -- which the firmware absorbs (the next step
# starts at once; only LNOC_OVERRUN_FAULT_N overruns in a row latch the fault); `lnoc pil`
# shows how late.  95 % refuses what cannot work (every shipped example that overruns is at
# 107 % or more) and keeps the ones that fit (example2, the tightest, at 92 % measured).
# The same share applies to a measured worst step (`lnoc bench`) and to this module's
# estimate: on the shipped examples the estimate is within -2 % .. +3 % of the measured worst
# step, and above it for a network's loop (+19 % on dc_motor_nn), so it needs no extra margin.
STEP_SHARE_MAX = 0.95


def step_budget(cycles: float, period_cycles: float, share_max: float = STEP_SHARE_MAX) -> dict:
    """Whether a step of `cycles` (a measured worst case or an estimate) fits a control period
    of `period_cycles` (16e6 h): {"share": cycles / period, "share_max", "limit_cycles":
    round(share_max * period), "fits": cycles <= limit_cycles}.  A step of exactly the limit fits."""
    limit = round(share_max * period_cycles)
    share = cycles / period_cycles if period_cycles > 0 else float("inf")
    return {"share": share, "share_max": share_max, "limit_cycles": limit, "fits": cycles <= limit}


# --- the firmware's I/O around the step, per period ---------------------------------------------

IO_COSTS = MEASURED.get("io", {})
ISR_ENTRY = 8    # cycles: the interrupt response (4, datasheet) and the instruction it waits for (<= 4)
WAKE = 50        # cycles from the tick interrupt's reti to the loop's first timestamp (wait_tick's tail,
                 # counted in the disassembly): in the period, before the PIL's busy window
DIGITAL_READ = 20  # a pin read and a choice of two float constants (inline; not calibrated)
UART_RING = 128    # bytes the transmit ring holds (firmware/config.h LNOC_TX_RING_SIZE)


def _margin(*routines: str) -> int:
    """What the float routines inside a measured I/O part may take beyond what the calibration
    run saw: each routine's maximum over its mean (data/uno.json)."""
    return sum(int(ROUTINES[r]["max"]) - int(ROUTINES[r]["mean"]) for r in routines if r in ROUTINES)


def _input_cycles(s) -> int:
    read = IO_COSTS["read"]
    offset = _routine_max("add", 120) if getattr(s, "offset", 0) else 0
    if s.kind == "analog":
        return read["analog_fixed"] + s.oversample * read["analog_conversion"] + _margin("uint_to_float", "mul") + offset
    if s.kind == "encoder":
        return read["encoder"] + _margin("int_to_float", "mul") + offset
    return DIGITAL_READ


def _output_cycles(s) -> int:
    post = IO_COSTS["post"]
    base = post["hbridge_stall"] if s.kind == "hbridge" else post["unipolar"]
    return base + _margin("cmp_gt", "cmp_lt", "mul", "float_to_int")


def encoder_edge_rate(io, input_ranges: dict | None = None) -> tuple[float | None, str | None]:
    """(counts per second the encoder can produce, where that bound comes from), (None, None)
    without an encoder; (None, why) when nothing bounds it.  Bounds: the encoder's max_rate, else a
    declared input range of its measured first derivative (the controller input dy1)."""
    enc = [(n, s) for n, s in io.inputs.items() if s.kind == "encoder"]
    if not enc:
        return None, None
    name, s = enc[0]
    if s.max_rate is not None:
        return float(s.max_rate) / abs(s.scale), f"io.inputs.{name}.max_rate = {s.max_rate:g} per s"
    rng = (input_ranges or {}).get("dy1")
    if rng is not None:
        top = max(abs(float(rng[0])), abs(float(rng[1])))
        return top / abs(s.scale), f"input_ranges.dy1 (|{name}'| <= {top:g} per s)"
    return None, (f"io.inputs.{name}: nothing bounds the encoder's count rate (give Encoder(max_rate=...) or an input "
                  f"range of the measured rate, dy1); its interrupt is counted once a period")


def frame_bytes(program: ir.StepProgram, io) -> int:
    """The telemetry frame's bytes on the wire for this controller and I/O map (what lnoc build's
    packer sends; lnoc_codegen.telemetry.rig_schema), without generating the code."""
    iface = interface_of(program.name, inputs=[i.name for i in program.inputs],
                         outputs=[o.name for o in program.outputs], state=[], h_seconds=float(program.h),
                         estimates=[e.name for e in program.estimates()], u=program.u_names,
                         ref0=program.ref0_names, y=program.meta.get("y"),
                         tunables=[{"id": k, "path": t.path, "field": t.name, "lo": t.lo, "hi": t.hi,
                                    "default": t.default} for k, t in enumerate(program.tunables)])
    rates = {n: s.rate_name for n, s in io.inputs.items() if s.rate_name}
    return rig_schema(iface, rates).wire_len


def io_budget(io, step_cycles: float, frame_len: int, period_cycles: int, hardware_cycles: int, divider: int,
              baud: int = 115200, tunables: bool = False, edge_rate: float | None = None, frame: bool = True) -> dict:
    """The cycles of the busiest period around a step of `step_cycles`: {"parts": {...}, "interrupts":
    {source: {"count", "cycles"}}, "io_cycles": all but the step, "total_cycles": the step and
    everything else, "busy_window": the part the PIL times (busy_cycles_max: from the loop's first
    timestamp, without the tick interrupt and the wake-up)}.  The busiest period reads every
    sensor, runs the step, writes every actuator, packs a telemetry frame (unless `frame` is False:
    a period whose frame the firmware sends beside a lighter step) or, with tunables, decodes a
    parameter frame (the costlier of the two), and does the loop's own work; the
    interrupts that fall into it -- the tick's divider matches, the encoder's counts at
    `edge_rate` a second, the UART's bytes -- are counted for the length of the window they fall
    into, which they lengthen (a fixed point)."""
    isr = IO_COSTS["isr"]
    parts = {
        "tick": isr["timer2_compa"]["max"] + ISR_ENTRY + WAKE,
        "read": sum(_input_cycles(s) for s in io.inputs.values()),
        "post": sum(_output_cycles(s) for s in io.outputs.values()),
        "frame": round(IO_COSTS["frame"]["fixed"] + IO_COSTS["frame"]["per_byte"] * frame_len) if frame else 0,
        "params": IO_COSTS["params_poll"] if tunables else 0,
        "loop": IO_COSTS["loop_tunables"] if tunables else IO_COSTS["loop"],
    }
    telemetry = max(parts["frame"], parts["params"])
    base = parts["read"] + step_cycles + parts["post"] + telemetry + parts["loop"]
    byte = baud / 10 / F_CPU   # bytes a cycle, 8N1 (silicon; simavr's 11-bit frames are slower)
    # (rate a cycle, cycles each, the share of the window it can fall into, at most this many)
    sources = {"tick divider": (1 / hardware_cycles if divider > 1 else 0.0, IO_COSTS["divider_match"] + ISR_ENTRY, 1.0, None),
               "encoder": ((edge_rate or 0.0) / F_CPU, isr.get("int0", {"max": 119})["max"] + ISR_ENTRY, 1.0, None),
               "uart tx": (byte, isr["usart_udre"]["max"] + ISR_ENTRY, "outside the step", UART_RING),
               "uart rx": (byte if tunables else 0.0, isr.get("usart_rx", {"max": 59})["max"] + ISR_ENTRY, 1.0, None)}
    if edge_rate is None and any(s.kind == "encoder" for s in io.inputs.values()):
        sources["encoder"] = (0.0, sources["encoder"][1], 1.0, 1)   # unbounded: once a period (a note says so)

    def count(window: float, rate: float, share, cap) -> int:
        span = window - step_cycles - parts["post"] if share == "outside the step" else window
        n = math.floor(max(span, 0.0) * rate) + 1 if rate > 0 else (cap or 0)
        return min(n, cap) if cap else n

    window = base
    for _ in range(200):
        extra = sum(count(window, r, sh, cap) * c for r, c, sh, cap in sources.values())
        if base + extra == window:
            break
        window = base + extra
        if window > 100 * period_cycles:   # the interrupts alone take the CPU
            window = math.inf
            break
    interrupts = {k: {"count": count(window, r, sh, cap) if math.isfinite(window) else None, "cycles_each": c}
                  for k, (r, c, sh, cap) in sources.items() if r > 0 or cap}
    total = parts["tick"] + window
    return {"parts": parts, "telemetry": "params" if parts["params"] > parts["frame"] else "frame",
            "interrupts": interrupts, "busy_window": window, "total_cycles": total,
            "io_cycles": total - step_cycles, "step_cycles": step_cycles}


def _gated_cycles(program: ir.StepProgram, costs: dict) -> tuple[int, int]:
    """(the cycles of the blocks that run only every N-th step (ir.Block.every), the largest N)."""
    every = {b.name: max(1, int(getattr(b, "every", 1))) for b in program.blocks}
    n = max(every.values(), default=1)
    if n < 2:
        return 0, 1
    blocks = estimate_cycles(program, None, costs)["blocks"]
    return sum(c for name, c in blocks.items() if every.get(name, 1) > 1), n


def board_budget(program: ir.StepProgram | None, io, frame_len: int, step_cycles: float, period_cycles: int,
                 hardware_cycles: int, divider: int, baud: int = 115200, tunables: bool = False,
                 input_ranges: dict | None = None, share_max: float = STEP_SHARE_MAX,
                 telemetry_ms: int | None = None) -> dict:
    """The period's budget on the board: the step (`step_cycles`: lnoc bench's worst step or the
    estimate) and the firmware's I/O around it, against the period, and the worst case.

    {"step_cycles", "step_bound_cycles" (the step's bound, None without the program),
     "io_cycles" (all the period holds besides the step, the interrupts included),
     "total_cycles" (step_cycles + io_cycles: what lnoc build holds against share_max of the
     period), "worst_case_cycles" (step_bound_cycles and the I/O around it, whose window holds
     more interrupts: the period's bound), "worst_case_io_cycles",
     "period_cycles", "share", "worst_case_share", "share_max", "fits", "io": io_budget's parts and
     interrupts, "encoder_rate": counts a second (or None) and "notes"}.

    A step with gated blocks (learning every N-th step) is light in N - 1 periods of N; the
    firmware sends a frame in the first period it fits into (firmware/main.c, deferring it up to
    a frame period less one), so with frames at least N periods apart (telemetry_ms, else the I/O
    map's, else 10 ms) the frame goes beside a light step: the busiest period is then the heavier
    of the full step with the I/O but no frame (a parameter poll with tunables) and the light step
    with the frame, and io_cycles is what that period holds besides step_cycles."""
    bound = None
    notes = []
    if program is not None:
        bound = step_bound(program)["step"]
        if bound < step_cycles:   # a measurement above the bound: the bound is wrong, never below it
            notes.append(f"the measured step, {step_cycles:,.0f} cycles, is above its bound {bound:,}: "
                         "the bound takes the measurement")
            bound = step_cycles
    rate, why = encoder_edge_rate(io, input_ranges)
    if rate is None and why:
        notes.append(why)
    # the interrupts that fall into the window depend on its length: counted around each step
    worst_step = bound if bound is not None else step_cycles
    gated, gated_bound, n = 0, 0, 1
    if program is not None:
        gated, n = _gated_cycles(program, COSTS)
        gated_bound = _gated_cycles(program, WORST_COSTS)[0]
    ms = telemetry_ms if telemetry_ms is not None else (getattr(io, "telemetry_ms", None) or DEFAULT_TELEMETRY_MS)
    every = tick.frames_every(ms, period_cycles)
    beside_light = n > 1 and every >= n

    def busiest(step: float, gated_part: float) -> dict:
        """io_budget of the busiest period around `step` (its frame beside a light step if it can be)."""
        full = io_budget(io, step, frame_len, period_cycles, hardware_cycles, divider, baud, tunables, rate,
                         frame=not beside_light)
        if not beside_light:
            return full
        light = io_budget(io, step - gated_part, frame_len, period_cycles, hardware_cycles, divider, baud,
                          tunables, rate)
        return max((full, light), key=lambda b: b["total_cycles"])

    io_b, io_w = busiest(step_cycles, gated), busiest(worst_step, gated_bound)
    total, worst = io_b["total_cycles"], io_w["total_cycles"]
    io_cycles = total - step_cycles
    if beside_light:
        which = "the light step's with the frame" if io_b["step_cycles"] < step_cycles else "the full step's"
        notes.append(f"the learning runs every {n} steps ({gated:,} cycles of the step) and frames are {every} "
                     f"periods apart: the firmware sends each beside a light step; the busiest period is {which}")
    limit = round(share_max * period_cycles)
    return {"step_cycles": round(step_cycles), "step_bound_cycles": None if bound is None else round(bound),
            "io_cycles": round(io_cycles) if math.isfinite(io_cycles) else None,
            "total_cycles": round(total) if math.isfinite(total) else None,
            "worst_case_cycles": round(worst) if math.isfinite(worst) else None,
            "worst_case_io_cycles": round(worst - worst_step) if math.isfinite(worst) else None,
            "period_cycles": period_cycles, "limit_cycles": limit,
            "share": round(total / period_cycles, 4) if math.isfinite(total) else None,
            "worst_case_share": round(worst / period_cycles, 4) if math.isfinite(worst) else None,
            "share_max": share_max, "fits": bool(math.isfinite(total) and total <= limit),
            "io": {"parts": io_b["parts"], "telemetry": io_b["telemetry"], "interrupts": io_b["interrupts"],
                   "frame_bytes": frame_len},
            "encoder_rate": rate, "notes": notes}


def io_phrase(b: dict) -> str:
    """The I/O of a board budget in words: its parts and interrupts with their cycles."""
    p, names = b["io"]["parts"], {"read": "sensors", "post": "checks and actuators", "loop": "loop"}
    words = [f"{names[k]} {p[k]:,}" for k in ("read", "post") if p[k]]
    tel = b["io"]["telemetry"]
    if p[tel]:   # 0: the frame goes beside a lighter step (board_budget's notes)
        words.append(f"{'parameter frame' if tel == 'params' else 'telemetry frame'} {p[tel]:,}"
                     + (f" ({b['io']['frame_bytes']} B)" if tel == "frame" else ""))
    words.append(f"tick {p['tick']:,}")
    words.append(f"loop {p['loop']:,}")
    for k, v in b["io"]["interrupts"].items():
        if v["count"]:
            words.append(f"{k} {v['count']} x {v['cycles_each']}")
    return ", ".join(words)
