"""The sliding-mode auxiliary system (3.6)/(3.8), m = 1.

It reconstructs the top r output derivatives y^(rho-r), ..., y^(rho-1)
(r = rho is (3.8); r = 1 is the DC-motor experiment of section 3.6, built on
the differentiator's omega_e with alpha = [1]):

    y~_j  = y^_j - y_j
    s     = sum_{i<r} alpha_i y~_(rho-r+i),               alpha_(r-1) = 1   (3.7)
    y^_(rho)' = W1^ phi1 + W2^ phi2 u - sum_{i<r-1} alpha_i y~_(rho-r+i+1) - lambda s
    W1^'  = -K1 s phi1^T,   W2^' = -K2 s u phi2^T                            (3.8)

K1, K2 are per element of W1^, W2^.  Elements marked known are not adapted.

Discretisation at step h:
euler     explicit Euler of every state (the thesis).  The learning laws are
          stable only while h K ||phi||^2 stays well below 2 (see design.py).
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num, real

SCHEMES = ("euler",)


def build(ys_all, rho: int, order: int, alpha, lam, phi1, phi2, W1, W2, K1, K2, adapt1, adapt2, u, h, yhat, scheme, f1=None, M=None):
    """ys_all: [y .. y^(rho-1)]; W1, W2: estimate symbols; yhat: [y^_(rho-r) .. y^_(rho-1)] symbols."""
    block = ir.Block("aux", f"sliding-mode auxiliary system (3.8), order {order}, lambda = {lam:g}, {scheme}")
    lo = rho - order
    yt = [yhat[i] - ys_all[lo + i] for i in range(order)]
    s = block.assign(real("s"), sum(num(alpha[i]) * yt[i] for i in range(order)))
    f1 = f1 if f1 is not None else sum(w * p for w, p in zip(W1, phi1))
    M = M if M is not None else sum(w * p for w, p in zip(W2, phi2))
    top = f1 + M * u - sum(num(alpha[i]) * yt[i + 1] for i in range(order - 1)) - num(lam) * s
    top = block.assign(real("aux_rate"), top)
    for i in range(order - 1):
        block.rates.append((yhat[i], yhat[i + 1]))
    block.rates.append((yhat[order - 1], top))
    for w, k, p, a in zip(W1, K1, phi1, adapt1):
        if a:
            block.rates.append((w, -num(k) * s * p))
    for w, k, p, a in zip(W2, K2, phi2, adapt2):
        if a:
            block.rates.append((w, -num(k) * s * u * p))
    block.scheme = scheme
    return block, s
