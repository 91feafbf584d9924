"""The C printer: sympy's C99 printer with lnoc's scalar-type macros.

- every literal is LNOC_F(x): x##f when LNOC_REAL is float, x when double,
  printed with 17 significant digits so the double build is exact;
- math functions go through LNOC_SIN, LNOC_SQRT, ... so the float build calls
  sinf and friends and never promotes to double;
- small integer powers are multiplications, 1/x a division, x^(1/2) a sqrt;
- Piecewise is a chain of ternaries (one branch evaluated);
- a comparison with a finite constant is LNOC_LT(x, LNOC_F(c), bits) and friends, a product
  with a constant +-2^k is LNOC_MUL2K(LNOC_F(+-2^k), x, k): the plain operators in the double
  build, exact bit-pattern fast paths in the float build (templates/_fastpaths.j2).
"""
from __future__ import annotations

import math
import struct
from fractions import Fraction

import sympy as sp
from sympy.core.mul import _keep_coeff
from sympy.printing.c import C99CodePrinter
from sympy.printing.precedence import PRECEDENCE, precedence

FUNCTIONS = {"sin": "LNOC_SIN", "cos": "LNOC_COS", "exp": "LNOC_EXP", "tanh": "LNOC_TANH",
             "log": "LNOC_LOG", "atan2": "LNOC_ATAN2", "sqrt": "LNOC_SQRT", "copysign": "LNOC_COPYSIGN"}


# the fast-path macro of each comparison, and of the mirrored one when the constant is on the left
COMPARISONS = {"<": "LT", "<=": "LE", ">": "GT", ">=": "GE", "==": "EQ", "!=": "NE"}
MIRRORED = {"<": ">", "<=": ">=", ">": "<", ">=": "<=", "==": "==", "!=": "!="}
MAX_SCALE_EXPONENT = 64  # |k| of the 2^k products that take the exponent fast path
FLOAT_MAX_BITS = 0x7F7FFFFF
FLOAT_OVERFLOW = Fraction(2**128 - 2**103)  # FLT_MAX + half an ulp: rounds to inf (ties to even)


def literal_text(value: float) -> str:
    """The decimal text of a literal: 17 significant digits at most (repr), always with a point."""
    text = repr(float(value))
    if "e" not in text and "." not in text and "inf" not in text and "nan" not in text:
        text += ".0"
    return text


def literal(value: float) -> str:
    return f"LNOC_F({literal_text(value)})"


def _float32_of_magnitude(bits: int) -> Fraction:
    return Fraction(struct.unpack("<f", struct.pack("<I", bits))[0])


def float32_bits(text: str) -> int | None:
    """The IEEE single bit pattern of the C literal `text`f: the decimal rounded once to the
    nearest float, ties to even, as the compiler does (rounding through the double could
    differ by one ulp), with +0.0 for either zero; None when it rounds to an infinity."""
    exact = Fraction(text)
    if abs(exact) >= FLOAT_OVERFLOW:
        return None
    try:
        near = struct.unpack("<I", struct.pack("<f", abs(float(exact))))[0]
    except OverflowError:
        near = FLOAT_MAX_BITS
    candidates = [b for b in (near - 1, near, near + 1) if 0 <= b <= FLOAT_MAX_BITS]
    best = min(candidates, key=lambda b: (abs(_float32_of_magnitude(b) - abs(exact)), b & 1))
    return best | (0x80000000 if exact < 0 and best else 0)


def power_of_two_exponent(value: float) -> int | None:
    """k when value is exactly +-2^k with 0 < |k| <= MAX_SCALE_EXPONENT, else None."""
    if value == 0 or not math.isfinite(value):
        return None
    mantissa, exponent = math.frexp(abs(value))
    k = exponent - 1
    if mantissa != 0.5 or k == 0 or abs(k) > MAX_SCALE_EXPONENT:
        return None
    return k


