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
"""
from __future__ import annotations


from lnoc_codegen import ir
from lnoc_codegen.design import Finding

F_CPU = 16_000_000  # Hz, the UNO's crystal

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


def _phase_cycles(program: ir.StepProgram) -> int:
    """The angles and table reads of the phases (the C computes them before the first block)."""
    used = _used_symbols(program)
    cycles = 0
    for ph in program.phases:
        if ph.symbol in used:
            cycles += INT_TO_FLOAT + OP_CYCLES["mul"] + MOVE_PER_FLOP
        if ph.two_level and (ph.sin_symbol in used or ph.cos_symbol in used):   # ir.TWO_LEVEL_DOC, float
            cycles += 4 * TABLE_READ + INT_TO_FLOAT + 7 * OP_CYCLES["mul"] + 4 * OP_CYCLES["add"] + 11 * MOVE_PER_FLOP
        elif ph.split and (ph.sin_symbol in used or ph.cos_symbol in used):    # ir.SPLIT_DOC
            cycles += 4 * TABLE_READ + UDIV16 + 4 * OP_CYCLES["mul"] + 2 * OP_CYCLES["add"] + 6 * MOVE_PER_FLOP
        elif ph.tabulated and (ph.sin_symbol in used or ph.cos_symbol in used):
            cycles += 2 * TABLE_READ
    return cycles


def block_cycles(ops: dict) -> dict:
    """One block's estimate from its `count_program(...)["ops"]` entry:
    {"ops": cycles of + - x / and compares, "calls": of math calls, "overhead": moves, loops, tables,
    "total": their sum}, and for a LayerBlock "learning": the part of "total" that is its learning loop."""
    n_ops = sum(ops[k] for k in OP_CYCLES)
    arith = sum(OP_CYCLES[k] * ops[k] for k in OP_CYCLES)
    arith -= (OP_CYCLES["mul"] - SCALE_CYCLES) * ops.get("scaled", 0)   # x 2^k: an exponent add
    calls = sum(CALL_CYCLES.get(f, CALL_CYCLES["pow"]) * n for f, n in ops["calls"].items())
    n_calls = sum(n for f, n in ops["calls"].items() if f != "copysign")
    overhead = MOVE_PER_FLOP * n_ops + CALL_SETUP * n_calls
    overhead += TABLE_READ * ops.get("table_reads", 0)
    # a layer runs two loops of `iterations` trips: the forward pass and the learning
    overhead += 2 * LOOP_ITERATION * ops.get("iterations", 0)
    out = {"ops": arith, "calls": calls, "overhead": overhead, "total": arith + calls + overhead}
    if "learning" in ops:  # the part of the total that runs when the state advances
        out["learning"] = block_cycles(ops["learning"])["total"] + LOOP_ITERATION * ops.get("iterations", 0)
    return out


def estimate_cycles(program: ir.StepProgram, counts: dict | None = None) -> dict:
    """Estimated ATmega328P cycles of one `<name>_step` at 16 MHz.

    Returns {"blocks": {block: cycles}, "detail": {block: {"ops", "calls", "overhead", "total"}},
    "overhead": cycles outside the blocks' arithmetic (call, state commits, output copies, status),
    "step": cycles per step, "period_cycles": 16e6 h, "load": step / period, "costliest": block,
    "costs": the cycle constants used}.  `counts` is `flops.count_program(program)` (computed
    when None); a LayerBlock's learning loop is counted with the block, as the FLOP counter does."""
    if counts is None:
        from lnoc_codegen.flops import count_program

        counts = count_program(program)
    detail = {name: block_cycles(ops) for name, ops in counts["ops"].items()}
    phases = _phase_cycles(program)
    if detail and phases:  # the angles are computed right after the first block's hook
        first = detail[next(iter(detail))]
        first["overhead"] += phases
        first["total"] += phases
    n_u = len(program.u_names)
    overhead = (STEP_FIXED + PER_STATE * len(program.states) + PER_OUTPUT * len(program.outputs)
                + n_u * (ISFINITE + (OP_CYCLES["cmp"] + MOVE_PER_FLOP if program.u_max > 0 else 0)))
    blocks = {name: d["total"] for name, d in detail.items()}
    step = sum(blocks.values()) + overhead
    period = F_CPU * float(program.h)
    return {"blocks": blocks, "detail": detail, "overhead": overhead, "step": step,
            "period_cycles": round(period), "load": step / period if period > 0 else float("inf"),
            "costliest": max(blocks, key=blocks.get) if blocks else None, "costs": COSTS}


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
