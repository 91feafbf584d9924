"""The projection network of chapter 6 in discrete time, and its learning law.

(6.9a,b) is  eps u' = -u + P(u - (A u + b - J^ T lambda)),  eps lambda' = c - J^ u,  with
c = r_d' + zeta (r_d - r) and P the projection onto the box Omega.  Its equilibrium is the QP
(6.4) (Theorem 1); eps = 1e-4 s makes it ~100 times faster than a 100 Hz step, so explicit Euler
at h is unstable (h / eps far beyond the bound `lnoc check` prints).  What the network computes
within one step is its fixed point, and that is what `iteration` computes:

    u = P(A^-1 (J^T lambda - b))                      (6.9a at rest, A diagonal: exact per joint)
    lambda <- lambda + w S (c - J^ u),  S = (J^ A^-1 J^T + delta I)^-1      (6.9b, preconditioned)

N sweeps a step, warm-started from the last lambda.  It is Uzawa's projected dual ascent:
the dual of (6.4) is concave with a gradient (c - J^ u(lambda)) whose Lipschitz matrix is
J_F A^-1 J_F^T <= S^-1 (F the joints off their bounds), so a step w in (0, 2) converges for any
J^; with no bound active one sweep is the exact QP solution (up to delta).  Remark 4's "Euler
difference rule" is the same iteration with S = I and w = h / eps (`euler`, the thesis's
scheme), stable only for h / eps below 1 / sigma_max(J)^2 or so.

The learning (6.9c), W^' = -nu (W^ phi u - r') u^T phi^T, is written for the parameter vector p
of W = [p_1 I, ..., p_k I] and discretised on what a step measures: over one step the arm moved
from theta_{k-1} to theta_k and r by y = r_k - r_{k-1}, and since f is affine in p,
y = Phi p exactly with Phi = [g_j(theta_k) - g_j(theta_{k-1})] (no differentiator, no
approximation of r').  With Phi ~ phi u h and y ~ r' h the law is p' = -(nu / h^2) Phi^T (Phi p - y);
its backward-Euler step over h,

    p+ = p - Phi^T ((h / nu) I + Phi Phi^T)^-1 (Phi p - y),

is stable for every nu (explicit Euler needs h nu |phi u|^2 < 2: at nu = 1e4, h = 10 ms and
|phi u| ~ 0.5 m/s it is 25) and costs one 3 x 3 solve.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.blocks.common import num, real


def clip(x, lo, hi):
    """min(max(x, lo), hi), the projection onto [lo, hi] (two comparisons)."""
    return sp.Piecewise((lo, x < lo), (hi, x > hi), (x, True))


def smaller(a, b):
    return sp.Piecewise((a, a < b), (b, True))


def larger(a, b):
    return sp.Piecewise((a, a > b), (b, True))


def joint_bounds(block, theta, qdot_min, qdot_max, limits, k_limit) -> tuple[list, list]:
    """eta^-, eta^+ per joint: the velocity box, with the angle limits folded in (Remark 3)."""
    lo, hi = [], []
    for i, th in enumerate(theta):
        lo_i, hi_i = num(qdot_min[i]), num(qdot_max[i])
        if limits is not None:
            lo_i = larger(lo_i, -num(k_limit) * (th - num(limits[i][0])))
            hi_i = smaller(hi_i, -num(k_limit) * (th - num(limits[i][1])))
            lo_i = block.assign(real(f"eta_lo_{i}"), lo_i)
            hi_i = block.assign(real(f"eta_hi_{i}"), hi_i)
        lo.append(lo_i)
        hi.append(hi_i)
    return lo, hi


class SpdSolver:
    """x = M^-1 v for a symmetric positive definite m x m matrix M, by an LDL^T factorisation
    assigned once as signals (m divisions), then any number of right-hand sides."""

    def __init__(self, block, M: sp.Matrix, prefix: str):
        m = M.rows
        self.block, self.m, self.prefix, self._count = block, m, prefix, 0
        L = [[None] * m for _ in range(m)]
        dinv = [None] * m
        d = [None] * m
        for j in range(m):
            dj = M[j, j] - sum(L[j][q] ** 2 * d[q] for q in range(j))
            d[j] = block.assign(real(f"{prefix}_d{j}"), dj)
            dinv[j] = block.assign(real(f"{prefix}_di{j}"), 1 / d[j])
            for i in range(j + 1, m):
                lij = (M[i, j] - sum(L[i][q] * L[j][q] * d[q] for q in range(j))) * dinv[j]
                L[i][j] = block.assign(real(f"{prefix}_l{i}{j}"), lij)
        self.L, self.dinv = L, dinv

    def solve(self, v) -> list:
        m, L, name = self.m, self.L, f"{self.prefix}_x{self._count}"
        self._count += 1
        z = []
        for i in range(m):
            z.append(v[i] - sum(L[i][q] * z[q] for q in range(i)))
        z = [self.block.assign(real(f"{name}_z{i}"), zi * self.dinv[i]) for i, zi in enumerate(z)]
        x = [None] * m
        for i in reversed(range(m)):
            x[i] = self.block.assign(real(f"{name}_{i}"), z[i] - sum(L[q][i] * x[q] for q in range(i + 1, m)))
        return x


def best_response(block, J, lam, b, Ainv, lo, hi, name: str) -> list:
    """u = P(A^-1 (J^T lambda - b)): (6.9a) at rest, the exact minimiser over the box."""
    n = J.cols
    return [block.assign(real(f"{name}_{i}"),
                         clip(num(Ainv[i]) * (sum(J[r, i] * lam[r] for r in range(J.rows)) - b[i]), lo[i], hi[i]))
            for i in range(n)]


def iteration(block, J, lam, b, Ainv, lo, hi, c, sweeps: int, relax: float, delta: float) -> tuple[list, list]:
    """`sweeps` sweeps of the preconditioned projection iteration from lambda (module doc);
    returns (u, lambda after the last sweep)."""
    m = J.rows
    M = sp.Matrix(m, m, lambda r, q: sum(num(Ainv[i]) * J[r, i] * J[q, i] for i in range(J.cols))
                  + (num(delta) if r == q else 0))
    solver = SpdSolver(block, M, "pre")
    u = best_response(block, J, lam, b, Ainv, lo, hi, "uc0")
    for s in range(sweeps):
        resid = [block.assign(real(f"res{s}_{r}"), c[r] - sum(J[r, i] * u[i] for i in range(J.cols)))
                 for r in range(m)]
        step = solver.solve(resid)
        lam = [block.assign(real(f"lam{s + 1}_{r}"), lam[r] + num(relax) * step[r]) for r in range(m)]
        u = best_response(block, J, lam, b, Ainv, lo, hi, f"uc{s + 1}")
    return u, lam


def euler(block, J, uc, lam, A, b, lo, hi, c, alpha: float) -> tuple[list, list]:
    """One explicit-Euler step of (6.9a,b) at h (alpha = h / eps): the next u-check and lambda."""
    n, m = J.cols, J.rows
    a = num(alpha)
    grad = [num(A[i]) * uc[i] + b[i] - sum(J[r, i] * lam[r] for r in range(m)) for i in range(n)]
    u_next = [block.assign(real(f"uc_next_{i}"), uc[i] + a * (-uc[i] + clip(uc[i] - grad[i], lo[i], hi[i])))
              for i in range(n)]
    lam_next = [block.assign(real(f"lam_next_{r}"), lam[r] + a * (c[r] - sum(J[r, i] * uc[i] for i in range(n))))
                for r in range(m)]
    return u_next, lam_next


def learning(block, dg: list, y: list, p: list, h: float, nu: float, gate, outlier: float) -> list:
    """Backward Euler of (6.9c) on the step's displacement (module doc): dg[j] the change of
    g_j (3 entries each), y the measured change of r, p the estimates; gate 0 on the first step
    (nothing measured yet), 1 after.  A step whose prediction error |Phi p - y| exceeds
    `outlier` (m) does not learn: no joint motion of one step moves the end effector that far,
    so the step saw something else (a tool change, a glitch of the position sensor) that
    (6.9c), which assumes W constant, would read as a huge parameter error.  Returns the next
    estimates."""
    m, k = len(y), len(p)
    e = [block.assign(real(f"lerr_{r}"), sum(dg[j][r] * p[j] for j in range(k)) - y[r]) for r in range(m)]
    gate = block.assign(real("learn_on"), sp.Piecewise((0, sum(v ** 2 for v in e) > num(outlier ** 2)), (gate, True)))
    M = sp.Matrix(m, m, lambda r, q: sum(dg[j][r] * dg[j][q] for j in range(k)) + (num(h / nu) if r == q else 0))
    x = SpdSolver(block, M, "lrn").solve(e)
    return [block.assign(real(f"{p[j]}_next"), p[j] - gate * sum(dg[j][r] * x[r] for r in range(m)))
            for j in range(k)]
