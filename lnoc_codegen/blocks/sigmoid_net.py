"""The sigmoid network of chapter 4, (4.4)/(4.5)/(4.16), as a loop over const tables.

    sigma_j = 1 / (1 + exp(-c_j (w_ij . z - b_j)))          j = 0 .. l-1
    F   = sum_j w_o,j sigma_j,   F' = sum_j w'_o,j sigma_j,   S = sum_j sigma_j^2

The input weights, biases and sharpness are fixed (Lemma 1: chosen at random) and
emitted as const tables (in flash on the AVR); the output weights w_o, w'_o are
learnt arrays in the state.  Their updates (4.13) use s and u of this step and are
applied when the state advances:

    w_o+  = w_o - h gamma s sigma
    w'_o+ = w'_o + pi sigma - h gamma s u sigma,   pi = (d0 - F') / S if F' < d0 else 0

pi is the thesis's projection P_Omega (proof of Theorem 1) applied at each sample:
it puts w'_o back on {w'_o . sigma(x_k) >= d0} before the gradient step, and the law
divides by max(F', d0) — so the input gain estimate is >= d0 at every step in
discrete time too, not just in the continuous-time argument.  (The printed (4.14)
reads p = w'_o inside Omega; Corollary 1 and the proof use p = 0 there.)

Robustness modifications (beyond the thesis; docs/robust-learning.md), element by
element in the same loop, with s_l the learning error (dead zone applied by the
auxiliary system) and w0 the centre (a number, or a const table of one per neuron):

    w+ = box(w_g - gamma t (w - w0)),   t = h (sigma + e_mod |s_l|) <= 1/gamma

where w_g is the update above: a leakage (two multiplications and a subtraction a
neuron) and a clamp (two comparisons a neuron).  No ball: its norm would need a
second pass over the neurons.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num, real
from lnoc_codegen.blocks.sliding_aux import NONE, Modifications, clamp_box, leak_rate


@dataclass(frozen=True)
class NetworkSpec:
    """The network (4.16): the fixed input weights w_in (neurons x inputs), biases
    and sharpness (one per neuron), and the initial output weights wo_0, wpo_0 of
    F_nn and F'_nn (one per neuron)."""

    w_in: tuple
    bias: tuple
    sharpness: tuple
    wo_0: tuple
    wpo_0: tuple

    def __post_init__(self):
        object.__setattr__(self, "w_in", tuple(tuple(row) for row in self.w_in))
        for name in ("bias", "sharpness", "wo_0", "wpo_0"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        l = len(self.bias)
        if any(len(getattr(self, name)) != l for name in ("w_in", "sharpness", "wo_0", "wpo_0")):
            raise ValueError(f"NetworkSpec: w_in, bias, sharpness, wo_0 and wpo_0 need one entry per neuron ({l})")

    @property
    def neurons(self) -> int:
        return len(self.bias)


SIGMOID_POLY_BELOW = sp.Rational(1, 32)
SIGMOID_LINEAR_BELOW = sp.Rational(1, 128)


def build(spec: NetworkSpec, *, z) -> ir.LayerBlock:
    """z: the network input (expressions in the controller's signals)."""
    w_in, bias, sharpness, wo_0, wpo_0 = spec.w_in, spec.bias, spec.sharpness, spec.wo_0, spec.wpo_0
    l, n = spec.neurons, len(z)
    block = ir.LayerBlock("network", f"sigmoid network (4.16), l = {l} neurons, {n} inputs, loop over const tables",
                          count=l)
    w = [real(f"net_w{i}") for i in range(n)]
    b = real("net_b")
    # the sharpness c_j folded into the tables at generation: c_j (w_j . z - b_j) = (c_j w_j) . z - c_j b_j,
    # one multiplication and one table read a neuron fewer (the folded products are rounded once, here)
    block.tables = {f"net_w{i}": (w[i], [float(cj) * float(row[i]) for row, cj in zip(w_in, sharpness)])
                    for i in range(n)}
    block.tables["net_b"] = (b, [float(cj) * float(v) for v, cj in zip(bias, sharpness)])
    block.sigma = real("net_sigma")
    # sigma(x) = 1/2 + x/4 - x^3/48 + x^5/480 - ..., alternating with falling terms for |x| < 1, so
    # each truncation errs by less than its first dropped term:
    #   |x| < SIGMOID_LINEAR_BELOW = 2^-7: 1/2 + x/4, error < (2^-7)^3 / 48 = 9.9e-9, a third of
    #       float's half-ulp at 1/2 (2^-25 = 3.0e-8): two operations;
    #   |x| < SIGMOID_POLY_BELOW = 2^-5: the cubic, error < (2^-5)^5 / 480 = 6.2e-11;
    #   beyond, expf.  Branches, not a design-time range: the cheapest exact-enough form per neuron.
    x = real("net_x")
    block.pre = [(x, sum(wi * zi for wi, zi in zip(w, z)) - b)]
    block.body = sp.Piecewise((sp.Rational(1, 2) + x / 4, sp.Abs(x) < SIGMOID_LINEAR_BELOW),
                              (sp.Rational(1, 2) + x * (sp.Rational(1, 4) - x * x / 48), sp.Abs(x) < SIGMOID_POLY_BELOW),
                              (1 / (1 + sp.exp(-x)), True))
    wo, wpo = real("net_wo"), real("net_wpo")
    block.arrays = [ir.LayerArray("net_wo", wo, [float(v) for v in wo_0], "output weights of F_nn (4.16)"),
                    ir.LayerArray("net_wpo", wpo, [float(v) for v in wpo_0], "output weights of F'_nn (4.16)")]
    F, Fp, S = real("F_nn"), real("Fp_nn"), real("net_sigma2")
    block.sums = [(F, wo * block.sigma), (Fp, wpo * block.sigma), (S, block.sigma**2)]
    return block


def learning(block: ir.LayerBlock, *, s, u, proj, h: float, gamma: float, robust: Modifications = NONE,
             box: dict | None = None, nominal: dict | None = None, signals: ir.Block | None = None) -> None:
    """The updates (4.13) of the output weights: s the sliding variable the
    learning uses, u the applied input, proj the projection pi; step h, gain gamma.

    robust: the leakage (sigma, e_mod; the dead zone is in s already, ball is not
    supported); box: array name ("net_wo", "net_wpo") -> (lo, hi) for every neuron;
    nominal: array name -> w0, a number or one per neuron (a const table; default
    the array's initial weights); signals: the block that computes the per-step
    factors once (the auxiliary system): D = -h gamma s for w_o, pi - h gamma s u for
    w'_o and the leak rate, so the loop does w + sigma_j D; else all in the loop."""
    if robust.ball is not None:
        raise ValueError("sigmoid_net.learning: no ball for the network's weights (use a box)")
    wo, wpo = (a.element for a in block.arrays)
    sig = block.sigma
    if signals is not None:  # the per-step factors once, outside the loop: w+ = w + sigma_j D
        d_wo = signals.assign(real("net_dwo"), -num(h * gamma) * s)
        d_wpo = signals.assign(real("net_dwpo"), proj - num(h * gamma) * s * u)
        updates = {"net_wo": wo + sig * d_wo, "net_wpo": wpo + sig * d_wpo}
    else:
        updates = {"net_wo": wo - num(h * gamma) * s * sig, "net_wpo": wpo + proj * sig - num(h * gamma) * s * u * sig}
    if robust.leaks:
        c = num(gamma) * leak_rate(robust, s, h, gamma, signals, "net_leak")
        for a in block.arrays:
            w0 = (nominal or {}).get(a.name, a.init)
            if isinstance(w0, (list, tuple)):
                sym = real(f"{a.name}_nom")
                block.tables[f"{a.name}_nom"] = (sym, [float(v) for v in w0])
                w0 = sym
            else:
                w0 = num(w0)
            updates[a.name] = updates[a.name] - c * (a.element - w0)
    block.array_updates = [(name, clamp_box(e, (box or {}).get(name))) for name, e in updates.items()]
