"""Stage 4: lower a StepProgram to straight-line code, block by block.

Common-subexpression elimination runs per block over the block's signals and
next-state values together.  The C backend prints this form, and the FLOP
counter counts it, so the counts describe the code that is emitted.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from lnoc_codegen import ir


@dataclass
class Line:
    target: sp.Symbol
    expr: sp.Expr
    kind: str  # "temp" (CSE), "signal", "next" (next value of a state)


@dataclass
class LoweredBlock:
    name: str
    doc: str
    lines: list[Line] = field(default_factory=list)
    layer: object = None  # the ir.LayerBlock when this block is a loop


def next_symbol(state: sp.Symbol) -> sp.Symbol:
    return sp.Symbol(f"next_{state.name}", real=True)


def lower(program: ir.StepProgram, cse: bool = True) -> list[LoweredBlock]:
    out = []
    for b in program.blocks:
        if isinstance(b, ir.LayerBlock):
            out.append(LoweredBlock(b.name, b.doc, [], b))
            continue
        targets = [(s, "signal") for s, _ in b.assigns] + [(next_symbol(s), "next") for s, _ in b.updates]
        exprs = [e for _, e in b.assigns] + [e for _, e in b.updates]
        lb = LoweredBlock(b.name, b.doc)
        temps = {}
        if cse and exprs:
            found, exprs = sp.cse(exprs, symbols=sp.numbered_symbols(f"{b.name}_t", real=True), order="none")
            temps = dict(found)
        placed: set = set()

        def place(expr):
            # a temporary goes right before its first use, after what it uses
            for sym in sorted(expr.free_symbols, key=str):
                if sym in temps and sym not in placed:
                    place(temps[sym])
                    placed.add(sym)
                    lb.lines.append(Line(sym, temps[sym], "temp"))

        for (target, kind), e in zip(targets, exprs):
            place(e)
            lb.lines.append(Line(target, e, kind))
        out.append(lb)
    return out
