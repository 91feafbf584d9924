"""The setpoint prefilter (model.Setpoint): y_d from a setpoint r written at run time.

rho first-order lags in cascade, (omega / (s + omega))^rho:

    x_1' = omega (r - x_1),   x_i' = omega (x_(i-1) - x_i),   y_d = x_rho

so that y_d^(j) = e A^j x for j < rho and y_d^(rho) = e A^rho x + omega^rho r (e picks x_rho):
bounded, and continuous up to y_d^(rho-1) when r steps.  Discretised exactly with r held over
a sample (x <- Ad x + Bd r, Ad = exp(A h), Bd = A^-1 (Ad - I) B, computed here once in exact
arithmetic), so the samples are those of the continuous step response whatever omega h is.
"""
from __future__ import annotations

import math

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import fmt, num, real


def matrices(rho: int, omega: float):
    w = sp.nsimplify(omega)
    A = sp.zeros(rho, rho)
    for i in range(rho):
        A[i, i] = -w
        if i:
            A[i, i - 1] = w
    B = sp.zeros(rho, 1)
    B[0] = w
    return A, B


def discrete(rho: int, omega: float, h: float):
    """(Ad, Bd) as float matrices: exp(A h) and A^-1 (exp(A h) - I) B."""
    A, B = matrices(rho, omega)
    Ad = (A * sp.nsimplify(h)).exp()
    Bd = A.inv() * (Ad - sp.eye(rho)) * B
    return Ad.evalf(17), Bd.evalf(17)


def rise_time(rho: int, omega: float) -> float:
    """10-90 % rise time of (omega / (s + omega))^rho: the step response is 1 - e^-wt sum_k (wt)^k / k!."""
    def resp(x):
        return 1.0 - math.exp(-x) * sum(x ** k / math.factorial(k) for k in range(rho))

    def cross(level):
        lo, hi = 0.0, 50.0 + 10.0 * rho
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if resp(mid) < level else (lo, mid)
        return 0.5 * (lo + hi)
    return (cross(0.9) - cross(0.1)) / omega


def peak_derivative(rho: int, omega: float, step: float, order: int) -> float:
    """max over t of |y_d^(order)| after a step of r by `step` (order <= rho), by sampling the exact
    response: the design check compares it with what the differentiator can follow."""
    A, B = matrices(rho, omega)
    An = [[float(v) for v in row] for row in A.tolist()]
    import numpy as np

    An = np.array(An)
    Bn = np.array([float(v) for v in B]).reshape(rho, 1)
    e = np.zeros((1, rho))
    e[0, -1] = 1.0
    row = e @ np.linalg.matrix_power(An, order)
    feed = (e @ np.linalg.matrix_power(An, order - 1) @ Bn)[0, 0] if order >= 1 else 0.0
    ts = np.linspace(0.0, 12.0 * rho / omega, 4000)
    x = np.zeros((rho, 1))
    dt = ts[1] - ts[0]
    Ad_s, Bd_s = discrete(rho, omega, float(dt))
    Ad = np.array(Ad_s.tolist(), dtype=float)
    Bd = np.array(Bd_s.tolist(), dtype=float)
    peak = 0.0
    for _ in ts:
        peak = max(peak, abs(float((row @ x)[0, 0] + feed * step)))
        x = Ad @ x + Bd * step
    return peak


def build(setpoint, rho: int, h: float, r) -> tuple[ir.Block, list, list]:
    """r: the setpoint (the tunable's symbol, or a number).  Returns (block, [y_d .. y_d^(rho)],
    the prefilter's states)."""
    w = float(setpoint.bandwidth)
    block = ir.Block("reference", f"setpoint {fmt(r) if not isinstance(r, (int, float)) else r} through the "
                                  f"prefilter (omega / (s + omega))^{rho}, omega = {w:g} rad/s, exact ZOH")
    xs = [real(f"pre_x{i}") for i in range(rho)]
    A, B = matrices(rho, w)
    X = sp.Matrix(xs)
    refs = []
    for j in range(rho + 1):
        e = (A ** j * X)[rho - 1]
        if j == rho:
            e = e + sp.nsimplify(w) ** rho * r
        refs.append(block.assign(real(f"ref{j}"), sp.expand(e)))
    Ad, Bd = discrete(rho, w, h)
    for i in range(rho):
        nxt = sum(num(Ad[i, k]) * xs[k] for k in range(rho)) + num(Bd[i]) * r
        block.updates.append((xs[i], nxt))
    states = [ir.State(str(x), x, float(setpoint.value), f"setpoint prefilter stage {i + 1} (exact ZOH)")
              for i, x in enumerate(xs)]
    return block, refs, states
