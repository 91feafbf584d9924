"""Stage 4: lower a StepProgram to straight-line code, block by block.

Common-subexpression elimination runs per block over the block's signals and
next-state values together; then every sum shares its repeated numeric
coefficients (`share_coefficients`: c a - c b + d -> c (a - b) + d, one
multiplication fewer per repeat).  A reference signal that is a function of one
exact phase's sine and cosine alone is read from a table of its exact values
(`tabulate_references`).  The C backend prints this form, and the FLOP counter
counts it, so the counts describe the code that is emitted.
"""
from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.pyref import MODULES
from lnoc_codegen.symbolic import product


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
    tables: dict = field(default_factory=dict)  # name -> values of the block's TableReads
    large: bool = False  # lowered by linear_cse, printed in sympy's term order (LARGE_BLOCK_DOC)
    gate: object = None   # ir.Block.gate: the lines run only when it holds
    # a gated block's next values when the gate is false: (next symbol, expression), one per state
    # it updates (the state itself where the block gives none)
    otherwise: list = field(default_factory=list)


class TableRead(sp.Function):
    """A signal read from a flash table of its values at each count of an exact phase
    (`tabulate_references`): TableRead(Symbol(table name), Symbol(phase's state field)).
    No arithmetic: the FLOP counter counts nothing for it, the C printer prints the read."""
    nargs = 2

    @classmethod
    def eval(cls, *args):
        return None


DIRECT_TABLE_MAX = 2048  # entries of the tabulated reference signals in all (8 KiB of float flash)
DIRECT_TABLE_DOC = """A reference signal that depends on one exact phase's sine and cosine alone (y_d = 2 sin + 1,
y_d' = A w cos, ...) is read from a table of its values at the phase's q counts, computed at generation
in double from the same table sine and cosine the Python reference uses (the double build reads the same
doubles; the float build rounds each once, half an ulp), instead of its products and sums at run time.
Up to DIRECT_TABLE_MAX = 2048 entries in all, the signals in order; the rest compute as before."""


def tabulate_references(program: ir.StepProgram, lb: LoweredBlock, budget: int = DIRECT_TABLE_MAX) -> None:
    """In the reference block, each signal whose model expression reads only the sine and
    cosine of one exact single-table phase (and numbers) becomes a TableRead of its values,
    within `budget` entries; the block's temporaries nothing reads any more are dropped."""
    phases = [ph for ph in program.phases if ph.tabulated and not ph.two_level and not ph.split]
    block = next((b for b in program.blocks if b.name == lb.name), None)
    if lb.name != "reference" or not phases or block is None:
        return
    exprs = dict(block.assigns)
    for line in lb.lines:
        expr = exprs.get(line.target)
        if line.kind != "signal" or expr is None or expr.is_Atom:
            continue
        ph = next((ph for ph in phases if expr.free_symbols <= {ph.sin_symbol, ph.cos_symbol}), None)
        if ph is None or ph.modulus > budget:
            continue
        f = sp.lambdify([ph.sin_symbol, ph.cos_symbol], expr, modules=MODULES)
        name = f"{program.name}_{ph.name}_{line.target.name}"
        lb.tables[name] = [float(f(*ph.sin_cos(k))) for k in range(ph.modulus)]
        line.expr = TableRead(sp.Symbol(name), sp.Symbol(ph.name))
        budget -= ph.modulus
    if lb.tables:
        read = set().union(*(line.expr.free_symbols for line in lb.lines if line.kind != "temp"))
        for line in reversed([line for line in lb.lines if line.kind == "temp"]):
            if line.target not in read:
                lb.lines.remove(line)
            else:
                read |= line.expr.free_symbols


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


def _as_is(term, c, factors) -> bool:
    """Whether _product(c, factors) rebuilds `term` itself (no power unrolled into factors, no
    coefficient 1.0 dropped)."""
    return (c == 1) == (c is sp.S.One) and len(factors) == len(sp.Mul.make_args(term)) - (c is not sp.S.One)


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
    terms = [_factors(t) for t in expr.args]
    as_is = all(_as_is(t, c, fs) for t, (c, fs) in zip(expr.args, terms))
    return _factor_sum(terms, expr if as_is else None)


