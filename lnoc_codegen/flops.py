"""FLOP counting in the thesis's sense (section 2.4.4): one addition,
subtraction, multiplication or division is one FLOP.  Math-library calls
(sqrt, sin, ...) are listed by name, comparisons separately.  Negation and
fabs are free (sign-bit operations).  The count walks the lowered code with the
same rules the C printer uses to print it; for a Piecewise the costliest
branch counts (worst case per step).

Besides the FLOP totals the counter keeps the operations by kind, per block
(`count_program(...)["ops"]`), which is what a cycle estimate needs: on the
ATmega328P a division costs several multiplications and a math call dozens
(`lnoc_codegen.budget`).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.backends.c.printer import FUNCTIONS, power_of_two_exponent
from lnoc_codegen.lower import lowered


@dataclass
class Count:
    """Operations of an expression (or a block) by kind; `flops` is their sum."""

    add: int = 0  # additions and subtractions
    mul: int = 0  # multiplications
    div: int = 0  # divisions
    comparisons: int = 0
    functions: Counter = field(default_factory=Counter)
    pow2: int = 0  # of the multiplications, those by +-2^k (an exponent add in the float build)

    @property
    def flops(self) -> int:
        return self.add + self.mul + self.div

    def __iadd__(self, other: "Count"):
        self.add += other.add
        self.mul += other.mul
        self.div += other.div
        self.comparisons += other.comparisons
        self.functions.update(other.functions)
        self.pow2 += other.pow2
        return self

    def scaled(self, k: int) -> "Count":
        """k times this count (a loop body run k times)."""
        return Count(self.add * k, self.mul * k, self.div * k, self.comparisons * k,
                     Counter({f: n * k for f, n in self.functions.items()}), self.pow2 * k)

    def cost(self) -> int:
        return self.flops + 20 * sum(self.functions.values())

    def ops(self) -> dict:
        """{"add": n, "mul": n, "div": n, "cmp": n, "calls": {name: n}, "scaled": n (of "mul")}"""
        return {"add": self.add, "mul": self.mul, "div": self.div, "cmp": self.comparisons,
                "calls": dict(sorted((f, n) for f, n in self.functions.items() if n)), "scaled": self.pow2}


def count(expr) -> Count:
    c = Count()
    if expr.is_Atom:
        return c
    if isinstance(expr, sp.Add):
        c.add += len(expr.args) - 1
    elif isinstance(expr, sp.Mul):
        num = [a for a in expr.args if not (isinstance(a, sp.Pow) and a.exp.is_negative) and a != -1]
        den = [a for a in expr.args if isinstance(a, sp.Pow) and a.exp.is_negative]
        # a*b*c / (d*e): the numerator's and the denominator's products, then one division
        c.mul += max(len(num) - 1, 0) + (len(den) - 1 if den else 0)
        c.div += 1 if den else 0
        coeff = expr.as_coeff_Mul()[0]
        if len(num) >= 2 and coeff.is_Number and power_of_two_exponent(float(coeff)) is not None:
            c.pow2 += 1   # printed as LNOC_MUL2K (printer._scaled_head)
        for a in num:
            c += count(a)
        for a in den:
            c += count(a.base) if a.exp == -1 else count(sp.Pow(a.base, -a.exp, evaluate=False))
        return c
    elif isinstance(expr, sp.Pow):
        e = expr.exp
        if e.is_Integer and 2 <= int(e) <= 4:
            c.mul += int(e) - 1
        elif e.is_Integer and -4 <= int(e) <= -1:  # 1/(x*x*...)
            c.mul += -int(e) - 1
            c.div += 1
        elif abs(e) == sp.S.Half:
            c.functions["sqrt"] += 1
            c.div += 1 if e.is_negative else 0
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


def count_layer(layer: ir.LayerBlock) -> tuple[Count, Count]:
    """One iteration of a LayerBlock's loops: (forward: body and sums, learning: array updates).
    Each sum costs one accumulating addition besides its term."""
    forward = count(layer.body)
    for _, e in layer.pre:
        forward += count(e)
    for _, e in layer.sums:
        forward += count(e)
        forward.add += 1
    learning = Count()
    for _, e in layer.array_updates:
        learning += count(e)
    return forward, learning


def table_reads(layer: ir.LayerBlock) -> int:
    """Flash-table entries one iteration of a LayerBlock's forward loop reads."""
    syms = set().union(*(e.free_symbols for e in layer.forward_exprs())).union(*(e.free_symbols for _, e in layer.sums))
    return sum(1 for sym, _ in layer.tables.values() if sym in syms)


def count_program(program: ir.StepProgram, cse: bool = True) -> dict:
    """{"blocks": {block: flops}, "functions": {name: calls}, "comparisons": n, "total": flops,
        "ops": {block: {"add": n, "mul": n, "div": n, "cmp": n, "calls": {name: n}}}}.

    A LayerBlock's loops count per iteration times the trip count, its learning (the array
    updates, which the C runs when the state advances) with the block; its "ops" entry also
    has "iterations" (trips of each of its two loops per step, forward and learning),
    "table_reads" (flash-table entries read per step) and "learning" (the part of its
    counts that is the learning loop, same keys as a block's)."""
    blocks, functions, comparisons, ops = {}, Counter(), 0, {}
    for lb in lowered(program, cse=cse):
        c = Count()
        for line in lb.lines:
            c += count(line.expr)
        extra = {}
        if lb.layer is not None:  # loop body, one accumulate per sum, updates: all times l
            forward, learning = count_layer(lb.layer)
            learning = learning.scaled(lb.layer.count)
            c += forward.scaled(lb.layer.count)
            c += learning
            extra = {"iterations": lb.layer.count, "table_reads": table_reads(lb.layer) * lb.layer.count,
                     "learning": learning.ops()}
        blocks[lb.name] = c.flops
        ops[lb.name] = c.ops() | extra
        functions.update(c.functions)
        comparisons += c.comparisons
    return {"blocks": blocks, "functions": dict(sorted(functions.items())), "comparisons": comparisons,
            "total": sum(blocks.values()), "ops": ops}
