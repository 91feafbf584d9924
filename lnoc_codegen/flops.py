"""FLOP counting in the thesis's sense (section 2.4.4): one addition,
subtraction, multiplication or division is one FLOP.  Math-library calls
(sqrt, sin, ...) are listed by name, comparisons separately.  Negation and
fabs are free (sign-bit operations).  The count walks the lowered code with the
same rules the C printer uses to print it; for a Piecewise the costliest
branch counts (worst case per step).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.backends.c.printer import FUNCTIONS
from lnoc_codegen.lower import lower


@dataclass
class Count:
    flops: int = 0
    comparisons: int = 0
    functions: Counter = field(default_factory=Counter)

    def __iadd__(self, other: "Count"):
        self.flops += other.flops
        self.comparisons += other.comparisons
        self.functions.update(other.functions)
        return self

    def cost(self) -> int:
        return self.flops + 20 * sum(self.functions.values())


def count(expr) -> Count:
    c = Count()
    if expr.is_Atom:
        return c
    if isinstance(expr, sp.Add):
        c.flops += len(expr.args) - 1
    elif isinstance(expr, sp.Mul):
        num = [a for a in expr.args if not (isinstance(a, sp.Pow) and a.exp.is_negative) and a != -1]
        den = [a for a in expr.args if isinstance(a, sp.Pow) and a.exp.is_negative]
        c.flops += max(len(num) - 1, 0) + (len(den) - 1 if den else 0) + (1 if den else 0)
        for a in num:
            c += count(a)
        for a in den:
            c += count(a.base) if a.exp == -1 else count(sp.Pow(a.base, -a.exp, evaluate=False))
        return c
    elif isinstance(expr, sp.Pow):
        e = expr.exp
        if e.is_Integer and 2 <= int(e) <= 4:
            c.flops += int(e) - 1
        elif e.is_Integer and -4 <= int(e) <= -1:
            c.flops += -int(e)
        elif abs(e) == sp.S.Half:
            c.functions["sqrt"] += 1
            c.flops += 1 if e.is_negative else 0
        else:
            c.functions["pow"] += 1
        c += count(expr.base)
        return c
    elif isinstance(expr, sp.Abs):
        return count(expr.args[0])
    elif isinstance(expr, sp.Piecewise):
        worst = Count()
        for e, cond in expr.args:
            c += count(cond) if cond is not sp.true else Count()
            branch = count(e)
            if branch.cost() > worst.cost():
                worst = branch
        c += worst
        return c
    elif isinstance(expr, sp.core.relational.Relational):
        c.comparisons += 1
    elif isinstance(expr, (sp.And, sp.Or)):
        pass
    elif isinstance(expr, sp.Function) and expr.func.__name__ in FUNCTIONS:
        c.functions[expr.func.__name__] += 1
    for a in expr.args:
        c += count(a)
    return c


def count_program(program: ir.StepProgram, cse: bool = True) -> dict:
    """{"blocks": {block: flops}, "functions": {name: calls}, "comparisons": n, "total": flops}."""
    blocks, functions, comparisons = {}, Counter(), 0
    for lb in lower(program, cse=cse):
        c = Count()
        for line in lb.lines:
            c += count(line.expr)
        if lb.layer is not None:  # loop body, one accumulate per sum, updates: all times l
            per = count(lb.layer.body)
            for _, e in lb.layer.sums:
                per += count(e)
                per.flops += 1
            for _, e in lb.layer.array_updates:
                per += count(e)
            c.flops += per.flops * lb.layer.count
            c.comparisons += per.comparisons * lb.layer.count
            for f, k in per.functions.items():
                c.functions[f] += k * lb.layer.count
        blocks[lb.name] = c.flops
        functions.update(c.functions)
        comparisons += c.comparisons
    return {"blocks": blocks, "functions": dict(sorted(functions.items())), "comparisons": comparisons,
            "total": sum(blocks.values())}
