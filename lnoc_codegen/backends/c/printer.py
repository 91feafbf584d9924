"""The C printer: sympy's C99 printer with lnoc's scalar-type macros.

- every literal is LNOC_F(x): x##f when LNOC_REAL is float, x when double,
  printed with 17 significant digits so the double build is exact;
- math functions go through LNOC_SIN, LNOC_SQRT, ... so the float build calls
  sinf and friends and never promotes to double;
- small integer powers are multiplications, 1/x a division, x^(1/2) a sqrt;
- Piecewise is a chain of ternaries (one branch evaluated).
"""
from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

FUNCTIONS = {"sin": "LNOC_SIN", "cos": "LNOC_COS", "exp": "LNOC_EXP", "tanh": "LNOC_TANH",
             "log": "LNOC_LOG", "atan2": "LNOC_ATAN2", "sqrt": "LNOC_SQRT", "copysign": "LNOC_COPYSIGN"}


def literal(value: float) -> str:
    text = repr(float(value))
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return f"LNOC_F({text})"


class LnocCPrinter(C99CodePrinter):
    def __init__(self, names: dict[sp.Symbol, str]):
        super().__init__({"strict": False})
        self._names = names

    def _print_Symbol(self, expr):
        return self._names.get(expr, expr.name)

    def _print_Float(self, expr):
        return literal(float(expr))

    def _print_Integer(self, expr):
        return literal(int(expr))

    def _print_Rational(self, expr):
        return literal(float(expr))

    def _print_NumberSymbol(self, expr):
        return literal(float(expr))

    _print_Pi = _print_NumberSymbol
    _print_Exp1 = _print_NumberSymbol

    def _print_Pow(self, expr):
        b, e = expr.base, expr.exp
        base = self.parenthesize(b, 60)
        if e.is_Integer and 2 <= int(e) <= 4:
            return "(" + "*".join([base] * int(e)) + ")"
        if e == -1:
            return f"(LNOC_F(1.0)/{base})"
        if e.is_Integer and -4 <= int(e) <= -2:
            return "(LNOC_F(1.0)/(" + "*".join([base] * -int(e)) + "))"
        if e == sp.S.Half:
            return f"LNOC_SQRT({self._print(b)})"
        if e == -sp.S.Half:
            return f"(LNOC_F(1.0)/LNOC_SQRT({self._print(b)}))"
        return f"LNOC_POW({self._print(b)}, {self._print(e)})"

    def _print_Abs(self, expr):
        return f"LNOC_FABS({self._print(expr.args[0])})"

    def _print_Function(self, expr):
        name = expr.func.__name__
        if name in FUNCTIONS:
            return f"{FUNCTIONS[name]}({', '.join(self._print(a) for a in expr.args)})"
        raise ValueError(f"no C for function {name}")

    _print_sin = _print_cos = _print_exp = _print_tanh = _print_log = _print_atan2 = _print_Function
    _print_copysign = _print_Function

    def _print_Piecewise(self, expr):
        *pairs, (last, cond) = expr.args
        if cond != sp.true:
            raise ValueError("Piecewise needs a final (expr, True) branch")
        text = self._print(last)
        for e, c in reversed(pairs):
            text = f"(({self._print(c)}) ? ({self._print(e)}) : ({text}))"
        return text

    def _print_Relational(self, expr):
        return f"{self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)}"


def function_names(exprs) -> set[str]:
    """The libm functions (by C macro) that a set of expressions needs."""
    used = set()
    for e in exprs:
        for f in e.atoms(sp.Function):
            if f.func.__name__ in FUNCTIONS:
                used.add(f.func.__name__)
        for p in e.atoms(sp.Pow):
            if abs(p.exp) == sp.S.Half:
                used.add("sqrt")
            elif not (p.exp.is_Integer and -4 <= int(p.exp) <= 4):
                used.add("pow")
        if e.atoms(sp.Abs):
            used.add("fabs")
    return used
