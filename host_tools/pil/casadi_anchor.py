"""`lnoc bench --vs casadi`: the generated step's own equations as a CasADi SX function, its C
from CasADi's code generator, measured on the simulated ATmega328P beside the generated step.

What the anchor computes.  The StepProgram (lnoc_codegen/ir.py, what `compose` hands the C
backend and pyref.py evaluates) is translated node by node into one CasADi SX function

    <model>_casadi(in, x, p) -> (y, x_next)

- `in`: the controller inputs, then what the IR keeps in integer state that SX cannot hold:
  for each phase the values its expressions read (sin and cos of the phase for a tabulated or
  two-level phase, the angle otherwise) and the tick `k` if used.  The harness passes them:
  they are computed on the host with ir.Phase's own methods (as pyref does) and sent with the
  inputs, so the anchor's timed call does not pay for them while the generated step's does
  (its reference block, which `lnoc bench` reports on its own);
- `x`: the real states the step updates (a layer's learnt arrays element by element);
- `p`: the stored states it reads and never updates (tunables and their derived constants);
- `y`: every output of the step; `x_next`: the next value of `x`.
Blocks run in order; every next state is evaluated on the current state (SX is functional,
so ir.py's semantics hold by construction).  A LayerBlock's loop over its flash tables is
unrolled (SX has no loops): the table values become constants, the sums run j = 0, 1, ...
as pyref's and the C's loops add.  Not in the anchor: the input check (a refused input;
the replayed inputs are all accepted, `check_accepted`) and the status bits.

The harness (casadi_bench.c) double-buffers x (the call writes x_next into the other buffer,
then the two pointers swap: no copy) and times the call with Timer1 exactly as firmware/replay.c
times `<model>_step`.  Flags: the firmware Makefile's own (`make --eval` prints them), with
-Werror dropped for CasADi's file alone (its functions leave iw, w and mem unused).
"""
from __future__ import annotations

import ctypes
import dataclasses
import functools
import hashlib
import json
import math
import pathlib
import shlex
import struct
import subprocess
import tempfile

import numpy as np
import sympy as sp
from sympy.core.relational import Relational

from lnoc_codegen import ir
from lnoc_codegen.errors import ModelError, ToolError

from . import build

HARNESS_C = build.PIL_DIR / "casadi_bench.c"   # package data beside the PIL harness
FIRMWARE_SOURCES = ("uart.c", "timing.c")   # the replay build's own UART and Timer1
REQUEST_MAX = 60          # pil.c: a request must fit simavr's 64-byte UART FIFO
HELLO = 5                 # 5A 52 n_in n_out n_x
CODEGEN_OPTIONS = {"casadi_real": "float", "casadi_int": "int", "with_header": True}  # int: 16 bits on the AVR
HOST_CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared"]


# --- sympy -> CasADi SX ---------------------------------------------------------------------

def _casadi():
    import casadi
    return casadi


def _functions(ca) -> dict:
    """sympy function classes -> CasADi operations (one-argument unless stated)."""
    return {sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
            sp.atan: ca.atan, sp.atan2: ca.atan2, sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
            sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs, sp.sign: ca.sign, sp.floor: ca.floor,
            sp.ceiling: ca.ceil}


def _relations(ca) -> dict:
    return {sp.StrictLessThan: ca.lt, sp.LessThan: ca.le, sp.StrictGreaterThan: ca.gt,
            sp.GreaterThan: ca.ge, sp.Equality: ca.eq, sp.Unequality: ca.ne}


