"""Stage 4: lower a StepProgram to straight-line code, block by block.

Common-subexpression elimination runs per block over the block's signals and
next-state values together; then every sum shares its repeated numeric
coefficients (`share_coefficients`: c a - c b + d -> c (a - b) + d, one
multiplication fewer per repeat).  The C backend prints this form, and the FLOP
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


def share_coefficients(expr):
    """Every sum's terms that share a numeric coefficient up to sign, c a - c b, become one
    product c (a - b), bottom-up: k terms with one coefficient cost one multiplication
    instead of k.  The products are left unevaluated (sympy would distribute c over the sum
    again).  Exact in real arithmetic; in floating point it rounds once where it rounded k
    times (the C double build stays within 1e-15 relative of the Python reference, which
    evaluates the model's own expressions)."""
    if not isinstance(expr, sp.Basic) or expr.is_Atom or isinstance(expr, sp.Piecewise) and not expr.args:
        return expr
    args = tuple(share_coefficients(a) for a in expr.args)
    if args != expr.args:
        expr = expr.func(*args, evaluate=False) if (expr.is_Add or expr.is_Mul) else expr.func(*args)
    if not expr.is_Add:
        return expr
    groups: dict = {}
    for term in expr.args:
        c, rest = term.as_coeff_Mul()
        key = abs(c) if (c.is_Number and abs(c) != 1 and rest != 1) else ("single", len(groups))
        groups.setdefault(key, []).append((c, rest, term))
    if all(len(g) == 1 for g in groups.values()):
        return expr
    terms = []
    for key, group in groups.items():
        if len(group) == 1:
            terms.append(group[0][2])
            continue
        inner = sp.Add(*[rest if c > 0 else -rest for c, rest, _ in group], evaluate=False)
        terms.append(sp.Mul(key, inner, evaluate=False))
    return sp.Add(*terms, evaluate=False)


def _factors(term) -> tuple:
    """(numeric coefficient, [non-numeric factors with multiplicity]) of a product term."""
    c, rest = term.as_coeff_Mul()
    out = []
    for f in (rest.args if rest.is_Mul else (rest,)):
        if f.is_Pow and f.exp.is_Integer and 2 <= int(f.exp) <= 4:
            out += [f.base] * int(f.exp)
        elif f != 1:
            out.append(f)
    return c, out


def _product(c, factors):
    args = ([] if c == 1 else [c]) + list(factors)
    if not args:
        return sp.S.One
    if len(args) == 1:
        return args[0]
    return sp.Mul(*args, evaluate=False)


def factor_common(expr):
    """Greedy factoring of sums of products: the factor (a symbol or subexpression, not a
    number) that most terms of a sum share is taken out, f a + f b + c -> f (a + b) + c, and
    both parts are factored again, bottom-up (a multivariate Horner scheme): k terms sharing
    f cost one multiplication by f instead of k.  Never more operations; in floating point
    it rounds once where it rounded k times, as share_coefficients."""
    if not isinstance(expr, sp.Basic) or expr.is_Atom:
        return expr
    args = tuple(factor_common(a) for a in expr.args)
    if args != expr.args:
        expr = expr.func(*args, evaluate=False) if (expr.is_Add or expr.is_Mul) else expr.func(*args)
    if not expr.is_Add or len(expr.args) < 2:
        return expr
    return _factor_sum([_factors(t) for t in expr.args])


def _factor_sum(terms):
    """terms: [(coefficient, [factors])] of a sum; the factored sum."""
    counts: dict = {}
    for _, fs in terms:
        for f in set(fs):
            counts[f] = counts.get(f, 0) + 1
    best = max(counts.items(), key=lambda kv: (kv[1], -len(str(kv[0])), str(kv[0])), default=(None, 0))
    if best[1] < 2:
        return sp.Add(*[_product(c, fs) for c, fs in terms], evaluate=False)
    f = best[0]
    inner, rest = [], []
    for c, fs in terms:
        if f in fs:
            fs = list(fs)
            fs.remove(f)
            inner.append((c, fs))
        else:
            rest.append((c, fs))
    grouped = sp.Mul(f, _factor_sum(inner), evaluate=False)
    if not rest:
        return grouped
    return sp.Add(grouped, _factor_sum(rest), evaluate=False)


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
        for line in lb.lines:
            line.expr = share_coefficients(factor_common(line.expr))
        out.append(lb)
    return out