class LnocCPrinter(C99CodePrinter):
    """order: sympy's term order; "none" prints sums and products in sympy's internal order of
    their arguments, without the lexicographic sort of each sum (lower.LARGE_BLOCK_DOC)."""

    def __init__(self, names: dict[sp.Symbol, str], order: str | None = None):
        super().__init__({"strict": False, "order": order})
        self._names = names
        self.paired: dict = {}  # sin(a) / cos(a) -> the field of a shared lnoc_sincos_t

    def print_plain(self, expr) -> str:
        """What _print gives with order="none", on a fast path for the symbols, float and integer
        numbers, sums and products (of these and of anything else) that a large block's lines are
        made of: the rules of StrPrinter._print_Add, CodePrinter._print_Mul and _scaled_head,
        without their general work (sympy asks the precedence of every argument twice, and a
        product's answer negates the product; a negative product is built again without its
        sign).  A power, a function or a product with a denominator is printed by _print."""
        if self.order != "none":
            raise ValueError("print_plain prints in sympy's internal order: LnocCPrinter(names, order='none')")
        if expr.is_Symbol:
            return self._print_Symbol(expr)
        if _plain_number(expr):
            return literal(float(expr))
        if expr.is_Add:
            out = []
            for term in expr.args:
                text = self.print_plain(term)
                sign, text = ("-", text[1:]) if text.startswith("-") and not term.is_Add else ("+", text)
                out += [sign, f"({text})" if term.is_Add or self._plain_precedence(term) < PRECEDENCE["Add"] else text]
            return ("" if out[0] == "+" else "-") + " ".join(out[1:])
        if expr.is_Mul and _plain_factors(expr):
            return self._plain_product(expr)
        return self._print(expr)

    def _plain_precedence(self, expr) -> int:
        """sympy's precedence(expr), without negating a product to find its sign."""
        if expr.is_Symbol:
            return PRECEDENCE["Atom"]
        if _plain_number(expr):
            return PRECEDENCE["Add"] if _negative(expr) else PRECEDENCE["Atom"]
        if expr.is_Add:
            return PRECEDENCE["Add"]
        if expr.is_Mul and _plain_factors(expr):
            return PRECEDENCE["Add"] if expr.args[0].is_Number and _negative(expr.args[0]) else PRECEDENCE["Mul"]
        return precedence(expr)

    def _plain_parenthesize(self, expr, level) -> str:
        text = self.print_plain(expr)
        return f"({text})" if self._plain_precedence(expr) <= level else text

    def _plain_product(self, expr) -> str:
        """A product (_plain_factors) as _print_Mul prints it: the sign of a negative coefficient
        in front, the coefficient's magnitude unless it is 1 (1.0 is printed), the factors
        parenthesized below their precedence, c*x as LNOC_MUL2K(c, x, k) when c is +-2^k."""
        c = expr.args[0] if expr.args[0].is_Number else sp.S.One
        rest = list(expr.args[1:] if c is not sp.S.One else expr.args)
        value = float(c)
        negative = _negative(c)
        prec = PRECEDENCE["Add"] if negative else PRECEDENCE["Mul"]
        sign = "-" if negative else ""
        magnitude = -c if negative else c
        items = ([] if magnitude is sp.S.One else [magnitude]) + rest
        if len(items) == 1 and sign:
            parts = [self._plain_parenthesize(items[0], 0.5 * (PRECEDENCE["Pow"] + PRECEDENCE["Mul"]))]
        else:
            parts = [self._plain_parenthesize(x, prec) for x in items]
        text = sign + "*".join(parts)
        k = power_of_two_exponent(value) if c.is_Number else None
        if k is not None and magnitude is not sp.S.One:   # _scaled_head
            head = f"{sign}{parts[0]}*{self._plain_parenthesize(rest[0], prec)}"
            tail = text[len(head):]
            if text.startswith(head) and tail[:1] in ("", "*", "/"):
                text = f"LNOC_MUL2K({literal(value)}, {self.print_plain(rest[0])}, {k}){tail}"
        return text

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

    def _print_TableRead(self, expr):
        table, phase = expr.args
        return f"LNOC_TABLE({table.name}, state->{phase.name})"

    def _print_Function(self, expr):
        name = expr.func.__name__
        if expr in self.paired:   # sin and cos of one angle, computed once (emit.py `_sincos_pairs`)
            return self.paired[expr]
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
        fast = fast_comparison(expr)
        if fast is None:
            return f"{self._print(expr.lhs)} {expr.rel_op} {self._print(expr.rhs)}"
        x, name, value, bits = fast
        return f"LNOC_{name}({self._print(x)}, {literal(value)}, 0x{bits:08X}ul)"

    def _print_Mul(self, expr):
        text = super()._print_Mul(expr)
        scaled = self._scaled_head(expr)
        if scaled is None:
            return text
        plain_head, fast_head = scaled
        rest = text[len(plain_head):]
        if not text.startswith(plain_head) or rest[:1] not in ("", "*", "/"):
            return text
        return fast_head + rest

    def _scaled_head(self, expr) -> tuple[str, str] | None:
        """For c*x*... with c = +-2^k: the text sympy prints for `c*x` (`-|c|*x` when c < 0)
        and the LNOC_MUL2K call that replaces it.  C multiplies left to right, so
        ((c*x)*y)/z becomes (LNOC_MUL2K(c, x, k)*y)/z: the same operations in the same order."""
        c, rest = expr.as_coeff_Mul()
        k = power_of_two_exponent(float(c)) if c.is_Number else None
        if k is None:
            return None
        magnitude = -c if c < 0 else c
        factors = _keep_coeff(magnitude, rest)
        factors = factors.as_ordered_factors() if self.order not in ("old", "none") else sp.Mul.make_args(factors)
        if len(factors) < 2:
            return None
        first = factors[1]  # c/x prints as a division and fails the caller's prefix test
        prec = precedence(expr)
        sign = "-" if c < 0 else ""
        plain = f"{sign}{self.parenthesize(magnitude, prec)}*{self.parenthesize(first, prec)}"
        return plain, f"LNOC_MUL2K({literal(float(c))}, {self._print(first)}, {k})"