class _Translator:
    """One sympy expression tree -> one SX expression, memoised by node so that a
    subexpression sympy shares is one SX node (CasADi's codegen then computes it once)."""

    def __init__(self, where: str):
        self.ca = _casadi()
        self.where = where
        self.funcs = _functions(self.ca)
        self.rels = _relations(self.ca)

    def __call__(self, expr, env: dict):
        memo = {}

        def walk(e):
            if e not in memo:
                memo[e] = self._node(e, walk, env)
            return memo[e]

        return walk(sp.sympify(expr))

    def _node(self, e, walk, env):
        ca = self.ca
        if isinstance(e, sp.Symbol):
            return env[e]
        if e is sp.true or e is sp.false:
            return float(bool(e))
        if e.is_Number or isinstance(e, sp.NumberSymbol):
            return float(e)
        if isinstance(e, sp.Add):
            return functools.reduce(lambda a, b: a + b, [walk(a) for a in e.args])
        if isinstance(e, sp.Mul):
            return functools.reduce(lambda a, b: a * b, [walk(a) for a in e.args])
        if isinstance(e, sp.Pow):
            return self._pow(walk(e.base), e.exp, walk)
        if isinstance(e, sp.Piecewise):
            out = None
            for value, cond in reversed(e.args):
                v = walk(value)
                out = v if cond is sp.true or out is None else ca.if_else(walk(cond), v, out)
            return out
        if isinstance(e, Relational) and type(e) in self.rels:
            return self.rels[type(e)](walk(e.lhs), walk(e.rhs))
        if isinstance(e, (sp.And, sp.Or)):
            op = ca.logic_and if isinstance(e, sp.And) else ca.logic_or
            return functools.reduce(op, [walk(a) for a in e.args])
        if isinstance(e, sp.Not):
            return ca.logic_not(walk(e.args[0]))
        if isinstance(e, (sp.Min, sp.Max)):
            op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            return functools.reduce(op, [walk(a) for a in e.args])
        if type(e).__name__ == "copysign":
            return ca.copysign(walk(e.args[0]), walk(e.args[1]))
        if e.func in self.funcs:
            return self.funcs[e.func](*[walk(a) for a in e.args])
        raise ModelError(self.where, f"{type(e).__name__} ({e}) has no CasADi counterpart in the anchor",
                         "bench this model without --vs casadi, or add the operation to "
                         "host_tools/pil/casadi_anchor.py")

    def _pow(self, base, exp, walk):
        ca = self.ca
        if exp == -1:
            return 1.0 / base
        if exp == sp.Rational(1, 2):
            return ca.sqrt(base)
        if exp == -sp.Rational(1, 2):
            return 1.0 / ca.sqrt(base)
        if exp == 2:
            return base ** 2   # CasADi: OP_SQ, printed casadi_sq(x) = x*x
        return base ** (int(exp) if exp.is_Integer else walk(exp))


@dataclasses.dataclass
class Anchor:
    """The CasADi function of one model's step and what its vectors hold, by name."""

    program: ir.StepProgram
    function: object              # casadi.Function (in, x, p) -> (y, x_next)
    inputs: list[str]             # `in`: controller inputs, then the harness-driven values
    driven: list[tuple]           # (phase or None for the tick, "sin" | "cos" | "angle" | "tick")
    states: list[str]             # `x`
    x0: list[float]
    held: list[str]               # `p`
    p0: list[float]
    outputs: list[str]            # `y`

    @property
    def name(self) -> str:
        return f"{self.program.name}_casadi"

    def describe(self) -> str:
        """One line: what the function takes and what the harness passes it."""
        drv = self.inputs[len(self.program.inputs):]
        passed = f"; passed by the harness, outside the timed call: {', '.join(drv)}" if drv else ""
        held = f"; p: {', '.join(self.held)} (stored, never updated)" if self.held else ""
        return (f"{self.name}(in[{len(self.inputs)}], x[{len(self.states)}], p[{len(self.held)}]) -> "
                f"(y[{len(self.outputs)}], x_next[{len(self.states)}]){passed}{held}")


def _driven(program: ir.StepProgram, used: set) -> list[tuple]:
    """What the IR keeps in integer state that the expressions read, in a fixed order."""
    out = []
    for ph in program.phases:
        if ph.tabulated:
            out += [(ph, kind) for kind, sym in (("sin", ph.sin_symbol), ("cos", ph.cos_symbol)) if sym in used]
        if ph.symbol in used:
            out.append((ph, "angle"))
    if program.tick in used:
        out.append((None, "tick"))
    return out