def _factor_sum(terms, unchanged=None):
    """terms: [(coefficient, [factors])] of a sum; the factored sum.  unchanged: the sum itself,
    returned when no factor is shared (rather than the same sum built again)."""
    sets = [set(fs) for _, fs in terms]
    counts: dict = {}
    for fset in sets:
        for f in fset:
            counts[f] = counts.get(f, 0) + 1
    top = max(counts.values(), default=0)
    if top < 2:
        if unchanged is not None:
            return unchanged
        return sp.Add(*[_product(c, fs) for c, fs in terms], evaluate=False)
    # the most shared factor; of several, the shortest printed, then the last in print order
    # (printed only among those: printing every candidate at every level was most of the time)
    f = max((f for f, n in counts.items() if n == top), key=lambda f: (-len(s := str(f)), s))
    inner, rest = [], []
    for (c, fs), fset in zip(terms, sets):
        if f in fset:   # a set: testing the list compared f with every factor of every term
            fs = list(fs)
            fs.remove(f)
            inner.append((c, fs))
        else:
            rest.append((c, fs))
    grouped = sp.Mul(f, _factor_sum(inner), evaluate=False)
    if not rest:
        return grouped
    return sp.Add(grouped, _factor_sum(rest), evaluate=False)


def _rebuild(expr, mapping: dict):
    """expr with the subtrees in `mapping` replaced, sums and products left unevaluated (as
    share_coefficients built them)."""
    if expr in mapping:
        return mapping[expr]
    if not isinstance(expr, sp.Basic) or expr.is_Atom:
        return expr
    args = tuple(_rebuild(a, mapping) for a in expr.args)
    if args == expr.args:
        return expr
    return expr.func(*args, evaluate=False) if (expr.is_Add or expr.is_Mul) else expr.func(*args)


def _scaled_products(expr, out: list) -> None:
    """Every product c x ... in expr with a numeric c that is neither +-1 nor +-2^k."""
    if not isinstance(expr, sp.Basic) or expr.is_Atom:
        return
    if expr.is_Mul:
        c, _ = expr.as_coeff_Mul()
        if c.is_Number and abs(c) != 1 and math.frexp(abs(float(c)))[0] != 0.5:
            out.append(expr)
    for a in expr.args:
        _scaled_products(a, out)


def share_scaled_factors(lb: LoweredBlock) -> None:
    """Products of one symbol x whose numeric coefficients differ by powers of two, c x a,
    2^k c x b, c x (in any lines of the block), share one product: t = c x, then t a,
    2^k t b, t.  A product by 2^k is an exponent add (LNOC_MUL2K), so m such products cost one
    multiplication by c instead of m; exact scaling, so only the association of each product
    changes (c x a rounds as (c x) a either way, c x a b as ((c x) a) b)."""
    count = 0
    while True:
        products: list = []
        for line in lb.lines:
            _scaled_products(line.expr, products)
        groups: dict = {}
        for m in dict.fromkeys(products):   # each distinct product once, in order
            c, rest = m.as_coeff_Mul()
            for x in sorted({f for f in sp.Mul.make_args(rest) if f.is_Symbol}, key=str):
                groups.setdefault((x, math.frexp(abs(float(c)))[0]), []).append(m)
        best = max(groups.items(), key=lambda kv: (len(kv[1]), -len(str(kv[0][0]))), default=(None, []))
        if len(best[1]) < 2:
            return
        (x, _), members = best
        coeffs = [m.as_coeff_Mul()[0] for m in members]
        c0 = max(set(abs(c) for c in coeffs), key=lambda c: (sum(abs(ci) == c for ci in coeffs), -float(c)))
        first = next(i for i, line in enumerate(lb.lines)
                     if any(m in members for m in sp.preorder_traversal(line.expr)))
        # a temporary that is c x already (CSE's) is the shared product; else a new one
        own = lb.lines[first] if (lb.lines[first].kind == "temp"
                                  and lb.lines[first].expr in members
                                  and lb.lines[first].expr.as_coeff_Mul()[0] == c0) else None
        t = own.target if own is not None else sp.Symbol(f"{lb.name}_k{count}", real=True)
        count += own is None
        mapping = {}
        for m, c in zip(members, coeffs):
            others = list(sp.Mul.make_args(m.as_coeff_Mul()[1]))
            others.remove(x)
            k = round(math.log2(abs(float(c)) / float(c0)))   # exact: the mantissas are equal
            scale = sp.Integer(2) ** k * (1 if c > 0 else -1)
            args = ([] if scale == 1 else [scale]) + [t] + others
            mapping[m] = args[0] if len(args) == 1 else sp.Mul(*args, evaluate=False)
        for line in lb.lines:
            if line is not own:
                line.expr = _rebuild(line.expr, mapping)
        if own is None:
            lb.lines.insert(first, Line(t, sp.Mul(c0, x, evaluate=False), "temp"))


