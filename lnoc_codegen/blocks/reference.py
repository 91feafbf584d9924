"""Reference block: y_d and its derivatives up to rho, on wrapped phases."""
from __future__ import annotations

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import real
from lnoc_codegen.symbolic import Reference


def on_tables(expr, phases):
    """sin/cos of a tabulated phase's angle become table reads (sin(a + b) is
    expanded first, so constant offsets cost two multiplications, not a call)."""
    expr = sp.sympify(expr)
    for ph in phases:
        if not ph.tabulated or not expr.has(ph.symbol):
            continue
        expr = sp.expand_trig(expr)
        expr = expr.xreplace({sp.sin(ph.symbol): ph.sin_symbol, sp.cos(ph.symbol): ph.cos_symbol})
    return expr


def build(ref: Reference, phases=()) -> tuple[ir.Block, list]:
    block = ir.Block("reference", "y_d(t) and its derivatives; t = k h, periodic parts on integer phases")
    outs = []
    for j, expr in enumerate(ref.derivatives):
        sym = block.assign(real(f"ref{j}"), on_tables(expr, phases))
        outs.append(sym)
    return block, outs


def build_vector(derivs, phases=()) -> tuple[ir.Block, list]:
    """m outputs: derivs[i][j] = y_d,i^(j) -> signals ref{j}_{i}."""
    block = ir.Block("reference", "y_d(t) and its derivatives; t = k h, periodic parts on integer phases")
    refs = [[block.assign(real(f"ref{j}_{i}"), on_tables(e, phases)) for j, e in enumerate(row)]
            for i, row in enumerate(derivs)]
    return block, refs
