"""The intermediate form every stage hands to the next: a fixed-step program.

A `StepProgram` is what one call of `<name>_step` does, as an ordered list of
blocks.  Each block assigns signals (sympy expressions over the inputs, the
current state and earlier signals) and gives the next value of the states it
owns.  Semantics, identical in the Python reference and in the emitted C:

1. blocks run in order; a signal may use any input, state or earlier signal;
2. every next-state expression is evaluated on the *current* state and the
   signals of this step;
3. then all states advance at once.

Two kinds of state are not real-valued: the sample counter `tick` and the
reference phases.  A phase is an unsigned 32-bit integer in which 2**32 is one
turn; it advances by a fixed integer increment per step and wraps for free, so
periodic references stay accurate in float for as long as the chip runs.  The
counter k, which only the non-periodic parts of a reference read (a ramp t = k h),
goes on past the 32-bit counter's wrap when they do: `tick` and `tick_base`, a real
that gains 2**32 at each wrap, k = tick_base + tick (2**32 samples are 49.7 days at
1 kHz; tick_base holds multiples of 2**32 exactly, in float for 2**24 wraps).
"""
from __future__ import annotations

import dataclasses
import functools
import json
import math
from dataclasses import dataclass, field

import sympy as sp

TURN = 2**32
TICK_WRAP = 2**32  # the generated step's `tick` counts modulo this; `tick_base` gains it at each wrap
PHASE_TO_RAD = 2.0 * math.pi / TURN

# Status bits of one step (bit i of the value `<name>_step` returns; `<NAME>_<BIT>` in C).
STATUS_BITS = ("saturated", "nonfinite", "bad_input")
STATUS_DOCS = {
    "saturated": "u was clipped to the saturation limit",
    "nonfinite": "the computed u is NaN or infinite",
    "bad_input": "an input was NaN, inf, beyond the float range or outside its declared range: "
                 "refused, state held, u = 0",
}
STATUS = {name: 1 << i for i, name in enumerate(STATUS_BITS)}
FLOAT_MAX = 3.4028234663852886e38  # the largest finite float: inputs beyond it are refused in every build
SAFE_U = 0.0  # what u (and u_raw) are on a step whose input was refused


def status_names(status: int) -> list[str]:
    """The names of the bits set in a step's status, in bit order."""
    return [name for i, name in enumerate(STATUS_BITS) if int(status) >> i & 1]


def input_refused(value: float, bounds: tuple | None = None) -> bool:
    """True when an input must not enter the state, exactly as the generated C tests it:
    outside its declared range [lower, upper] when the model declares one, otherwise NaN,
    +-inf or beyond the float range (|x| > FLOAT_MAX, which is what the chip's float cannot
    hold; a float build sees it as inf)."""
    if bounds is not None:
        return not (bounds[0] <= value <= bounds[1])
    return not (abs(value) <= FLOAT_MAX)


@dataclass(frozen=True)
class Signal:
    """A named real value of one step: an input, an output or an intermediate."""

    name: str
    symbol: sp.Symbol
    doc: str = ""
    unit: str = ""  # printed beside the struct field ("" when the model declares none)


def derivative_unit(unit: str, order: int) -> str:
    """The unit of the order-th time derivative of a signal in `unit`: "m" -> "m/s^2",
    "rad/s" -> "rad/s^2"; "" stays "" (no unit declared)."""
    if not unit or order == 0:
        return unit
    base, power = unit, 0
    if unit.endswith("/s"):
        base, power = unit[:-2], 1
    elif "/s^" in unit and unit.rsplit("/s^", 1)[1].isdigit():
        base, exp = unit.rsplit("/s^", 1)
        power = int(exp)
    power += order
    return f"{base}/s" if power == 1 else f"{base}/s^{power}"


@dataclass(frozen=True)
class State:
    name: str
    symbol: sp.Symbol
    init: float
    doc: str = ""
    estimate: bool = False  # a learnt parameter (telemetry and reports show these)