def next_symbol(state: sp.Symbol) -> sp.Symbol:
    return sp.Symbol(f"next_{state.name}", real=True)


class _Increment(sp.Function):
    """x + d while sympy's CSE runs (`_wrap_increments`): the sum hidden, d still seen."""
    nargs = 2

    @classmethod
    def eval(cls, *args):
        return None


def _wrap_increments(exprs: list, states: list) -> list:
    """The next value of a state that is the state plus one product, x + c e p (a learning
    update), as _Increment(x, c e p) for sympy's CSE, which then still shares the product's
    parts but skips the sum: a sum of two terms has nothing to share when it occurs once and
    its state is a term of no other sum, and sympy's sign test of each sum (which sorts the
    terms of both signs) was half the lowering of a model with hundreds of estimates.
    states: the state of each expression, None for a signal."""
    seen, twice, in_sums = set(), set(), {}

    def walk(e):
        if e.is_Atom:
            return
        if e in seen:
            twice.add(e)
            return
        seen.add(e)
        if e.is_Add:
            for a in e.args:
                if a.is_Symbol:
                    in_sums[a] = in_sums.get(a, 0) + 1
        for a in e.args:
            walk(a)

    for e in exprs:
        walk(e)
    out = []
    for e, x in zip(exprs, states):
        if (x is not None and e.is_Add and len(e.args) == 2 and x in e.args and e not in twice
                and in_sums.get(x) == 1):
            d = e.args[1] if e.args[0] == x else e.args[0]
            if d.is_Mul:
                e = _Increment(x, d)
        out.append(e)
    return out


def _unwrap(e):
    return sp.Add(*e.args) if isinstance(e, _Increment) else e


LARGE_BLOCK = 400  # distinct subexpressions of a block above which it is lowered by linear_cse
LARGE_BLOCK_DOC = """A block with more than LARGE_BLOCK = 400 distinct subexpressions (a state-feedback model from
about 10 states on; the largest block of a shipped example, puma's network, has 301) is lowered by
lnoc's own CSE (`linear_cse`), whose work grows with the block, and prints its terms in sympy's internal
order; sympy's CSE, whose pairwise search of the products' arguments grows faster than the block (0.9 s
of the 30-state chain's 3,000-node auxiliary block), and its lexicographic term order (a sort per sum)
stay for the smaller blocks, so the C of every shipped example is what it was."""


def dag_size(exprs) -> int:
    """The number of distinct non-atomic subexpressions of exprs (each counted once)."""
    seen: set = set()
    stack = list(exprs)
    while stack:
        e = stack.pop()
        if e.is_Atom or e in seen:
            continue
        seen.add(e)
        stack.extend(e.args)
    return len(seen)


def _postorder(exprs) -> tuple[list, set]:
    """The distinct non-atomic subexpressions of exprs, each after its arguments, in the order a
    left-to-right walk of exprs first completes them; and the names of the symbols they read."""
    order, seen, names = [], set(), set()
    stack = [(e, False) for e in reversed(exprs)]
    while stack:
        e, done = stack.pop()
        if done:
            order.append(e)
            continue
        if e.is_Atom:
            if e.is_Symbol:
                names.add(e.name)
            continue
        if e in seen:
            continue
        seen.add(e)
        stack.append((e, True))
        stack.extend((a, False) for a in reversed(e.args))
    return order, names


