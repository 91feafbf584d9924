"""The Python reference step: the StepProgram evaluated in double precision.

It evaluates exactly the expressions the C backend prints (same blocks, same
order, same phase arithmetic), with Python floats and the math module, so a
difference between the two is a bug in printing, emission or the scalar type.
It refuses the inputs the C refuses (ir.input_refused: NaN, inf, beyond the float
range, outside a declared range) the same way, and returns the same status bits
(`status` after each step).
"""
from __future__ import annotations

import math

import numpy as np
import sympy as sp

from lnoc_codegen import ir

MODULES = [{"copysign": math.copysign}, "math"]


class ReferenceStep:
    def __init__(self, program: ir.StepProgram):
        self.program = program
        known = [i.symbol for i in program.inputs] + [s.symbol for s in program.states]
        known += [p.symbol for p in program.phases] + [program.tick]
        known += [s for p in program.phases if p.tabulated for s in (p.sin_symbol, p.cos_symbol)]
        self._stages = []
        self._n_reference = 0  # stages of the reference block, which a refused step still runs
        self._reference_outputs = set(program.reference_outputs())
        self._u_like = set(program.u_names) | set(program.u_raw_names)
        self._u_pairs = list(zip(program.u_names, program.u_raw_names))
        self._gated = []   # (gate fn, its args, on fn, off fn, targets, args) of each gated block (ir.Block.gate)
        for b in program.blocks:
            if isinstance(b, ir.LayerBlock):
                self._stages.append((b, None, _Layer(b)))
                known += [sym for sym, _ in b.sums]
                continue
            if b.gate is not None:
                self._stages.append(("gate", len(self._gated), None))
                self._gated.append(self._gated_block(b, list(known)))
                continue
            for target, expr in b.assigns:
                args = sorted(expr.free_symbols, key=str)
                self._stages.append((target, args, sp.lambdify(args, expr, modules=MODULES)))
                known.append(target)
            if b is program.blocks[0] and self._reference_outputs:
                self._n_reference = len(self._stages)
        upd = [(s, e) for b in program.blocks if b.gate is None for s, e in b.updates]
        self._upd_targets = [s for s, _ in upd]
        self._upd_args = list(known)
        self._upd = sp.lambdify(self._upd_args, [e for _, e in upd], modules=MODULES) if upd else None
        self.reset()

    @staticmethod
    def _gated_block(b, known: list) -> tuple:
        """A gated block as functions of the signals before it: the gate, and the block's next
        values when it runs (its own signals substituted in) and when it does not."""
        defs = {}
        for target, expr in b.assigns:
            defs[target] = expr.xreplace(defs)
        targets = [s for s, _ in b.updates]
        other = dict(b.else_updates)
        gate_args = sorted(sp.sympify(b.gate).free_symbols, key=str)
        return (sp.lambdify(gate_args, b.gate, modules=MODULES), gate_args,
                sp.lambdify(known, [e.xreplace(defs) for _, e in b.updates], modules=MODULES),
                sp.lambdify(known, [other.get(s, s) for s in targets], modules=MODULES), targets, known)

    def reset(self, init: dict | None = None) -> None:
        self.state = {s.symbol: float(s.init) for s in self.program.states}
        if init:
            by_name = {s.name: s.symbol for s in self.program.states}
            for k, v in init.items():
                self.state[by_name[k]] = float(v)
        self._retune()
        self.phase = {p.name: 0 for p in self.program.phases}
        self.tick = 0
        self.arrays = {a.name: np.array(a.init, dtype=float) for lb in self.program.layers() for a in lb.arrays}
        self.status = 0

    def _retune(self) -> None:
        """The constants derived from the tunables, from their values in the state (<model>_retune_)."""
        for sym, expr in self.program.derived():
            self.state[sym] = float(expr.xreplace(self.state))

    def tune(self, values: dict) -> int:
        """Sets tunables by path or state field ({"law.T": 0.02}); as <model>_tune: 0, or 1 + the id
        of the first value refused (not finite or outside its range), nothing changed then."""
        tun = self.program.tunables
        by = {t.path: t for t in tun} | {t.name: t for t in tun}
        new = {}
        for key, v in values.items():
            if key not in by:
                raise KeyError(f"{key!r} is not tunable; tunable: {[t.path for t in tun]}")
            new[by[key].symbol] = float(v)
        for k, t in enumerate(tun):
            v = new.get(t.symbol, self.state[t.symbol])
            if not (t.lo <= v <= t.hi):
                return k + 1
        self.state.update(new)
        self._retune()
        return 0

    def step(self, inputs: dict) -> dict:
        """inputs: name -> value.  Returns outputs, then advances the state; `status` holds
        the step's status bits (ir.STATUS).  A refused input (ir.input_refused) leaves the
        real-valued state and the arrays as they are, advances tick and phases, and gives
        u = u_raw = ir.SAFE_U, the reference outputs as computed, every other output 0."""
        p = self.program
        env = {i.symbol: float(inputs[i.name]) for i in p.inputs}
        env.update(self.state)
        for ph in p.phases:
            env[ph.symbol] = ph.angle(self.phase[ph.name])
            if ph.tabulated:
                env[ph.sin_symbol], env[ph.cos_symbol] = ph.sin_cos(self.phase[ph.name])
        env[p.tick] = float(self.tick)
        if p.inputs_refused(inputs):
            return self._refuse(env)
        layers, gated = [], []
        for target, args, fn in self._stages:
            if target == "gate":   # a gated block: its next values, from the signals before it
                g, gargs, on, off, targets, kargs = self._gated[args]
                vals = [env[a] for a in kargs]
                gated.append((targets, (on if bool(g(*[env[a] for a in gargs])) else off)(*vals)))
                continue
            if args is None:  # a layer: its loop, vectorised
                env.update(fn.forward(env, self.arrays))
                layers.append(fn)
                continue
            env[target] = float(fn(*[env[a] for a in args]))
        out = {o.name: env[o.symbol] for o in p.outputs}
        for layer in layers:
            self.arrays.update(layer.updated(env, self.arrays))
        if self._upd is not None:
            nxt = self._upd(*[env[a] for a in self._upd_args])
            for s, v in zip(self._upd_targets, nxt):
                self.state[s] = float(v)
        for targets, vals in gated:
            for s, v in zip(targets, vals):
                self.state[s] = float(v)
        self._advance()
        self.status = self._status(out)
        return out

    def _refuse(self, env: dict) -> dict:
        for target, args, fn in self._stages[:self._n_reference]:
            env[target] = float(fn(*[env[a] for a in args]))
        out = {}
        for o in self.program.outputs:
            if o.name in self._reference_outputs:
                out[o.name] = env[o.symbol]
            else:
                out[o.name] = ir.SAFE_U if o.name in self._u_like else 0.0
        self._advance()
        self.status = ir.STATUS["bad_input"]
        return out

    def _advance(self) -> None:
        for ph in self.program.phases:
            self.phase[ph.name] = ph.advance(self.phase[ph.name])
        self.tick += 1

    def _status(self, out: dict) -> int:
        """The bits the C's output phase sets, tested the same way."""
        status = 0
        for u, u_raw in self._u_pairs:
            if self.program.u_max > 0 and out[u] != out[u_raw]:
                status |= ir.STATUS["saturated"]
            if not math.isfinite(out[u]):
                status |= ir.STATUS["nonfinite"]
        return status

    def phases(self) -> dict:
        """The integer phase counters, by name."""
        return dict(self.phase)

    def set_state_by_name(self, values: dict) -> None:
        """Overwrite the learnt and filter state (not tick and phases) from state_by_name's names."""
        for s in self.program.states:
            self.state[s.symbol] = float(values[s.name])
        for name, arr in self.arrays.items():
            arr[:] = [values[f"{name}_{j}"] for j in range(len(arr))]

    def state_by_name(self) -> dict:
        out = {s.name: self.state[s.symbol] for s in self.program.states}
        for name, arr in self.arrays.items():
            out.update({f"{name}_{j}": float(v) for j, v in enumerate(arr)})
        return out


