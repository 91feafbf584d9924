"""Stage 3: fixed-step discretisation of the blocks' continuous-time states.

A block gives x' = f(...) as `rates`; this stage turns them into next-state
`updates` at step h with the block's scheme.  Blocks whose scheme needs more
than the rates (the implicit differentiator, solved in closed form) write their
updates themselves and leave `rates` empty.  Adding a scheme = adding a
function to SCHEMES.
"""
from __future__ import annotations

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num


def euler(block: ir.Block, h: float) -> list:
    """Explicit Euler, as in the thesis: x+ = x + h f(x_k, u_k)."""
    return [(x, x + num(h) * f) for x, f in block.rates]


SCHEMES = {"euler": euler}


def discretise(program: ir.StepProgram) -> ir.StepProgram:
    for block in program.blocks:
        if block.rates:
            block.updates = block.updates + SCHEMES[block.scheme](block, program.h)
            block.rates = []
    return program