def _driven_symbol(program, item):
    ph, kind = item
    return {"sin": getattr(ph, "sin_symbol", None), "cos": getattr(ph, "cos_symbol", None),
            "angle": getattr(ph, "symbol", None), "tick": program.tick}[kind]


def _all_exprs(program: ir.StepProgram) -> list:
    exprs = [e for b in program.blocks for _, e in b.assigns + b.updates]
    for lb in program.layers():
        exprs += lb.forward_exprs() + [e for _, e in lb.sums] + [e for _, e in lb.array_updates]
    return exprs


def translate(program: ir.StepProgram) -> Anchor:
    """The step as a CasADi SX function (module docstring); ModelError for what it cannot hold."""
    ca = _casadi()
    used = set().union(*[e.free_symbols for e in _all_exprs(program)])
    driven = _driven(program, used)
    in_syms = [i.symbol for i in program.inputs] + [_driven_symbol(program, d) for d in driven]
    updated = {s for b in program.blocks for s, _ in b.updates}
    x_states = [s for s in program.states if s.symbol in updated]
    held = [s for s in program.states if s.symbol not in updated]
    arrays = [(lb, a) for lb in program.layers() for a in lb.arrays]
    n_x = len(x_states) + sum(lb.count for lb, _ in arrays)
    u, x, p = ca.SX.sym("in", len(in_syms)), ca.SX.sym("x", n_x), ca.SX.sym("p", len(held))
    env = {sym: u[k] for k, sym in enumerate(in_syms)}
    env.update({s.symbol: x[k] for k, s in enumerate(x_states)})
    env.update({s.symbol: p[k] for k, s in enumerate(held)})
    offset, array_x = len(x_states), {}
    for lb, a in arrays:
        array_x[a.name] = [x[offset + j] for j in range(lb.count)]
        offset += lb.count
    layers, nxt = [], {}
    for b in program.blocks:
        tr = _Translator(f"{b.name} block")
        if isinstance(b, ir.LayerBlock):
            layers.append(_UnrolledLayer(b, tr, array_x, env))
            continue
        if b.gate is not None:   # ir.Block.gate: its next values where the gate holds, else_updates or held
            gate, own = tr(b.gate, env), dict(env)
            for target, expr in b.assigns:   # its signals are its own: no later block reads them
                own[target] = tr(expr, own)
            other = dict(b.else_updates)
            for target, expr in b.updates:
                nxt[target] = _Gated(tr, gate, expr, own, other.get(target, target))
            continue
        for target, expr in b.assigns:
            env[target] = tr(expr, env)
        for target, expr in b.updates:
            nxt[target] = (tr, expr)
    x_next = [nxt[s.symbol](env) if isinstance(nxt[s.symbol], _Gated) else nxt[s.symbol][0](nxt[s.symbol][1], env)
              for s in x_states]
    for lb, a in arrays:
        x_next += next(layer.updated(a.name, env) for layer in layers if layer.block is lb)
    y = [env[o.symbol] for o in program.outputs]
    fn = ca.Function(f"{program.name}_casadi", [u, x, p], [ca.vertcat(*y), ca.vertcat(*x_next)],
                     ["in", "x", "p"], ["y", "x_next"])
    init = _initial_state(program)
    names = [s.name for s in x_states] + [f"{a.name}_{j}" for lb, a in arrays for j in range(lb.count)]
    x0 = [init[s.symbol] for s in x_states] + [float(v) for lb, a in arrays for v in a.init]
    return Anchor(program, fn, [i.name for i in program.inputs] + [_driven_name(d) for d in driven], driven,
                  names, x0, [s.name for s in held], [init[s.symbol] for s in held],
                  [o.name for o in program.outputs])


