"""Stage 3: fixed-step discretisation of the blocks' continuous-time states.

A block gives x' = f(...) as `rates`; this stage turns them into next-state
`updates` at step h with the block's scheme.  Blocks whose scheme needs more
than the rates (the implicit differentiator, solved in closed form) write their
updates themselves and leave `rates` empty.  Adding a scheme = adding a
function to SCHEMES.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num


def euler(block: ir.Block, h: float) -> list:
    """Explicit Euler, as in the thesis: x+ = x + h f(x_k, u_k)."""
    return [(x, x + fold_constants(num(h) * f)) for x, f in block.rates]


def fold_constants(expr):
    """h * Piecewise(...) -> Piecewise(h * ...), and c * copysign(a, b) -> copysign(c a, b):
    constants folded into literals instead of multiplied at run time."""
    from lnoc_codegen.blocks.common import copysign

    expr = sp.piecewise_fold(expr)

    def fold(m):
        coeff, rest = m.as_coeff_Mul()
        if isinstance(rest, copysign) and coeff.is_Number and rest.args[0].is_Number:
            folded = copysign(abs(coeff) * rest.args[0], rest.args[1])
            return folded if coeff > 0 else -folded
        return m

    return expr.replace(lambda e: isinstance(e, sp.Mul), fold)


SCHEMES = {"euler": euler}


def discretise(program: ir.StepProgram) -> ir.StepProgram:
    for block in program.blocks:
        if block.rates:
            block.updates = block.updates + SCHEMES[block.scheme](block, program.h)
            block.rates = []
    return program