class _Pairs:
    """The products' factors as integer ids, and the pairs of factors the products share:
    `take` replaces the most shared pair by a new factor (its product) in every product that
    has both, until no pair is in two products."""

    def __init__(self):
        self.ids: dict = {}         # factor expression -> id
        self.exprs: list = []       # id -> factor expression, or (a, b) for a pair's product
        self.muls: list = []        # product index -> its factor ids (a list, in order)
        self.count: dict = {}       # pair -> number of products that have it
        self.holders: dict = {}     # pair -> indices of the products that have it
        self.first: dict = {}       # pair -> the order in which it was first seen (for ties)
        self.heap: list = []

    def factor(self, expr) -> int:
        i = self.ids.get(expr)
        if i is None:
            i = self.ids[expr] = len(self.exprs)
            self.exprs.append(expr)
        return i

    def add(self, factors: list) -> None:
        k = len(self.muls)
        self.muls.append(factors)
        self._count(k, +1)

    def _count(self, k: int, delta: int) -> None:
        fs = self.muls[k]
        for x in range(len(fs)):
            for y in range(x + 1, len(fs)):
                pair = (fs[x], fs[y]) if fs[x] < fs[y] else (fs[y], fs[x])
                n = self.count.get(pair, 0) + delta
                self.count[pair] = n
                if delta > 0:
                    self.holders.setdefault(pair, set()).add(k)
                    self.first.setdefault(pair, len(self.first))
                    if n >= 2:
                        heapq.heappush(self.heap, (-n, self.first[pair], pair))
                else:
                    self.holders[pair].discard(k)

    def take(self) -> bool:
        """Replace the most shared pair (the first seen of equals); False when none is shared."""
        while self.heap:
            n, _, pair = heapq.heappop(self.heap)
            if -n != self.count[pair]:
                if self.count[pair] >= 2:
                    heapq.heappush(self.heap, (-self.count[pair], self.first[pair], pair))
                continue
            new = len(self.exprs)
            self.exprs.append(pair)
            for k in sorted(self.holders[pair]):
                self._count(k, -1)
                self.muls[k] = [f for f in self.muls[k] if f not in pair] + [new]
                self._count(k, +1)
            return True
        return False


def linear_cse(exprs: list, symbols) -> tuple[list, list]:
    """Common-subexpression elimination in time about linear in the size of the block, with the
    result of sympy.cse: (replacements [(symbol, expr)], the reduced exprs).  Two steps, as
    sympy's: first the pairs of factors that products share become one factor (the most shared
    pair first: c e_i of a learning row's c e_i p_j, c x_j of every row's h W_ij x_j; a
    coefficient's sign stays with its product, so -c a and c a b share c a), then every
    subexpression used twice or more is a temporary, numbered in the order a left-to-right walk
    completes it.  Sums share only whole subexpressions (sympy also pairs their terms)."""
    order, taken = _postorder(exprs)
    symbols = (sym for sym in symbols if sym.name not in taken)   # as sympy.cse: no name the block reads
    pairs = _Pairs()
    mul_index, signs = {}, {}
    for e in order:
        if not e.is_Mul:
            continue
        c, rest = e.as_coeff_Mul()
        factors = list(sp.Mul.make_args(rest)) if rest is not sp.S.One else []
        if c.is_Number and abs(c) != 1:
            factors.insert(0, abs(c))
        mul_index[e] = len(pairs.muls)
        signs[e] = -1 if (c.is_Number and c < 0) else 1
        pairs.add([pairs.factor(f) for f in factors])
    own = [list(fs) for fs in pairs.muls]   # each product's factors before the pairs are taken
    while pairs.take():
        pass

    def children(node):
        """The arguments the rebuilt node reads: factor ids of a product, expressions otherwise."""
        if isinstance(node, int):
            defn = pairs.exprs[node]
            return list(defn) if isinstance(defn, tuple) else [defn]
        if node in mul_index:
            return list(pairs.muls[mul_index[node]])
        return list(node.args)

    def key(node):
        """A factor id of a product's own factor is that expression; of a pair, the id."""
        if isinstance(node, int) and not isinstance(pairs.exprs[node], tuple):
            return pairs.exprs[node]
        return node

    uses: dict = {}
    for e in exprs:
        uses[e] = uses.get(e, 0) + 1
    for node in order + list(range(len(pairs.exprs))):
        if isinstance(node, int) and not isinstance(pairs.exprs[node], tuple):
            continue
        for a in children(node):
            a = key(a)
            if isinstance(a, sp.Basic) and a.is_Atom:
                continue
            uses[a] = uses.get(a, 0) + 1

    replacements, memo = [], {}

    def rebuild(node):
        node = key(node)
        if not isinstance(node, int) and node.is_Atom:
            return node
        if node in memo:
            return memo[node]
        if isinstance(node, int):            # a pair's product
            out = product([rebuild(a) for a in pairs.exprs[node]])
        elif node in mul_index:
            k = mul_index[node]
            args = [rebuild(a) for a in pairs.muls[k]]
            if pairs.muls[k] == own[k] and all(x is pairs.exprs[f] for x, f in zip(args, own[k])):
                out = node   # nothing of it changed
            else:
                out = product(([sp.S.NegativeOne] if signs[node] < 0 else []) + args)
        else:
            args = [rebuild(a) for a in node.args]
            out = node if all(x is y for x, y in zip(args, node.args)) else node.func(*args)
        if uses.get(node, 0) >= 2 and not out.is_Atom and not (out.is_Mul and len(out.args) == 2
                                                                   and out.args[0] is sp.S.NegativeOne
                                                                   and out.args[1].is_Atom):
            sym = next(symbols)
            replacements.append((sym, out))
            out = sym
        memo[node] = out
        return out

    for e in order:   # children first, so a temporary is numbered as a walk completes it
        rebuild(e)
    return replacements, [rebuild(e) for e in exprs]