class _Gated:
    """A gated block's next value of one state: if_else(gate, its update, the else value)."""

    def __init__(self, tr, gate, expr, own: dict, other):
        self.tr, self.gate, self.expr, self.own, self.other = tr, gate, expr, own, other

    def __call__(self, env: dict):
        ran = self.tr(self.expr, {**env, **self.own})
        return self.tr.ca.if_else(self.gate, ran, self.tr(self.other, env))


def _driven_name(item) -> str:
    ph, kind = item
    return "k" if ph is None else f"{kind}_{ph.name}"


def _initial_state(program: ir.StepProgram) -> dict:
    """Every state's value after <model>_init, derived constants included (pyref's reset)."""
    from lnoc_codegen.pyref import ReferenceStep

    return dict(ReferenceStep(program).state)


class _UnrolledLayer:
    """A LayerBlock's loop, unrolled: per neuron j the tables' j-th entries as constants, the
    learnt arrays' j-th elements from x, the loop temporaries, then sigma_j; the sums add
    j = 0, 1, ... left to right (pyref's _Layer, the emitted loop)."""

    def __init__(self, block: ir.LayerBlock, tr: _Translator, array_x: dict, env: dict):
        self.block, self.tr = block, tr
        self.local = []
        for j in range(block.count):
            loc = dict(env)
            loc.update({sym: float(vals[j]) for sym, vals in block.tables.values()})
            loc.update({a.element: array_x[a.name][j] for a in block.arrays})
            for sym, expr in block.pre:
                loc[sym] = tr(expr, loc)
            loc[block.sigma] = tr(block.body, loc)
            self.local.append(loc)
        for sym, expr in block.sums:
            terms = [tr(expr, loc) for loc in self.local]
            env[sym] = functools.reduce(lambda a, b: a + b, terms)

    def updated(self, array: str, env: dict) -> list:
        """Each element's next value; the update may read signals of later blocks (env now)."""
        expr = dict(self.block.array_updates)[array]
        return [self.tr(expr, {**env, **loc}) for loc in self.local]


# --- the inputs the anchor is driven with ---------------------------------------------------

def check_accepted(program: ir.StepProgram, inputs: list[dict]) -> None:
    """The anchor has no input check: every replayed input must be one the step accepts."""
    for k, row in enumerate(inputs):
        if program.inputs_refused(row):
            raise ModelError(f"inputs[{k}]", "the generated step refuses this input (NaN, inf or out of its "
                             "declared range) and the CasADi anchor has no input check",
                             "replay a recorded sequence of accepted inputs")


def anchor_inputs(anchor: Anchor, inputs: list[dict]) -> np.ndarray:
    """(steps, len(anchor.inputs)): the controller inputs and, per step, the phase values and
    tick exactly as pyref computes them (ir.Phase.sin_cos / angle on the integer count)."""
    program = anchor.program
    check_accepted(program, inputs)
    counts = {ph.name: 0 for ph in program.phases}
    rows = []
    for k, row in enumerate(inputs):
        vals = [float(row[i.name]) for i in program.inputs]
        for ph, kind in anchor.driven:
            if ph is None:
                vals.append(float(k))
            elif kind == "angle":
                vals.append(ph.angle(counts[ph.name]))
            else:
                vals.append(ph.sin_cos(counts[ph.name])[0 if kind == "sin" else 1])
        rows.append(vals)
        counts = {ph.name: ph.advance(counts[ph.name]) for ph in program.phases}
    return np.array(rows, dtype=float).reshape(len(inputs), len(anchor.inputs))


# --- CasADi's C -----------------------------------------------------------------------------

