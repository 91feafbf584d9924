"""Reference block: y_d and its derivatives up to rho, on wrapped phases."""
from __future__ import annotations

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import real
from lnoc_codegen.symbolic import Reference


def build(ref: Reference) -> tuple[ir.Block, list]:
    block = ir.Block("reference", "y_d(t) and its derivatives; t = k h, periodic parts on uint32 phases")
    outs = []
    for j, expr in enumerate(ref.derivatives):
        sym = block.assign(real(f"ref{j}"), expr)
        outs.append(sym)
    return block, outs


def build_vector(derivs) -> tuple[ir.Block, list]:
    """m outputs: derivs[i][j] = y_d,i^(j) -> signals ref{j}_{i}."""
    block = ir.Block("reference", "y_d(t) and its derivatives; t = k h, periodic parts on integer phases")
    refs = [[block.assign(real(f"ref{j}_{i}"), e) for j, e in enumerate(row)] for i, row in enumerate(derivs)]
    return block, refs
