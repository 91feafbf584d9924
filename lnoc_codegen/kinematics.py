"""Forward kinematics of a serial manipulator from its D-H table, and its Jacobian written
linear in the link parameters (Property 1 of chapter 6, J = W phi(theta)).

A D-H row is (a_i, alpha_i, d_i) with the joint angle theta_i as the variable (the thesis's
Tables 6.1 and 6.3): A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), and the end-effector
position is the translation of A_1 ... A_n.  The twist angles alpha_i are numbers; a_i and
d_i may be numbers or sympy symbols (the link parameters).

Because the rotations depend on theta and alpha only, the position is affine in the
translation parameters: f(theta) = c(theta) + sum_j p_j g_j(theta).  Its Jacobian is then
J = J_c + sum_j p_j G_j with G_j = dg_j / dtheta, i.e. J = W phi with W = [p_1 I_m, ..., p_k I_m]
and phi = [G_1; ...; G_k] (mk x n): every non-null element of W is a link length or offset,
as Property 1 states.  The expressions are polynomials in s_i = sin(theta_i), c_i = cos(theta_i)
(`trig_symbols`), so a step computes six sines and six cosines and nothing else transcendental.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

DH_COLUMNS = ("a", "alpha", "d")


def trig_symbols(n: int) -> tuple[list, list]:
    """The symbols s_i, c_i that stand for sin(theta_i), cos(theta_i) in the expressions."""
    return ([sp.Symbol(f"s{i}", real=True) for i in range(n)], [sp.Symbol(f"c{i}", real=True) for i in range(n)])


def _exact_trig(alpha) -> tuple:
    """cos and sin of a twist angle, exact for multiples of pi/6 (so 0 stays 0)."""
    a = sp.nsimplify(alpha, [sp.pi]) if not isinstance(alpha, sp.Basic) else alpha
    return sp.cos(a), sp.sin(a)


def dh_matrix(a, alpha, d, s, c) -> sp.Matrix:
    """A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha), with s, c the sine and cosine of theta."""
    ca, sa = _exact_trig(alpha)
    return sp.Matrix([[c, -s * ca, s * sa, a * c],
                      [s, c * ca, -c * sa, a * s],
                      [0, sa, ca, d],
                      [0, 0, 0, 1]])


def position(dh) -> sp.Matrix:
    """The end-effector position (3 x 1) in s_i, c_i and the table's symbols."""
    s, c = trig_symbols(len(dh))
    T = sp.eye(4)
    for i, (a, alpha, d) in enumerate(dh):
        T = (T * dh_matrix(a, alpha, d, s[i], c[i])).applyfunc(sp.expand)
    return T[:3, 3]


def d_dtheta(expr, i: int, n: int):
    """d/dtheta_i of an expression in s_i, c_i: s_i' = c_i, c_i' = -s_i."""
    s, c = trig_symbols(n)
    return sp.expand(sp.diff(expr, s[i]) * c[i] - sp.diff(expr, c[i]) * s[i])


def jacobian(pos: sp.Matrix, n: int) -> sp.Matrix:
    """d pos / d theta (3 x n)."""
    return sp.Matrix(pos.rows, n, lambda r, i: d_dtheta(pos[r], i, n))


@dataclass
class LinearKinematics:
    """f(theta) = const + sum_j p_j g[j], J = Jc + sum_j p_j G[j] (Property 1), in s_i, c_i.

    params: the link-parameter symbols p_j (k of them); g[j]: 3 x 1; G[j]: 3 x n; const: the
    part of f without them (with the known parameters substituted); Jc its Jacobian."""

    n: int
    params: list
    const: sp.Matrix
    g: list
    G: list
    Jc: sp.Matrix

    def W(self) -> sp.Matrix:
        """W = [p_1 I_3, ..., p_k I_3] (3 x 3k)."""
        return sp.Matrix.hstack(*[p * sp.eye(3) for p in self.params])

    def phi(self) -> sp.Matrix:
        """phi(theta) = [G_1; ...; G_k] (3k x n), the kinematic regressor of (6.2)."""
        return sp.Matrix.vstack(*self.G)


def linear_kinematics(dh, unknown, known: dict) -> LinearKinematics:
    """Split the table's forward kinematics into the parts that multiply each unknown
    parameter (symbols, in order) and the rest (the known symbols given their values).
    Raises ValueError when the position is not affine in an unknown (it cannot be: a and d
    enter A_i linearly; the check guards a table written with a symbol in alpha)."""
    n = len(dh)
    pos = position(dh)
    g = []
    for p in unknown:
        gj = pos.diff(p).applyfunc(sp.expand)
        if any(e.has(p) for e in gj) or any(e.has(*unknown) for e in gj):
            raise ValueError(f"the position is not affine in {p}")
        g.append(gj)
    const = (pos - sum((p * gj for p, gj in zip(unknown, g)), sp.zeros(3, 1))).applyfunc(sp.expand)
    const = const.xreplace({sp.Symbol(str(k), real=True) if isinstance(k, str) else k: v
                            for k, v in known.items()}).applyfunc(sp.expand)
    g = [gj.xreplace({k: v for k, v in known.items() if isinstance(k, sp.Symbol)}) for gj in g]
    return LinearKinematics(n, list(unknown), const, g, [jacobian(gj, n) for gj in g], jacobian(const, n))


