"""The Python reference step: the StepProgram evaluated in double precision.

It evaluates exactly the expressions the C backend prints (same blocks, same
order, same phase arithmetic), with Python floats and the math module, so a
difference between the two is a bug in printing, emission or the scalar type.
"""
from __future__ import annotations

import math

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
        for b in program.blocks:
            for target, expr in b.assigns:
                args = sorted(expr.free_symbols, key=str)
                self._stages.append((target, args, sp.lambdify(args, expr, modules=MODULES)))
                known.append(target)
        upd = [(s, e) for b in program.blocks for s, e in b.updates]
        self._upd_targets = [s for s, _ in upd]
        self._upd_args = list(known)
        self._upd = sp.lambdify(self._upd_args, [e for _, e in upd], modules=MODULES) if upd else None
        self.reset()

    def reset(self, init: dict | None = None) -> None:
        self.state = {s.symbol: float(s.init) for s in self.program.states}
        if init:
            by_name = {s.name: s.symbol for s in self.program.states}
            for k, v in init.items():
                self.state[by_name[k]] = float(v)
        self.phase = {p.name: 0 for p in self.program.phases}
        self.tick = 0

    def step(self, inputs: dict) -> dict:
        """inputs: name -> value.  Returns outputs, then advances the state."""
        p = self.program
        env = {i.symbol: float(inputs[i.name]) for i in p.inputs}
        env.update(self.state)
        for ph in p.phases:
            env[ph.symbol] = ph.angle(self.phase[ph.name])
            if ph.tabulated:
                env[ph.sin_symbol], env[ph.cos_symbol] = ph.sin_cos(self.phase[ph.name])
        env[p.tick] = float(self.tick)
        for target, args, fn in self._stages:
            env[target] = float(fn(*[env[a] for a in args]))
        out = {o.name: env[o.symbol] for o in p.outputs}
        if self._upd is not None:
            nxt = self._upd(*[env[a] for a in self._upd_args])
            for s, v in zip(self._upd_targets, nxt):
                self.state[s] = float(v)
        for ph in p.phases:
            self.phase[ph.name] = ph.advance(self.phase[ph.name])
        self.tick += 1
        return out

    def state_by_name(self) -> dict:
        return {s.name: self.state[s.symbol] for s in self.program.states}
