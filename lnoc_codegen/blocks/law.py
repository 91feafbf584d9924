"""The LNOC law (3.13) for m = 1.

With w(tau) = [1, tau, ..., tau^rho/rho!], Y_d = [y_d, ..., y_d^(rho)] and
Y^ = [y, ..., y^(rho-1), W1^ phi1], minimising the Taylor-expanded cost (3.11)
over u gives

    u = (W2^ phi2)^(-1) (Y_d - Y^) v^T / kappa,
    v_j = T^(rho+1+j) / ((rho+1+j) rho! j!),  kappa = v_rho.

The coefficients v_j / kappa are exact rationals in T, emitted as one literal
each (for rho = 2: 10/(3T^2), 5/(2T), 1).  Regularisation (Remark 1):

tikhonov  u = Q M n / (Q M^2 + nu) = M n / (M^2 + nu/Q), M = W2^ phi2, n = (Y_d - Y^) v^T / kappa:
          the minimiser of Psi + nu u^2 (a control weight R = nu, as in
          (2.17)); the denominator is >= nu > 0, so it never divides by zero.
shift     u = n / (M + nu), Remark 1 literally; divides by zero at M = -nu.
floor     u = n / M~, M~ = M with its magnitude floored at nu (copysign(nu, M)
          when |M| < nu): Remark 1 applied only where M is near singular.
          Never divides by zero, and costs one comparison and one division:
          three FLOPs (~400 AVR cycles) less than tikhonov.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import copysign, fmt, num, param, real
from lnoc_codegen.symbolic import law_weights

REGULARISATIONS = ("tikhonov", "shift", "floor")


@dataclass(frozen=True)
class LawSpec:
    """The design of the law (3.13), m = 1: relative degree rho, horizon T, and the
    regularisation of Remark 1 (one of REGULARISATIONS) with weight Q and nu.

    regularisation "none" divides by M as it is (Q and nu unused): only for a
    caller that keeps M away from 0 itself (the model-free family's F' >= d0,
    `build_given`)."""

    rho: int
    T: float
    regularisation: str
    Q: float = 1.0
    nu: float = 0.0

    def __post_init__(self):
        if self.regularisation not in REGULARISATIONS + ("none",):
            raise ValueError(f"LawSpec: unknown regularisation {self.regularisation!r}, use one of {REGULARISATIONS}")


@dataclass(frozen=True)
class MimoLawSpec:
    """The design of the MIMO law (2.26): relative degree rho, horizon T, output
    weight Q and control weight R (scalar or per-output / per-input diagonal),
    and nu of Remark 7."""

    rho: int
    T: float
    Q: object
    R: object
    nu: float


def build(spec: LawSpec, *, ref, ys, W1, phi1, W2, phi2, Wd=None, dead_zone_width=None, dead_zone_M0=None):
    """ref: [y_d .. y_d^(rho)]; ys: [y .. y^(rho-1)] as the controller has them;
    W1, W2: the estimate symbols of W1^, W2^; phi1, phi2: their basis functions.
    Wd: the estimate symbols of the dead-zone's Wd^ (one per phi2 entry, model.DeadZoneInverse),
    or None; dead_zone_width: the width of its smooth sign (input units); dead_zone_M0: |M| at
    the initial estimates, which scales n into input units for that sign.

    The basis functions become signals phi1_i, phi2_i here, computed once per
    step and shared with the auxiliary system's learning laws.
    Returns (block, u_raw, f1, M, phi1, phi2, D): f1 = W1^ phi1, M = W2^ phi2, the basis as the
    signals and D = Wd^ phi2 (None without a dead-zone).

    With a dead-zone the law inverts it (Tao & Kokotovic 1994): u = (n + D sgn~(n / M0)) / M~
    (M~ the regularised M: the same one division), sgn~ the smooth sign of width
    `dead_zone_width` on n / M0, the input the law asks for at the initial gain (no second
    division; at an estimate M^ the sign's width in input units is width M0 / M^): the plant's
    dz(u) is then n / M~, the input the law asked for."""
    rho, T, Q, nu, regularisation = spec.rho, spec.T, spec.Q, spec.nu, spec.regularisation
    block = ir.Block("law", f"LNOC law (3.13), rho = {rho}, T = {fmt(T)}, Q = {fmt(Q)}, nu = {fmt(nu)} ({regularisation})"
                     + (", dead-zone inverse" if Wd is not None else ""))
    phi1 = [e if e.is_Atom else block.assign(real(f"phi1_{i}"), e) for i, e in enumerate(map(sp.sympify, phi1))]
    phi2 = [e if e.is_Atom else block.assign(real(f"phi2_{i}"), e) for i, e in enumerate(map(sp.sympify, phi2))]
    f1 = block.assign(real("W1phi1"), sum(w * p for w, p in zip(W1, phi1)))
    M = block.assign(real("W2phi2"), sum(w * p for w, p in zip(W2, phi2)))
    if Wd is None:
        return (block, _near_optimal(block, spec, ref, ys, f1, M), f1, M, phi1, phi2, None)
    D = block.assign(real("Wdphi2"), sum(w * p for w, p in zip(Wd, phi2)))
    u_raw = _near_optimal(block, spec, ref, ys, f1, M,
                          add=lambda n: D * smooth_sign(n, float(dead_zone_width) * float(dead_zone_M0)))
    return block, u_raw, f1, M, phi1, phi2, D


def smooth_sign(x, width: float):
    """min(max(x / width, -1), 1): two comparisons and a multiplication by 1 / width."""
    z = num(1.0 / float(width)) * x
    return sp.Piecewise((-1, z < -1), (1, z > 1), (z, True))


def build_given(spec: LawSpec, *, ref, ys, f1, M, doc: str):
    """(3.13) with the drift f1 and the input gain M given (model-free family, (4.15)/(4.16)):
    u = (sum_i g_i (y_d^(i) - y^(i)) + y_d^(rho) - f1) / M, M already kept >= d0 > 0
    (spec's regularisation "none"); doc: the block's description."""
    block = ir.Block("law", doc)
    return block, _near_optimal(block, spec, ref, ys, f1, M)


def _near_optimal(block, spec: LawSpec, ref, ys, f1, M, add=None):
    """u_raw = n / M regularised (REGULARISATIONS); add(n): a term added to n first (the
    dead-zone inverse)."""
    rho, Q, nu, regularisation = spec.rho, spec.Q, spec.nu, spec.regularisation
    v, kappa = law_weights(rho, spec.T)
    yhat = list(ys) + [f1]
    # errors first, gains after: in float, 3.3e6 * (y_d - y) keeps the error's
    # digits where 3.3e6 * y_d - 3.3e6 * y would cancel them away
    e = [block.assign(real(f"law_e{j}"), ref[j] - yhat[j]) for j in range(rho + 1)]
    # the gains v_j / kappa: literals, or derived constants when T is tunable
    n = sum(param(block, f"g{j}", v[j] / kappa) * e[j] for j in range(rho + 1))
    n = block.assign(real("law_n"), n)
    if add is not None:
        n = block.assign(real("law_n_dz"), n + add(n))
    if regularisation == "tikhonov":
        u_raw = M * n / (M * M + param(block, "nu_over_Q", sp.sympify(nu) / Q))  # = Q M n / (Q M^2 + nu)
    elif regularisation == "floor":
        nu_ = param(block, "nu", nu)
        Mf = block.assign(real("law_M_floored"), sp.Piecewise((copysign(nu_, M), sp.Abs(M) < nu_), (M, True)))
        u_raw = n / Mf
    elif regularisation == "none":
        u_raw = n / M
    else:
        u_raw = n / (M + param(block, "nu", nu))
    return block.assign(real("u_raw"), u_raw)


def build_mimo(spec: MimoLawSpec, *, ref, yhat, M):
    """The MIMO law (2.26) with the regularisation of Remark 7 (chapter 2):

        u = (T R + nu I + kappa M^T Q M)^(-1) (Q M)^T (Y_d - Y^) v^T

    ref[i][j] = y_d,i^(j); yhat[i][j] = Y^_ij (y_i, L_f^ h_i, ..., L_f^^rho h_i);
    M = L_g^ L_f^^(rho-1) h (m x m).  Solved in closed form (adjugate over the
    determinant, which is >= nu^m > 0), with both sides divided by kappa:

        u = ((T R + nu I) / kappa + M^T Q M)^(-1) (Q M)^T (Y_d - Y^) (v / kappa)^T,

    the same u in exact arithmetic, with m (m + 1) / 2 + m multiplications fewer
    (v_rho / kappa = 1, and no kappa in A)."""
    rho, T, Q, R, nu = spec.rho, spec.T, spec.Q, spec.R, spec.nu
    m = len(ref)
    v, kappa = law_weights(rho, T)
    Qd = sp.diag(*[num(q) for q in _per(Q, m)])
    Rd = sp.diag(*[num(r) for r in _per(R, m)])
    block = ir.Block("law", f"LNOC law (2.26), m = {m}, rho = {rho}, T = {T:g}, nu = {nu:g} (Remark 7)")
    Ms = sp.Matrix(m, m, lambda i, j: block.assign(real(f"M_{i}_{j}"), M[i, j]))
    e = [[block.assign(real(f"law_e{j}_{i}"), ref[i][j] - yhat[i][j]) for j in range(rho + 1)] for i in range(m)]
    n = sp.Matrix([block.assign(real(f"law_n_{i}"), sum(num(v[j] / kappa) * e[i][j] for j in range(rho + 1)))
                   for i in range(m)])
    A = (num(T) * Rd + num(nu) * sp.eye(m)) / num(kappa) + Ms.T * Qd * Ms
    upper = {(i, j): block.assign(real(f"law_A_{i}_{j}"), A[i, j]) for i in range(m) for j in range(i, m)}
    A = sp.Matrix(m, m, lambda i, j: upper[(min(i, j), max(i, j))])  # symmetric
    b = (Qd * Ms).T * n
    det = block.assign(real("law_det"), A.det(method="berkowitz") if m > 1 else A[0, 0])
    inv_det = block.assign(real("law_inv_det"), 1 / det)
    adj = A.adjugate() if m > 1 else sp.Matrix([[1]])
    u = adj * b
    return block, [block.assign(real(f"u_raw_{i}"), u[i] * inv_det) for i in range(m)]


def _per(value, m: int) -> list:
    return list(value) if isinstance(value, (list, tuple)) else [value] * m