def numeric(expr_matrix: sp.Matrix, n: int, extra=()):
    """A numpy function of (theta, *extra) for a matrix in s_i, c_i (for the host tools)."""
    import numpy as np

    s, c = trig_symbols(n)
    f = sp.lambdify([s, c, *extra], expr_matrix, modules="numpy")

    def call(theta, *args):
        th = np.asarray(theta, dtype=float)
        return np.asarray(f(np.sin(th), np.cos(th), *args), dtype=float)

    return call


# -- the factored evaluation a step computes ------------------------------------------------
#
# Expanded in s_i, c_i the JACO2's Jacobian is ~400 operations; evaluated along the chain it is
# a fraction of that.  With R_i the rotation of frames 0..i (R_0 = I, R_{i+1} = R_i Rz(theta_i)
# Rx(alpha_i)), z_i = R_i e_z and x_{i+1} = R_{i+1} e_x, the position is
#     f = sum_i d_i z_i + a_i x_{i+1},
# d_i z_i moves with the joints 0..i-1 and a_i x_{i+1} with 0..i, and since d v / d theta_q =
# z_q x v for a vector v carried by joint q,
#     J[:, q] = z_q x w_q,   w_q = sum of p v over the terms that joint q carries
# (w_q is the vector from joint q's axis to the end effector): g_j = v of parameter j's term,
# and G_j[:, q] = z_q x g_j for the joints that carry it -- the same W phi, factored.


@dataclass
class Term:
    """One translation of the table: value (a number or a parameter symbol) times the unit
    vector `vector` (3 expressions), carried by the joints 0..last (last = -1: none)."""

    value: object
    vector: list
    last: int


class Lazy:
    """Named intermediate expressions, assigned as signals only when an output uses them
    (a generated step must not compute a value it does not read)."""

    def __init__(self):
        self.defs: dict = {}

    def define(self, name: str, expr):
        expr = sp.expand(sp.sympify(expr))
        if expr.is_Number or expr.is_Symbol or (-expr).is_Symbol:
            return expr
        sym = sp.Symbol(name, real=True)
        self.defs[sym] = expr
        return sym

    def emit(self, assign, roots) -> None:
        """assign(symbol, expr) for every definition the roots need, in definition order."""
        need, todo = set(), [sp.sympify(r) for r in roots]
        while todo:
            for s in todo.pop().free_symbols:
                if s in self.defs and s not in need:
                    need.add(s)
                    todo.append(self.defs[s])
        for sym, expr in self.defs.items():
            if sym in need:
                assign(sym, expr)

    def expand(self, expr):
        """expr with every definition substituted (for checks)."""
        expr = sp.sympify(expr)
        while expr.free_symbols & set(self.defs):
            expr = expr.xreplace(self.defs)
        return sp.expand(expr)


def rotation_chain(dh, s, c, lazy: Lazy, prefix: str = "R") -> list:
    """R_0 .. R_n as 3 x 3 lists of expressions (entries named R{i}_{row}{col})."""
    R = [sp.eye(3)]
    for i, (_, alpha, _) in enumerate(dh):
        ca, sa = _exact_trig(alpha)
        M = sp.Matrix([[c[i], -s[i] * ca, s[i] * sa], [s[i], c[i] * ca, -c[i] * sa], [0, sa, ca]])
        P = R[-1] * M
        R.append(sp.Matrix(3, 3, lambda r, q: lazy.define(f"{prefix}{i + 1}_{r}{q}", P[r, q])))
    return R


def chain_terms(dh, R) -> list[Term]:
    """The translations d_i z_i and a_i x_{i+1} of the table, non-zero ones only."""
    terms = []
    for i, (a, _, d) in enumerate(dh):
        if d != 0:
            terms.append(Term(d, list(R[i][:, 2]), i - 1))
        if a != 0:
            terms.append(Term(a, list(R[i + 1][:, 0]), i))
    return terms


def cross(u, v) -> list:
    return [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]


def chain_jacobian(R, terms, values: dict, lazy: Lazy, n: int) -> sp.Matrix:
    """J (3 x n) = [z_q x w_q], with each term's value from `values` (parameter -> expression;
    numbers stay), w_q by a backward sum."""
    J = sp.zeros(3, n)
    w = [0, 0, 0]
    for q in reversed(range(n)):
        for tm in terms:
            if tm.last == q:
                v = values.get(tm.value, tm.value)
                w = [w[r] + v * tm.vector[r] for r in range(3)]
        w = [lazy.define(f"w{q}_{r}", w[r]) for r in range(3)]
        col = cross(list(R[q][:, 2]), w)
        for r in range(3):
            J[r, q] = lazy.define(f"J_{r}_{q}", col[r])
    return J
