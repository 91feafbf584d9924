"""Symbolic derivations: Lie derivatives, relative degree, the law's v and kappa,
the reference and its derivatives on a wrapped phase.  Pure sympy, no numbers
baked in beyond what the model gives."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import sympy as sp

from lnoc_codegen.model import t


_CANONICAL = functools.cmp_to_key(sp.Basic.compare)   # the order of Mul.flatten's factors


def product(args):
    """sp.Mul(*args): a product of numbers and distinct symbols is built in the canonical order
    of its factors without Mul.flatten's general work (a new Float coefficient, whose
    assumptions sympy deduces when flatten asks for them, and the sort); anything else through
    sp.Mul.  The same expression either way."""
    numbers, symbols = [], []
    for a in args:
        if a.is_Number:
            numbers.append(a)
        elif a.is_Symbol and a.is_commutative:
            symbols.append(a)
        else:
            return sp.Mul(*args)
    # one number is the coefficient itself (flatten's 1 * c is c again, as a new object whose
    # assumptions would be deduced anew); a zero, inf or nan coefficient is sp.Mul's case
    coeff = numbers[0] if len(numbers) == 1 else functools.reduce(lambda a, b: a * b, numbers, sp.S.One)
    plain = (coeff.is_Float and float(coeff) != 0 and math.isfinite(float(coeff))) or (coeff.is_Rational and coeff.p)
    if not plain or len(set(symbols)) != len(symbols):
        return sp.Mul(*args)
    symbols.sort(key=_CANONICAL)
    if coeff is not sp.S.One:
        symbols.insert(0, coeff)
    if len(symbols) < 2:
        return symbols[0] if symbols else coeff
    return sp.Mul._from_args(symbols, True)


def lie(expr, vector, states):
    """L_v expr = (d expr / dx) v, expanded."""
    # only the states expr has: a zero derivative times a long v costs a product and adds nothing
    has = expr.free_symbols
    parts = [(sp.diff(expr, x), sp.sympify(v)) for x, v in zip(states, vector) if x in has]
    terms = [(_monomials(d), _monomials(v)) for d, v in parts]
    if all(a is not None and b is not None for a, b in terms):
        # polynomials with exact coefficients (the estimated model W phi of a state-feedback
        # model with phi = x): expanding is multiplying out, term by term; sympy's expand
        # walks every product of the sum again, 0.2 s for the 30-state chain's 900 terms
        return sp.Add(*[product(sp.Mul.make_args(a) + sp.Mul.make_args(b)) for ds, vs in terms for a in ds for b in vs])
    return sp.expand(sp.Add(*[d * v for d, v in parts]))


def _monomials(expr):
    """The terms of expr when it is an expanded polynomial with exact coefficients (a sum of
    products of integers or rationals, symbols and their positive integer powers), else None;
    such a product of two sums is what sp.expand makes of it (any other expression is left to
    sp.expand: a float coefficient would sum like terms in another order)."""
    terms = sp.Add.make_args(expr)
    for term in terms:
        for f in sp.Mul.make_args(term):
            if not (f.is_Rational or f.is_Symbol or (f.is_Pow and f.base.is_Symbol and f.exp.is_Integer
                                                     and f.exp > 0)):
                return None
    return terms


def relative_degree(f, g, h, states, max_degree: int = 6):
    """The relative degree of (f, g, h) (Definitions 2-3): the smallest r with
    L_g L_f^(r-1) h not identically zero.  Returns (r, L_f^r h, L_g L_f^(r-1) h)."""
    lf = sp.sympify(h)
    for r in range(1, max_degree + 1):
        lglf = sp.simplify(lie(lf, g, states))
        if lglf != 0:
            return r, sp.simplify(lie(lf, f, states)), lglf
        lf = lie(lf, f, states)
    return None, None, None


def relative_degrees(f, G, outputs, states, max_degree: int = 6) -> list:
    """Per output i: the smallest r with the row L_G L_f^(r-1) h_i not identically zero."""
    out = []
    for h in outputs:
        lf, found = sp.sympify(h), None
        for r in range(1, max_degree + 1):
            if any(sp.simplify(lie(lf, list(G[:, k]), states)) != 0 for k in range(G.shape[1])):
                found = r
                break
            lf = lie(lf, f, states)
        out.append(found)
    return out


def law_weights(rho: int, T: float):
    """v and kappa of (3.13): v_j = T^(rho+1+j) / ((rho+1+j) rho! j!), kappa = v_rho.

    Returned as exact sympy Rationals times powers of T so that the C gets
    one correctly rounded literal per coefficient."""
    T = sp.nsimplify(T)
    v = [T ** (rho + 1 + j) / ((rho + 1 + j) * sp.factorial(rho) * sp.factorial(j)) for j in range(rho + 1)]
    return v, v[rho]


def error_polynomial(rho: int, T: float):
    """Coefficients (highest power first, monic) of the closed-loop error
    polynomial of (3.14): sum_j v_j s^j / kappa."""
    v, kappa = law_weights(rho, T)
    return [float(v[j] / kappa) for j in range(rho, -1, -1)]


@dataclass
class Reference:
    """y_d and its derivatives as expressions in phase angles (and the tick k)."""

    derivatives: list  # [y_d, y_d', ..., y_d^(rho)] in phase symbols and k
    phases: list  # [(symbol, omega as an exact sympy number)]
    k: sp.Symbol


class ReferenceError_(ValueError):
    pass


_NONSMOOTH = (sp.sign, sp.Heaviside, sp.DiracDelta, sp.Abs, sp.floor, sp.ceiling, sp.Min, sp.Max, sp.Piecewise)


def _finite_on_grid(expr, horizon: float = 3600.0) -> None:
    """y_d and its derivatives must be finite and real for t >= 0: a pole or a branch cut
    (1/(t - 1), sqrt(1 - t), log(t - 2)) is found on a grid dense near 0 and covering an
    hour, plus the points where a denominator vanishes."""
    import numpy as np

    if not expr.has(t):
        val = complex(expr.evalf())
        if not math.isfinite(val.real) or abs(val.imag) > 1e-12:
            raise ReferenceError_(f"{expr} is not finite and real")
        return
    # the two grids share only t = 20 (np.unique of the two gives this array, and imports numpy.ma)
    grid = np.concatenate([np.linspace(0.0, 20.0, 20001), np.linspace(20.0, horizon, 20001)[1:]])
    suspects = []
    for den in (sp.fraction(sp.together(expr))[1],):
        if den.has(t):
            try:
                suspects += [float(r) for r in sp.solve(den, t) if r.is_real and r >= 0]
            except (NotImplementedError, TypeError, ValueError):
                pass
    # the module itself, not "numpy": lambdify runs `from numpy import *` for the name, which
    # imports numpy.testing, numpy.f2py, numpy.ma, ... (0.2 s of every generation); the same code
    fn = sp.lambdify(t, expr, modules=[np])
    with np.errstate(all="ignore"):
        vals = np.broadcast_to(np.asarray(fn(grid.astype(complex)), dtype=complex), grid.shape)
    bad = ~np.isfinite(vals) | (np.abs(vals.imag) > 1e-9 * np.maximum(1.0, np.abs(vals.real)))
    if bad.any():
        raise ReferenceError_(f"{expr} is not finite and real at t = {grid[np.argmax(bad)]:.6g} s")
    for r in suspects:
        raise ReferenceError_(f"{expr} has a pole at t = {r:.6g} s")


def reference_derivatives_multi(exprs, order: int, h: float, k: sp.Symbol):
    """Vector y_d: one Reference per output, sharing one set of phase symbols.
    Returns (per-output derivative lists, phases)."""
    stacked = reference_derivatives(sp.Matrix(list(exprs)), order, h, k)
    m = len(exprs)
    return [[d[i] for d in stacked.derivatives] for i in range(m)], stacked.phases


def reference_derivatives(expr, order: int, h: float, k: sp.Symbol) -> Reference:
    """Differentiate y_d(t) `order` times, then rewrite every sin/cos(w t + b)
    on a phase symbol theta_i (theta_i = w t wrapped to [-pi, pi)), and any
    remaining t as k*h.  Raises ReferenceError_ with the reason when the
    derivatives cannot be taken."""
    expr = sp.sympify(expr)
    extra = expr.free_symbols - {t}
    if extra:
        raise ReferenceError_(f"uses symbols other than t: {sorted(map(str, extra))}")
    if expr.has(*_NONSMOOTH):
        raise ReferenceError_(f"{expr} is not smooth (Piecewise, Abs, sign, ... have no derivatives lnoc can emit)")
    ders = [expr]
    for _ in range(order):
        d = sp.diff(ders[-1], t)
        if d.has(sp.Derivative, sp.Subs, *_NONSMOOTH) or d.has(sp.zoo, sp.nan, sp.oo):
            raise ReferenceError_(f"its derivative {d} is not smooth")
        ders.append(d)
    for d in ders:
        for item in (d if isinstance(d, sp.MatrixBase) else [d]):
            _finite_on_grid(sp.sympify(item))

    # collect the frequencies of the periodic parts
    omegas = []
    for d in ders:
        for fn in sorted(d.atoms(sp.sin, sp.cos), key=sp.default_sort_key):  # a set: sorted, so the
            # phases are numbered the same in every process (PYTHONHASHSEED), and so is the C
            arg = sp.expand(fn.args[0])
            w = arg.coeff(t, 1)
            if w.free_symbols or sp.expand(arg - w * t).has(t):
                raise ReferenceError_(f"{fn} is not of the form sin(w t + b)")
            if not any(abs(float(w) - float(o)) < 1e-15 for o in omegas):
                omegas.append(w)
    phases = [(sp.Symbol(f"theta{i}", real=True), w) for i, w in enumerate(omegas)]

    def on_phase(e):
        def rw(fn):
            arg = sp.expand(fn.args[0])
            w = float(arg.coeff(t, 1))
            sym = next(s for s, o in phases if abs(float(o) - w) < 1e-15)
            return fn.func(sym + (arg - arg.coeff(t, 1) * t))

        e = e.replace(lambda a: isinstance(a, (sp.sin, sp.cos)) and a.has(t), rw)
        return e.subs(t, k * sp.Float(h, 17))

    return Reference([on_phase(d) for d in ders], phases, k)