def generate_c(anchor: Anchor, out_dir: pathlib.Path, real: str = "float") -> pathlib.Path:
    """CasADi's code generator writes <name>.c and <name>.h into out_dir (rewritten only when
    the text changes, so the build cache sees unchanged code); returns the .c."""
    ca = _casadi()
    out_dir.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(f"{anchor.name}.c", {**CODEGEN_OPTIONS, "casadi_real": real})
    cg.add(anchor.function)
    with tempfile.TemporaryDirectory(prefix="lnoc_casadi_") as tmp:
        cg.generate(tmp + "/")
        for suffix in (".c", ".h"):
            text = (pathlib.Path(tmp) / f"{anchor.name}{suffix}").read_text()
            dest = out_dir / f"{anchor.name}{suffix}"
            if not dest.exists() or dest.read_text() != text:
                dest.write_text(text)
    return out_dir / f"{anchor.name}.c"


def _c_floats(values: list[float]) -> str:
    return ", ".join(repr(float(v)) for v in values) or "0.0"


def write_config(anchor: Anchor, out_dir: pathlib.Path) -> pathlib.Path:
    """anchor_config.h: which function the harness calls, its vector sizes (CasADi's header's
    SZ_ macros) and the initial x and p, from this module: the one source of both."""
    n = anchor.name
    lines = [f"/* The CasADi anchor of {anchor.program.name} for casadi_bench.c.  Written by "
             "host_tools/pil/casadi_anchor.py; do not edit. */",
             "#ifndef LNOC_ANCHOR_CONFIG_H", "#define LNOC_ANCHOR_CONFIG_H", f'#include "{n}.h"',
             f"#define ANCHOR_FN {n}", f"#define ANCHOR_N_IN {len(anchor.inputs)}",
             f"#define ANCHOR_N_OUT {len(anchor.outputs)}", f"#define ANCHOR_N_X {len(anchor.states)}",
             f"#define ANCHOR_N_P {len(anchor.held)}",
             *(f"#define ANCHOR_SZ_{k} {n}_SZ_{k}" for k in ("ARG", "RES", "IW", "W")),
             f"static const casadi_real anchor_x0[] = {{{_c_floats(anchor.x0)}}};",
             f"static const casadi_real anchor_p0[] = {{{_c_floats(anchor.p0)}}};", "#endif", ""]
    path = out_dir / "anchor_config.h"
    text = "\n".join(lines)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return path


# --- host build (double): the translation against pyref --------------------------------------

class HostAnchor:
    """CasADi's C of the anchor compiled with gcc in double and called through ctypes, its
    state held here: the translation's check against pyref, without the chip."""

    def __init__(self, anchor: Anchor, out_dir: pathlib.Path | None = None):
        self.anchor = anchor
        out_dir = pathlib.Path(out_dir or build.DEFAULT_BUILD / "casadi" / anchor.program.name / "host")
        c_file = generate_c(anchor, out_dir, real="double")
        tag = hashlib.sha256(c_file.read_bytes()).hexdigest()[:10]
        so = out_dir / f"lib{anchor.name}_{tag}.so"
        if not so.exists():
            build._run(["gcc", *HOST_CFLAGS, str(c_file), "-o", str(so), "-lm"], "host build of the CasADi anchor")
        self._lib = ctypes.CDLL(str(so))
        self._fn = getattr(self._lib, anchor.name)
        sizes = {k: getattr(anchor.function, f"sz_{k}")() for k in ("arg", "res", "iw", "w")}
        self._w = (ctypes.c_double * max(1, sizes["w"]))()
        self._iw = (ctypes.c_int * max(1, sizes["iw"]))()   # casadi_int = int
        self._arg = (ctypes.POINTER(ctypes.c_double) * sizes["arg"])()
        self._res = (ctypes.POINTER(ctypes.c_double) * sizes["res"])()

    def run(self, inputs: list[dict]) -> tuple[dict, dict]:
        """(outputs, states after each step) over the sequence, arrays by name."""
        a = self.anchor
        u_rows = anchor_inputs(a, inputs)
        vec = lambda n, vals=(): (ctypes.c_double * max(1, n))(*vals)  # noqa: E731
        u, y = vec(len(a.inputs)), vec(len(a.outputs))
        x, x_next, p = vec(len(a.states), a.x0), vec(len(a.states)), vec(len(a.held), a.p0)
        outs = np.zeros((len(inputs), len(a.outputs)))
        states = np.zeros((len(inputs), len(a.states)))
        for k, row in enumerate(u_rows):
            u[:len(row)] = row.tolist()
            for i, buf in enumerate((u, x, p)):
                self._arg[i] = ctypes.cast(buf, ctypes.POINTER(ctypes.c_double))
            for i, buf in enumerate((y, x_next)):
                self._res[i] = ctypes.cast(buf, ctypes.POINTER(ctypes.c_double))
            if self._fn(self._arg, self._res, self._iw, self._w, 0) != 0:
                raise ToolError(f"{a.name} returned an error at step {k}")
            outs[k], states[k] = y[:len(a.outputs)], x_next[:len(a.states)]
            x, x_next = x_next, x
        return ({n: outs[:, i] for i, n in enumerate(a.outputs)}, {n: states[:, i] for i, n in enumerate(a.states)})