@dataclass(frozen=True)
class Phase:
    """An integer phase accumulator counting 1/modulus turns.

    When omega h / 2 pi is a rational p/q (q <= 2**16; e.g. 4 pi at 1 kHz is
    1/500 turn a step) the phase counts modulo q in steps of p and is exact
    forever.  Otherwise it counts 2**-32 turns, wrapping for free; the
    frequency is then quantised to 2**-32 turn a step (for 0.5 rad/s at 1 kHz
    a drift below 3e-3 rad an hour against the ideal y_d(t)).
    """

    name: str
    symbol: sp.Symbol  # the angle in rad, in [-pi, pi), readable by every block
    increment: int  # per step, in 1/modulus turns
    omega: float  # the frequency it stands for, rad/s
    modulus: int = TURN
    # sin and cos of the angle read from a table of `modulus` entries (exact
    # phases with modulus % 4 == 0 and <= TABLE_MAX): cos(k) = sin(k + modulus/4)
    sin_symbol: sp.Symbol | None = None
    cos_symbol: sp.Symbol | None = None
    # a 2**-32-turn phase whose sin and cos come from two 256-entry tables instead of sinf/cosf
    # (TWO_LEVEL_DOC): no libm call, the same float operations on every target
    two_level: bool = False
    # an exact phase whose modulus q = q1 q2 is too large for one table: (q1, q2), sin and cos
    # of p = q2 i + j from q1 coarse and q2 fine angles (SPLIT_DOC)
    split: tuple = ()

    @property
    def tabulated(self) -> bool:
        return self.sin_symbol is not None

    def split_tables(self) -> dict:
        """The tables of a split phase: sin of the q1 coarse angles 2 pi i / q1 (and their cos
        when q1 is not a multiple of 4), sin and cos of the q2 fine angles 2 pi j / q."""
        q1, q2 = self.split
        out = {"sin_coarse": [math.sin(2.0 * math.pi * i / q1) for i in range(q1)]}
        if q1 % 4:
            out["cos_coarse"] = [math.cos(2.0 * math.pi * i / q1) for i in range(q1)]
        out["sin_fine"] = [math.sin(2.0 * math.pi * j / self.modulus) for j in range(q2)]
        out["cos_fine"] = [math.cos(2.0 * math.pi * j / self.modulus) for j in range(q2)]
        return out

    def table(self) -> list[float]:
        return [math.sin(2.0 * math.pi * k / self.modulus) for k in range(self.modulus)]

    def sin_cos(self, count: int) -> tuple[float, float]:
        if self.two_level or self.split:   # the reference: the exact sine and cosine of the angle
            a = self.angle(count)
            return math.sin(a), math.cos(a)
        tab = self._table
        return tab[count], tab[(count + self.modulus // 4) % self.modulus]

    @functools.cached_property
    def _table(self) -> list[float]:
        return self.table()

    def angle(self, count: int) -> float:
        return phase_angle(count, self.modulus)

    def advance(self, count: int) -> int:
        return (count + self.increment) % self.modulus


@dataclass(frozen=True)
class Tunable:
    """A parameter that can change while the controller runs (LnocModel.tunable): kept in the
    state as `name` (everything not tunable stays a folded constant), set only through
    <model>_tune, which checks it is finite and within [lo, hi] and recomputes the derived
    constants; `id` addresses it in parameter-write frames (its index)."""

    path: str        # the model field, e.g. "law.T"
    name: str        # its state field, e.g. "tune_law_T"
    symbol: sp.Symbol
    default: float
    lo: float
    hi: float
    unit: str = ""
    doc: str = ""


@dataclass
class Block:
    name: str  # reference, differentiator, law, saturation, aux, pid
    doc: str
    assigns: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    # continuous time: (state, x') pairs, turned into updates by discretise.py
    rates: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    # discrete time: (state, next value); a block with its own scheme fills these directly
    updates: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    scheme: str = "euler"  # how `rates` become `updates`
    # (symbol, expression in the tunable parameters): a constant of this block that depends on
    # tunables, kept in the state and recomputed only when a tunable changes (<model>_tune)
    derived: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    # a block that runs only on some steps: `gate` (a condition on the state and the earlier
    # blocks' signals) true, its signals and updates as usual; false, none of its signals is
    # computed and its states take `else_updates` (state, next value from earlier signals),
    # or hold.  Its signals are its own: no later block reads them.  In C an `if`.
    gate: object = None
    else_updates: list[tuple[sp.Symbol, sp.Expr]] = field(default_factory=list)
    # a gated block's share of the steps: it runs one step in `every` (the cycle budget's mean
    # step, lnoc_codegen/budget.py; the worst step counts it in full)
    every: int = 1

    def assign(self, symbol: sp.Symbol, expr) -> sp.Symbol:
        self.assigns.append((symbol, sp.sympify(expr)))
        return symbol


@dataclass
class StepProgram:
    name: str
    h: float
    inputs: list[Signal]
    outputs: list[Signal]  # each output symbol is assigned by some block
    states: list[State]
    phases: list[Phase]
    blocks: list[Block]
    tick: sp.Symbol  # sample counter as a real (k), for non-periodic parts of t
    u_max: float = 0.0  # saturation limit, 0 when none
    meta: dict = field(default_factory=dict)  # model name, hash, version; names of u, u_raw, ref0 per output;
    # "units": field name -> unit of the inputs and outputs that have one (set from the Signals)
    sensors: dict = field(default_factory=dict)  # input name -> expression in the plant states (for simulation)
    # learning loops for the explicit-Euler check: (label, h * sum K phi^2 over inputs and outputs, damping)
    learning: list = field(default_factory=list)
    # input name -> (lower, upper) the model declares (LnocModel.input_ranges); an input outside
    # it, like a non-finite one, is refused by the step (status bad_input)
    input_ranges: dict = field(default_factory=dict)
    # parameters that can change at run time (Tunable), in id order; their derived constants are
    # the blocks' `derived`; both are states (stored), neither has an update
    tunables: list = field(default_factory=list)

    def __post_init__(self):
        # the units of the input and output fields, by name, for the header's comments
        # and the interface file (both print from meta); absent when none is declared
        units = {s.name: s.unit for s in list(self.inputs) + list(self.outputs) if s.unit}
        if units:
            self.meta["units"] = units

    @property
    def u_names(self) -> list[str]:
        return self.meta.get("u", ["u"])

    @property
    def ref0_names(self) -> list[str]:
        return self.meta.get("ref0", ["ref0"])

    @property
    def u_raw_names(self) -> list[str]:
        return self.meta.get("u_raw", ["u_raw"])

    def reference_outputs(self) -> list[str]:
        """The outputs the reference block assigns (y_d and its derivatives): they depend on
        time only, so a step that refuses its input still computes them."""
        if not self.blocks or self.blocks[0].name != "reference":
            return []
        assigned = {sym for sym, _ in self.blocks[0].assigns}
        return [o.name for o in self.outputs if o.symbol in assigned]

    def inputs_refused(self, values: dict) -> bool:
        """True when any input value (name -> float) must not enter the state (`input_refused`)."""
        return any(input_refused(float(values[i.name]), self.input_ranges.get(i.name)) for i in self.inputs)

    # -- queries ---------------------------------------------------------
    def block(self, name: str) -> Block:
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def state_names(self) -> list[str]:
        return [s.name for s in self.states]

    def estimates(self) -> list[State]:
        return [s for s in self.states if s.estimate]

    def layers(self) -> list:
        return [b for b in self.blocks if isinstance(b, LayerBlock)]

    @property
    def uses_tick(self) -> bool:
        """True when an expression reads the sample counter k (a non-periodic part of y_d): the
        state then carries `tick_base`, TICK_WRAP times the counter's wraps (k = tick_base + tick)."""
        exprs = [e for b in self.blocks for _, e in b.assigns + b.updates]
        for lb in self.layers():
            exprs += lb.forward_exprs() + [e for _, e in lb.sums + lb.array_updates]
        return any(self.tick in e.free_symbols for e in exprs)

    def derived(self) -> list:
        """(symbol, expression in the tunables) of every block, in block order."""
        return [d for b in self.blocks for d in b.derived]

    def validate(self) -> None:
        """Every expression only uses symbols that exist at that point."""
        known = {s.symbol for s in self.inputs} | {s.symbol for s in self.states}
        for lb in self.layers():
            known |= {sym for sym, _ in lb.sums}
        known |= {p.symbol for p in self.phases} | {self.tick}
        known |= {s for p in self.phases if p.tabulated for s in (p.sin_symbol, p.cos_symbol)}
        own = {}   # a gated block's signals, known to it alone
        for b in self.blocks:
            if b.gate is not None:
                missing = sp.sympify(b.gate).free_symbols - known
                if missing:
                    raise ValueError(f"block {b.name}: its gate uses undefined {sorted(map(str, missing))}")
                for sym, expr in b.else_updates:
                    missing = expr.free_symbols - known
                    if missing:
                        raise ValueError(f"block {b.name}: else {sym} uses undefined {sorted(map(str, missing))}")
            local = set(known)
            for sym, expr in b.assigns:
                missing = expr.free_symbols - local
                if missing:
                    raise ValueError(f"block {b.name}: {sym} uses undefined {sorted(map(str, missing))}")
                local.add(sym)
            if b.gate is None:
                known = local
            else:
                own[id(b)] = local
        for b in self.blocks:
            for sym, expr in b.updates:
                missing = expr.free_symbols - own.get(id(b), known)
                if missing:
                    raise ValueError(f"block {b.name}: next {sym} uses undefined {sorted(map(str, missing))}")
        assigned = {s for b in self.blocks for s, _ in b.assigns} | {i.symbol for i in self.inputs}
        assigned |= {sym for lb in self.layers() for sym, _ in lb.sums}
        for o in self.outputs:
            if o.symbol not in assigned:
                raise ValueError(f"output {o.name} is never assigned")

    # -- --dump ----------------------------------------------------------
    def to_json(self) -> str:
        def blk(b: Block):
            return {
                "name": b.name,
                "doc": b.doc,
                "assigns": [[str(s), dump_text(e)] for s, e in b.assigns],
                "updates": [[str(s), dump_text(e)] for s, e in b.updates],
            }

        return json.dumps(
            {
                "name": self.name,
                "h": self.h,
                "u_max": self.u_max,
                "inputs": [i.name for i in self.inputs],
                "outputs": [o.name for o in self.outputs],
                "states": [_fields(s) | {"symbol": str(s.symbol)} for s in self.states],
                "phases": [{k: (str(v) if isinstance(v, sp.Basic) else v) for k, v in _fields(p).items()}
                           for p in self.phases],
                "blocks": [blk(b) for b in self.blocks],
                "meta": self.meta,
                **({"input_ranges": {k: list(v) for k, v in self.input_ranges.items()}} if self.input_ranges else {}),
            },
            indent=1,
        )


def dump_text(expr) -> str:
    """An expression as the --dump shows it: sympy's notation, terms and factors in sympy's
    internal order (its printer sorts every sum and product again, which was most of the time
    of the dump of a model with hundreds of estimates)."""
    if expr.is_Symbol:
        return expr.name
    if expr.is_Float:   # one text per value and precision: the dump repeats a few coefficients
        key = (expr._mpf_, expr._prec)
        if key not in _FLOAT_TEXT:
            _FLOAT_TEXT[key] = sp.sstr(expr)
        return _FLOAT_TEXT[key]
    if expr.is_Atom:
        return sp.sstr(expr)
    if expr.is_Add:
        text = " + ".join(dump_text(a) for a in expr.args)
        return text.replace(" + -", " - ")
    if expr.is_Mul:
        args, sign = list(expr.args), ""
        if _negative(args[0]):
            sign, args = "-", ([-args[0]] if args[0] != -1 else []) + args[1:]
        return sign + "*".join(_dump_factor(a) for a in args)
    if expr.is_Pow:
        return f"{_dump_factor(expr.base)}**{_dump_factor(expr.exp)}"
    return str(expr)   # functions, Piecewise, comparisons: sympy's own text


_FLOAT_TEXT: dict = {}


def _negative(expr) -> bool:
    """A number below zero (expr < 0 without sympy's comparison: the sign of the Float's or the
    Rational's own value)."""
    if expr.is_Float:
        return float(expr) < 0
    if expr.is_Rational:
        return expr.p < 0
    return bool(expr.is_Number and expr < 0)


def _dump_factor(expr) -> str:
    text = dump_text(expr)
    negative = _negative(expr) or expr.is_Mul and text.startswith("-")
    return f"({text})" if expr.is_Add or negative or (expr.is_Rational and not expr.is_Integer) else text


def _fields(obj) -> dict:
    """A flat dataclass's fields by name, as dataclasses.asdict without its deep copy (which
    copies every sympy symbol: a second for the 900 states of a 30-state model)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def phase_angle(phase: int, modulus: int = TURN) -> float:
    """The angle a phase count stands for, exactly as the C does it (in double)."""
    if modulus == TURN:
        signed = ((phase + 2**31) % TURN) - 2**31
        return signed * PHASE_TO_RAD
    signed = phase - modulus if phase >= (modulus + 1) // 2 else phase
    return signed * (2.0 * math.pi / modulus)


def phase_increment(omega: float, h: float) -> int:
    return int(round(omega * h / (2.0 * math.pi) * TURN)) % TURN


TABLE_MAX = 1024  # entries of a sine table (4 bytes each, in flash on the AVR)

TWO_LEVEL_DOC = """sin and cos of a 32-bit phase p (2**-32 turns) from two tables: with p = 2**24 i + 2**16 j + l,
a = 2 pi i / 256, b = 2 pi j / 65536, r = 2 pi l / 2**32 <= 9.6e-5 rad,
    sin(a + b) = sin a cos b + cos a sin b,   cos(a + b) = cos a cos b - sin a sin b,
    sin p = sin(a + b) (1 - r^2 / 2) + cos(a + b) r,   cos p = cos(a + b) (1 - r^2 / 2) - sin(a + b) r,
from sin of 256 coarse angles (cos a quarter turn on) and sin, cos of 256 fine ones (3 KiB of flash).
In double sin r = r - r^3 / 6 and cos r = 1 - r^2 / 2 leave r^5 / 120 <= 7e-23 and r^4 / 24 <= 4e-18,
below double rounding; in float (sin r = r: r^3 / 6 = 1.5e-13 and r^2 / 2 <= 4.6e-9 are below 2^-24)
the error is that of the eight products and six sums, <= 4e-7 (sinf's own is ~6e-8).
The float build drops the r^2 / 2 term (it is below 2^-25, half an ulp at 1) and computes
    sin p = sin(a + b) + cos(a + b) r,   cos p = cos(a + b) - sin(a + b) r:
six products and four sums, whose rounding (<= 10 half-ulps, 3e-7) plus r^2 / 2 <= 4.6e-9
bound the error by 3.1e-7 of the amplitude."""

SPLIT_DOC = """sin and cos of an exact phase p (1/q turns, q = q1 q2 too large for one table) from two tables:
with p = q2 i + j (i < q1, j < q2), a = 2 pi i / q1, b = 2 pi j / q,
    sin p = sin a cos b + cos a sin b,   cos p = cos a cos b - sin a sin b
(cos a a quarter turn on in the coarse table when 4 divides q1): q1 + 2 q2 entries instead of q,
no libm call, exact but for the four products and two sums (<= 6 half-ulps, 3.6e-7 in float,
7e-16 in double); i and j from one 16-bit division."""

SINCOS_DOC = """sin and cos of one angle a (a measured or estimated quantity) that a block needs both of,
computed once: in double by sin and cos; in float from the reference's two-level tables
(TWO_LEVEL_DOC): turns = a / (2 pi), its fraction f = turns - trunc(turns) (exact), the phase
p = 2 f 2^31 in 2^-32 turns, then the tables' six products and four sums, about 1,900 AVR
cycles instead of sinf + cosf (~3,480).  Error: the tables' 3.1e-7, the rounding of a / (2 pi)
(two roundings of 2^-24 relative, 2 pi 1.2e-7 |a| / (2 pi) rad), the phase's truncation
(2 pi 2^-32 rad): <= 3.1e-7 + 1.2e-7 |a|.  |a| >= 2^23, NaN or inf: sinf and cosf."""

SPLIT_MAX = 768  # entries of a split phase's tables, at most (3 KiB, as the two-level tables)


def split_modulus(q: int) -> tuple:
    """(q1, q2) with q1 q2 = q and the fewest table entries (q1, or 2 q1 when 4 does not divide
    q1, plus 2 q2), within SPLIT_MAX; () when q has no such split (a prime, say)."""
    best = ()
    for q2 in range(2, q):
        if q % q2:
            continue
        q1 = q // q2
        size = (q1 if q1 % 4 == 0 else 2 * q1) + 2 * q2
        if size <= SPLIT_MAX and (not best or size < best[0]):
            best = (size, q1, q2)
    return best[1:] if best else ()


def two_level_tables() -> tuple[list, list, list]:
    """(sin 2 pi i / 256, sin 2 pi j / 65536, cos 2 pi j / 65536), i, j < 256."""
    coarse = [math.sin(2.0 * math.pi * i / 256) for i in range(256)]
    fine_sin = [math.sin(2.0 * math.pi * j / 65536) for j in range(256)]
    fine_cos = [math.cos(2.0 * math.pi * j / 65536) for j in range(256)]
    return coarse, fine_sin, fine_cos


def make_phase(name: str, symbol, omega_exact, h: float) -> Phase:
    """Exact rational turns per step when there are, 2**-32 turns otherwise;
    exact phases with a small modulus divisible by 4 read sin/cos from a table, larger ones
    that factor from two (SPLIT_DOC), 2**-32-turn phases from two-level tables (TWO_LEVEL_DOC)."""
    omega = float(omega_exact)
    ratio = sp.nsimplify(sp.sympify(omega_exact) / (2 * sp.pi)) * sp.nsimplify(h)
    if isinstance(ratio, sp.Rational) and 0 < ratio.q <= 2**16:
        q = int(ratio.q)
        s_, c_ = (sp.Symbol(f"sin_{symbol.name}", real=True), sp.Symbol(f"cos_{symbol.name}", real=True))
        if q % 4 == 0 and q <= TABLE_MAX:
            return Phase(name, symbol, int(ratio.p % q), omega, q, s_, c_)
        split = split_modulus(q)
        if split:   # SPLIT_DOC
            return Phase(name, symbol, int(ratio.p % q), omega, q, s_, c_, split=split)
        return Phase(name, symbol, int(ratio.p % q), omega, q)
    s_, c_ = (sp.Symbol(f"sin_{symbol.name}", real=True), sp.Symbol(f"cos_{symbol.name}", real=True))
    return Phase(name, symbol, phase_increment(omega, h), omega, TURN, s_, c_, two_level=True)


@dataclass
class LayerArray:
    """A per-neuron learnt vector (an array in the state struct)."""

    name: str
    element: sp.Symbol  # stands for the j-th element inside loop expressions
    init: list
    doc: str = ""
    estimate: bool = True


@dataclass
class LayerBlock(Block):
    """A single hidden layer evaluated in a loop over const tables, never unrolled.

    sigma_j = body(z; table_j) for j < count, with the tables' j-th entries as the
    symbols of `tables`; `sums` are scalar signals sum_j expr_j; `array_updates`
    give each learnt array's next element value (they may use signals computed by
    later blocks, and are applied when the state advances)."""

    count: int = 0
    tables: dict = field(default_factory=dict)  # name -> (element symbol, values: list of count floats)
    sigma: sp.Symbol | None = None
    body: sp.Expr | None = None  # sigma_j in table elements and signals
    arrays: list = field(default_factory=list)  # [LayerArray]
    sums: list = field(default_factory=list)  # [(signal, expr in sigma, array elements)]
    array_updates: list = field(default_factory=list)  # [(array name, next element expr)]
    # loop-local temporaries computed before sigma_j, in order: [(symbol, expr)] (the body may use them)
    pre: list = field(default_factory=list)

    def sigma_expr(self):
        """sigma_j as one expression in the tables and signals (the temporaries substituted)."""
        e = self.body
        for sym, expr in reversed(self.pre):
            e = e.xreplace({sym: expr})
        return e

    def forward_exprs(self) -> list:
        """Everything one forward iteration evaluates: the temporaries and the body."""
        return [e for _, e in self.pre] + [self.body]
