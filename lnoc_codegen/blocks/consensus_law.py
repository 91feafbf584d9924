"""The near-optimal consensus protocol of one agent, (5.5) and (5.13) of chapter 5:

    u_i = (-sum_{k in N(i)} a_ik sum_{j<sigma} c_j (x_i^(j) - x_k^(j)) - f_i - sum_{j>=1} beta_j x_i^(j)) / M_i

c_0 = T^2 / (sigma (sigma + 1)), c_j = alpha_j (j >= 1), alpha_j and beta_j as defined after
(5.4); f_i = omega^_i . phi_i, M_i = b^_i . varphi_i (the estimates for (5.13), the true
values for (5.5)).  Solving dJ^_e/du = 0 with L0 = zeta kappa_4 L (I - kappa_3 L)^-1
(Remark 2) gives exactly this (tests/test_consensus.py minimises J^ numerically).

In float the neighbour differences come first, the gains after: c_0 x_i - c_0 x_k would
cancel the digits that x_i - x_k keeps near consensus.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num, real


def gains(sigma: int, T: float) -> tuple[list[float], list[float]]:
    """(c_0 .. c_(sigma-1), beta_0 .. beta_(sigma-1)) with beta_0 = 0, as printed after (5.4)."""
    s, T = int(sigma), float(T)
    c = [T**2 / (s * (s + 1))]
    beta = [0.0]
    for j in range(1, s):
        a1 = T ** (j + 2) / ((s + j + 1) * s * math.factorial(j))
        a2 = T ** (j + 2) * (2 * s - 1) / (s**2 * (2 * s + 1) * (s + j - 1) * math.factorial(j - 1))
        c.append(a1 - a2)
        beta.append(T ** (j - s) * (2 * s - 1) * math.factorial(s - 1) / ((s + j - 1) * math.factorial(j - 1)))
    return c, beta


def kappas(sigma: int, T: float) -> tuple[float, float]:
    """kappa_3 = T^(sigma+2) / ((2 sigma + 1) sigma sigma!), kappa_4 = T^sigma / ((2 sigma - 1) (sigma - 1)!)."""
    s, T = int(sigma), float(T)
    return (T ** (s + 2) / ((2 * s + 1) * s * math.factorial(s)),
            T**s / ((2 * s - 1) * math.factorial(s - 1)))


@dataclass(frozen=True)
class ConsensusLawSpec:
    sigma: int
    T: float
    nu_reg: float = 0.0  # > 0: divide by M through M / (M^2 + nu_reg)


def build(spec: ConsensusLawSpec, *, xs, neighbours, W1, phi1, W2, phi2):
    """xs: the agent's own [x .. x^(sigma-1)]; neighbours: [(a_ik, [x_k .. x_k^(sigma-1)])];
    W1, phi1 / W2, phi2: the drift and input-gain terms (estimate symbols, or numbers for
    the nominal protocol).  Returns (block, u_raw, f1, M, phi1, phi2) like blocks/law.build."""
    c, beta = gains(spec.sigma, spec.T)
    block = ir.Block("law", f"near-optimal consensus protocol (5.13), sigma = {spec.sigma}, T = {spec.T:g}, "
                            f"{len(neighbours)} neighbours")
    phi1 = [e if e.is_Atom else block.assign(real(f"phi1_{i}"), e) for i, e in enumerate(map(sp.sympify, phi1))]
    phi2 = [e if e.is_Atom else block.assign(real(f"phi2_{i}"), e) for i, e in enumerate(map(sp.sympify, phi2))]
    f1 = block.assign(real("W1phi1"), sum(sp.sympify(w) * p for w, p in zip(W1, phi1)))
    M = block.assign(real("W2phi2"), sum(sp.sympify(w) * p for w, p in zip(W2, phi2)))
    coupling = 0
    for n, (a, xk) in enumerate(neighbours):
        d = [block.assign(real(f"law_d{n}_{j}"), xs[j] - xk[j]) for j in range(spec.sigma)]
        coupling += num(a) * sum(num(c[j]) * d[j] for j in range(spec.sigma))
    coupling = block.assign(real("law_coupling"), coupling)
    n_ = block.assign(real("law_n"), -coupling - f1 - sum(num(beta[j]) * xs[j] for j in range(1, spec.sigma)))
    if spec.nu_reg > 0:
        u_raw = M * n_ / (M * M + num(spec.nu_reg))
    else:
        u_raw = n_ / M
    return block, block.assign(real("u_raw"), u_raw), f1, M, phi1, phi2