# --- AVR build and simavr run ---------------------------------------------------------------

@dataclasses.dataclass
class AvrAnchor:
    anchor: Anchor
    build_dir: pathlib.Path
    elf: pathlib.Path

    @property
    def obj_dir(self) -> pathlib.Path:
        return self.build_dir / "obj"


@functools.lru_cache(maxsize=None)
def firmware_flags(build_dir: str, model: str) -> tuple[list[str], list[str], list[str], list[str]]:
    """(flags for CasADi's C, for the harness and firmware sources, link flags, libraries): the
    firmware Makefile's replay-build flags, printed by make itself so they cannot drift; CasADi's
    step gets the generated step's (CFLAGS_STEP)."""
    rule = ('lnoc-anchor-flags: ; @echo "$(CFLAGS_STEP) $(REPLAY_FLAGS)|$(CFLAGS_FW) $(REPLAY_FLAGS)'
            '|$(LDFLAGS)|$(LDLIBS)"')
    out = build._run(["make", "-s", "-C", str(build.FIRMWARE_DIR), "--eval", rule, "lnoc-anchor-flags",
                      f"GEN_DIR={build_dir}", f"MODEL={model}"], "reading the firmware's compiler flags")
    common, fw, ld, libs = (shlex.split(part) for part in out.strip().split("|"))
    # CasADi's functions leave their iw, w and mem arguments unused: a warning, not an error
    return [f for f in common if f != "-Werror"], fw, ld, libs


def build_avr(anchor: Anchor, build_dir: pathlib.Path | None = None) -> AvrAnchor:
    """CasADi's C (casadi_real = float, casadi_int = int: 16 bits) and casadi_bench.c with the
    replay build's UART and timer, compiled with the firmware's flags into build_dir (default
    build/casadi/<model>); rebuilt only when a source or a flag changes."""
    build_dir = pathlib.Path(build_dir or build.DEFAULT_BUILD / "casadi" / anchor.program.name).resolve()
    if any(c in str(build_dir) for c in " \t#$:;"):
        raise ModelError("--out", f"{build_dir} has a character make cannot take in a path",
                         "run from a directory whose path has no spaces, tabs, #, $, : or ;")
    _check_frame(anchor)
    c_file = generate_c(anchor, build_dir)
    config = write_config(anchor, build_dir)
    cas_flags, fw_flags, ld_flags, libs = firmware_flags(str(build_dir), anchor.name)
    sources = [(c_file, cas_flags), (HARNESS_C, fw_flags)]
    sources += [(build.FIRMWARE_DIR / s, fw_flags) for s in FIRMWARE_SOURCES]
    stamp = hashlib.sha256(json.dumps([[p.read_text(), f] for p, f in sources] + [config.read_text(), ld_flags, libs])
                           .encode()).hexdigest()
    elf, stamp_file = build_dir / "casadi_bench.elf", build_dir / "casadi_bench.stamp"
    if elf.exists() and stamp_file.exists() and stamp_file.read_text() == stamp:
        return AvrAnchor(anchor, build_dir, elf)
    obj_dir = build_dir / "obj"
    obj_dir.mkdir(parents=True, exist_ok=True)
    objs = []
    for src, flags in sources:
        obj = obj_dir / (src.stem + ".o")
        build._run(["avr-gcc", *flags, "-I", str(build_dir), "-c", str(src), "-o", str(obj)],
                   f"avr-gcc of {src.name} (CasADi anchor of {anchor.program.name})", cwd=build.FIRMWARE_DIR)
        objs.append(str(obj))
    build._run(["avr-gcc", *ld_flags, *objs, *libs, "-o", str(elf)],
               f"link of the CasADi anchor of {anchor.program.name}")
    stamp_file.write_text(stamp)
    return AvrAnchor(anchor, build_dir, elf)