def lowered(program: ir.StepProgram, cse: bool = True) -> list[LoweredBlock]:
    """`lower(program, cse)`, once per program and content: the budget estimate, the FLOP
    counts and the C backend of one command read the same lowering (lowering a 30-state model
    takes most of its generation).  The memo lives on the program and is keyed by what lowering
    reads (name, phases, each block's assigns and updates), so a program changed after it was
    lowered is lowered again.  The blocks are shared: read them, do not change them."""
    key = (cse, program.name, tuple(program.phases),
           tuple((b.name, b.doc, tuple(b.assigns), tuple(b.updates), id(b) if isinstance(b, ir.LayerBlock) else 0)
                 for b in program.blocks))
    memo = program.__dict__.setdefault("_lowered", {})   # cse -> (key, blocks)
    if cse not in memo or memo[cse][0] != key:
        memo[cse] = (key, lower(program, cse))
    return memo[cse][1]


def lower(program: ir.StepProgram, cse: bool = True) -> list[LoweredBlock]:
    """Every block of the program as straight-line code (a LayerBlock as its loop); a new
    lowering each call (`lowered` reuses one)."""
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
            names = sp.numbered_symbols(f"{b.name}_t", real=True)
            lb.large = dag_size(exprs) > LARGE_BLOCK
            if lb.large:   # linear_cse pairs no terms of sums: the learning updates need no wrapping
                found, exprs = linear_cse(exprs, names)
            else:
                exprs = _wrap_increments(exprs, [None] * len(b.assigns) + [s for s, _ in b.updates])
                found, exprs = sp.cse(exprs, symbols=names, order="none")
                exprs = [_unwrap(e) for e in exprs]
            temps = dict(found)
        placed: set = set()

        def place(expr):
            # a temporary goes right before its first use, after what it uses (by name: the
            # free symbols are plain Symbols, whose str is their name)
            for sym in sorted((s for s in expr.free_symbols if s in temps), key=lambda s: s.name):
                if sym not in placed:
                    place(temps[sym])
                    placed.add(sym)
                    lb.lines.append(Line(sym, temps[sym], "temp"))

        for (target, kind), e in zip(targets, exprs):
            place(e)
            lb.lines.append(Line(target, e, kind))
        for line in lb.lines:
            line.expr = share_coefficients(factor_common(line.expr))
        share_scaled_factors(lb)
        tabulate_references(program, lb)
        if b.gate is not None:
            lb.gate = b.gate
            other = dict(b.else_updates)
            lb.otherwise = [(next_symbol(s), other.get(s, s)) for s, _ in b.updates]
        out.append(lb)
    return out