def _plain_number(expr) -> bool:
    """A finite float or an integer (a literal the printer writes as it is, never in parentheses)."""
    return (expr.is_Float or expr.is_Integer) and expr.is_finite is not False and math.isfinite(float(expr))


def _negative(number) -> bool:
    """A plain number below zero, as sympy's comparison finds it, without the comparison: the
    sign of its double (a negative Float below the smallest double is -0.0, still negative)."""
    return math.copysign(1.0, float(number)) < 0


def _plain_factors(expr) -> bool:
    """A product print_plain prints itself: a plain number first or none, then factors that are no
    numbers, no powers with a negative exponent (a denominator), no functions (whose precedence
    sympy looks up), and not one lone product (which _keep_coeff would merge)."""
    args = expr.args
    rest = args[1:] if args[0].is_Number else args
    if args[0].is_Number and not _plain_number(args[0]):
        return False
    if not rest or (len(rest) == 1 and rest[0].is_Mul):
        return False
    return not any(a.is_Number or isinstance(a, sp.Function) or (a.is_Pow and a.exp.is_Rational and a.exp.is_negative)
                   for a in rest)


def fast_comparison(expr) -> tuple[sp.Expr, str, float, int] | None:
    """(x, macro, c, bits of (float)c) when `expr` compares an expression with a finite
    constant (either side; |x| gives the ABS_ macro of x), else None."""
    lhs, op, rhs = expr.lhs, expr.rel_op, expr.rhs
    if _is_constant(lhs) and not _is_constant(rhs):
        lhs, op, rhs = rhs, MIRRORED[op], lhs
    if op not in COMPARISONS or _is_constant(lhs) or not _is_constant(rhs):
        return None
    bits = float32_bits(literal_text(float(rhs)))
    if bits is None:
        return None
    if isinstance(lhs, sp.Abs):
        return lhs.args[0], f"ABS_{COMPARISONS[op]}", float(rhs), bits
    return lhs, COMPARISONS[op], float(rhs), bits


def _needs_fabs(expr, memo: dict | None = None) -> bool:
    """Whether the printed expression calls LNOC_FABS: an Abs outside the |x|-vs-constant
    fast paths (whose double build calls fabs itself).  memo: the answers for subexpressions
    already seen (a shared subexpression is looked at once)."""
    memo = {} if memo is None else memo
    if expr.is_Atom:
        return False
    if expr in memo:
        return memo[expr]
    if isinstance(expr, sp.Abs):
        found = True
    elif isinstance(expr, sp.core.relational.Relational) and (fast := fast_comparison(expr)) is not None \
            and fast[1].startswith("ABS_"):
        found = _needs_fabs(fast[0], memo)
    else:
        found = any(_needs_fabs(a, memo) for a in expr.args)
    memo[expr] = found
    return found


def _is_constant(expr) -> bool:
    """A number the printer writes as one literal (so its float value is the literal's)."""
    return bool(expr.is_Number or expr.is_NumberSymbol) and expr.is_finite is True and expr.is_real is True


def function_names(exprs) -> set[str]:
    """The libm functions (by C macro) that a set of expressions needs (one walk over their
    distinct subexpressions)."""
    used, seen, memo = set(), set(), {}
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if e.is_Atom or e in seen:
            continue
        seen.add(e)
        if isinstance(e, sp.Function) and e.func.__name__ in FUNCTIONS:
            used.add(e.func.__name__)
        elif isinstance(e, sp.Pow):
            if abs(e.exp) == sp.S.Half:
                used.add("sqrt")
            elif not (e.exp.is_Integer and -4 <= int(e.exp) <= 4):
                used.add("pow")
        stack.extend(e.args)
    if any(_needs_fabs(e, memo) for e in exprs):
        used.add("fabs")
    return used