def _check_frame(anchor: Anchor) -> None:
    if 1 + 4 * len(anchor.inputs) > REQUEST_MAX:
        raise ModelError("inputs", f"the anchor takes {len(anchor.inputs)} values a step ({', '.join(anchor.inputs)}): "
                         f"more than the {(REQUEST_MAX - 1) // 4} one replay request carries",
                         "bench this model without --vs casadi")
    if max(len(anchor.outputs), len(anchor.states)) > 255:
        raise ModelError("states", f"{len(anchor.states)} states and {len(anchor.outputs)} outputs: the "
                         "harness's hello counts up to 255", "bench this model without --vs casadi")


def run_avr(avr: AvrAnchor, inputs: list[dict]) -> tuple[dict, dict, np.ndarray]:
    """(outputs, states after each step, cycles of each timed call) on the simulated chip."""
    a = avr.anchor
    rows = anchor_inputs(a, inputs)
    n_in, n_out, n_x = len(a.inputs), len(a.outputs), len(a.states)
    resp_len = 1 + 4 * (n_out + n_x) + 2
    req = b"".join(b"\xA5" + struct.pack(f"<{n_in}f", *map(_float32, r)) for r in rows)
    pil = build.build_harness()
    with tempfile.TemporaryDirectory(prefix="lnoc_casadi_") as tmp:
        reqf, outf = pathlib.Path(tmp) / "req.bin", pathlib.Path(tmp) / "uart.bin"
        reqf.write_bytes(req)
        seconds = 1.0 + len(rows) * 0.012
        p = subprocess.run([str(pil), "--elf", str(avr.elf), "--seconds", repr(seconds), "--replay", str(reqf),
                            "--req-len", str(1 + 4 * n_in), "--resp-len", str(resp_len), "--uart", str(outf)],
                           capture_output=True, text=True)
        if p.returncode != 0:
            raise ToolError(f"simavr run of the CasADi anchor failed (exit {p.returncode}): {p.stderr[-2000:]}")
        data = outf.read_bytes()
    if data[:HELLO] != bytes([0x5A, 0x52, n_in, n_out, n_x]):
        raise ToolError(f"CasADi anchor: hello {data[:HELLO].hex()} does not match {n_in} inputs, {n_out} outputs, "
                        f"{n_x} states")
    body = data[HELLO:]
    if len(body) != resp_len * len(rows):
        raise ToolError(f"CasADi anchor: {len(body)} response bytes for {len(rows)} steps of {resp_len}")
    outs, states, cycles = np.zeros((len(rows), n_out)), np.zeros((len(rows), n_x)), np.zeros(len(rows), dtype=np.int64)
    for k in range(len(rows)):
        r = body[k * resp_len:(k + 1) * resp_len]
        if r[0] != 0x5A:
            raise ToolError(f"CasADi anchor: response {k} starts with {r[0]:#04x}")
        vals = struct.unpack(f"<{n_out + n_x}f", r[1:1 + 4 * (n_out + n_x)])
        outs[k], states[k] = vals[:n_out], vals[n_out:]
        cycles[k] = int.from_bytes(r[-2:], "little")
    return ({n: outs[:, i] for i, n in enumerate(a.outputs)}, {n: states[:, i] for i, n in enumerate(a.states)},
            cycles)


