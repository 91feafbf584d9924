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
