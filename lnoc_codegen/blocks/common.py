"""Small expression helpers shared by the blocks."""
from __future__ import annotations

import sympy as sp


class copysign(sp.Function):
    """copysign(x, y): |x| with the sign of y (a sign-bit operation in C and Python)."""

    nargs = 2


def real(name: str) -> sp.Symbol:
    return sp.Symbol(name, real=True)


def sign(x):
    """sign(x) with sign(0) = 0, as an explicit piecewise so C and Python agree."""
    return sp.Piecewise((1, x > 0), (-1, x < 0), (0, True))


def positive_part(x):
    return sp.Piecewise((x, x > 0), (0, True))


def clamp(x, limit: float):
    return sp.Piecewise((limit, x > limit), (-limit, x < -limit), (x, True))


def param(block, name: str, expr):
    """A constant of `block`: a literal (num) when it is a number; when it depends on tunable
    parameters (sympy symbols), a derived constant `<block>_<name>` of the block, computed from
    them when they change (ir.Block.derived), never in the step."""
    expr = sp.sympify(expr)
    if not expr.free_symbols:
        return num(expr)
    if isinstance(expr, sp.Symbol):     # the tunable itself: read from the state as it is
        return expr
    sym = real(f"{block.name}_{name}")
    block.derived.append((sym, expr))
    return sym


def fmt(value) -> str:
    """A number for a block's description (`T = 0.01`), or the tunable's name."""
    return f"{value:g}" if isinstance(value, (int, float)) else f"{value} (tunable)"


def num(value):
    """A numeric constant: an exact Integer when integral (so 1*x is x), else a float."""
    value = float(value)
    return sp.Integer(int(value)) if value.is_integer() and abs(value) < 2**53 else sp.Float(value, 17)


def nfloat(expr):
    """Exact rationals become correctly rounded floats (one literal each in C,
    and a multiplication instead of a division); integer exponents stay."""
    expr = sp.sympify(expr)
    found = expr.atoms(sp.NumberSymbol, sp.Rational)   # one walk; most expressions have neither
    consts = {c for c in found if isinstance(c, sp.NumberSymbol)}
    if consts:
        expr = expr.xreplace({c: sp.Float(float(c), 17) for c in consts})
        found = expr.atoms(sp.Rational)
    rationals = [r for r in found if isinstance(r, sp.Rational) and not isinstance(r, sp.Integer)]
    if not rationals:
        return expr
    exponents = {p.exp for p in expr.atoms(sp.Pow)}
    return expr.xreplace({r: sp.Float(float(r), 17) for r in rationals if r not in exponents})