def _float32(value: float) -> float:
    return float(np.float32(value)) if math.isfinite(value) else value


def flash_bytes(elf: pathlib.Path) -> int:
    """.text + .data of an AVR ELF (what the chip's flash holds)."""
    out = build._run(["avr-size", "-A", str(elf)], "avr-size")
    sec = {p[0]: int(p[1]) for p in (ln.split() for ln in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    return sec.get(".text", 0) + sec.get(".data", 0)


# --- the comparison `lnoc bench --vs casadi` prints -----------------------------------------

def prepare(model) -> Anchor:
    """The anchor of a model (an LnocModel), every refusal (ModelError) raised before a build."""
    from lnoc_codegen.compose import compose

    anchor = translate(compose(model))
    _check_frame(anchor)
    return anchor


def compare(model, fw: build.FirmwareBuild, inputs: list[dict], anchor: Anchor | None = None) -> dict:
    """The generated step (fw's replay build, no block hooks) and the CasADi anchor on the same
    inputs in simavr: cycles of each, flash of each build, and the largest output difference
    relative to each output's peak, against the float tolerance of the C-vs-reference
    equivalence (host_tools.sil.equivalence: max(1e-3, the law's derived bound)) over the
    same sequence."""
    from host_tools.sil.equivalence import FIXED_FLOAT_TOLERANCE, derived_float_tolerance
    from host_tools.sil.run import max_rel_error
    from lnoc_codegen.pyref import ReferenceStep

    from .replay import replay_avr

    anchor = anchor or prepare(model)
    program = anchor.program
    avr = build_avr(anchor)
    a_out, a_x, a_cyc = run_avr(avr, inputs)
    rows = replay_avr(model, inputs, fw=fw, bench=False)
    l_out = {o: np.array([r[o] for r in rows]) for o in anchor.outputs}
    l_cyc = np.array([r["cycles"] for r in rows], dtype=np.int64)
    ref_o, ref_s = _pyref_run(ReferenceStep(program), inputs)
    tolerance = max(FIXED_FLOAT_TOLERANCE, derived_float_tolerance(model, ref_o, ref_s))
    err, worst = max_rel_error(a_out, l_out)
    shared = [n for n in anchor.states if n in rows[0]]
    x_err, x_worst = max_rel_error({n: a_x[n] for n in shared}, {n: np.array([r[n] for r in rows]) for n in shared})
    return {
        "function": anchor.describe(),
        "casadi_version": _casadi().__version__,
        "steps": len(inputs),
        "lnoc_step_no_hooks": _stats(l_cyc), "casadi_step": _stats(a_cyc),
        "ratio_mean": round(float(a_cyc.mean()) / float(l_cyc.mean()), 3),
        "lnoc_flash_bytes": flash_bytes(fw.replay_elf), "casadi_flash_bytes": flash_bytes(avr.elf),
        "max_output_rel_diff": err, "worst_output": worst,
        "max_state_rel_diff": x_err, "worst_state": x_worst,
        "tolerance": tolerance, "outputs_equal": bool(err <= tolerance),
        "harness_passes": anchor.inputs[len(program.inputs):],
    }


def _stats(c: np.ndarray) -> dict:
    return {"min": int(c.min()), "mean": round(float(c.mean()), 1), "max": int(c.max())}


def _pyref_run(ref, inputs: list[dict]) -> tuple[dict, dict]:
    """pyref's outputs and states over the sequence (double), for the derived tolerance."""
    outs, states = {}, {}
    for row in inputs:
        for n, v in ref.step(row).items():
            outs.setdefault(n, []).append(v)
        for n, v in ref.state_by_name().items():
            states.setdefault(n, []).append(v)
    return ({n: np.array(v) for n, v in outs.items()}, {n: np.array(v) for n, v in states.items()})