class _Layer:
    """A LayerBlock evaluated with numpy over its tables; sums run left to right like
    the C loop, so the double results agree to the last bits."""

    def __init__(self, block: ir.LayerBlock):
        self.block = block
        self.tables = {sym: np.array(vals, dtype=float) for sym, vals in block.tables.values()}
        self.elements = {a.element: a.name for a in block.arrays}
        self._pre = [(sym, sorted(e.free_symbols, key=str), sp.lambdify(sorted(e.free_symbols, key=str), e, "numpy"))
                     for sym, e in block.pre]
        self._pre_vals = {}
        self._body_args = sorted(block.body.free_symbols, key=str)
        self._body = sp.lambdify(self._body_args, block.body, "numpy")
        self._sums = [(sym, sorted(e.free_symbols, key=str), sp.lambdify(sorted(e.free_symbols, key=str), e, "numpy"))
                      for sym, e in block.sums]
        self._upd = [(name, sorted(e.free_symbols, key=str), sp.lambdify(sorted(e.free_symbols, key=str), e, "numpy"))
                     for name, e in block.array_updates]
        self.sigma = None

    def _value(self, sym, env, arrays):
        if sym in self.tables:
            return self.tables[sym]
        if sym in self.elements:
            return arrays[self.elements[sym]]
        if sym == self.block.sigma:
            return self.sigma
        if sym in self._pre_vals:
            return self._pre_vals[sym]
        return env[sym]

    def forward(self, env, arrays) -> dict:
        self._pre_vals = {}
        for sym, args, fn in self._pre:   # the loop's temporaries, as the C computes them first
            self._pre_vals[sym] = np.broadcast_to(fn(*[self._value(a, env, arrays) for a in args]),
                                                  (self.block.count,)).astype(float)
        self.sigma = np.broadcast_to(self._body(*[self._value(a, env, arrays) for a in self._body_args]),
                                     (self.block.count,)).astype(float)
        out = {}
        for sym, args, fn in self._sums:
            terms = np.broadcast_to(fn(*[self._value(a, env, arrays) for a in args]), (self.block.count,))
            acc = 0.0
            for v in terms.tolist():  # left to right, as the C loop adds
                acc += v
            out[sym] = acc
        return out

    def updated(self, env, arrays) -> dict:
        return {name: np.broadcast_to(fn(*[self._value(a, env, arrays) for a in args]),
                                      (self.block.count,)).astype(float).copy()
                for name, args, fn in self._upd}
