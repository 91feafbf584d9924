"""The state-feedback auxiliary system (2.23), row by row.

Row i (state x_i), psi = phi_g(x) u, e_i = x^_i - x_i:

    x^_i'   = Wf^_i phi_f + Wg^_i psi - kx_i e_i
    Wf^_ij' = -kf_i e_i phi_f,j         (learnt elements only)
    Wg^_ik' = -kg_i e_i psi_k

euler     explicit Euler (section 2.4.4 of the thesis).  The learning loop of a
          row is an oscillator of frequency sqrt(kf ||phi_f||^2 + kg ||psi||^2);
          explicit Euler amplifies it by |1 + h lambda| > 1 once that frequency
          times h outgrows the damping h kx / 2 — for the vessel's kf = kg = 5000
          at h = 1 ms (and at 0.1 ms) it diverges.
implicit  backward Euler in e_i and the row's estimates, with x, phi and u held
          at the sample.  The updates are rank one in e_i, so the row reduces to
              e_i+ (1 + h kx_i + h^2 G_i) = e_i + h (Wf^_i phi_f + Wg^_i psi),
              G_i = kf_i sum_j phi_f,j^2 + kg_i sum_k psi_k^2   (learnt j, k)
          one division per row; then x^_i+ = x_i + e_i+ and W+ = W - h k e_i+ phi.
          Unconditionally stable in the learning gains.

Robustness modifications (beyond the thesis; docs/robust-learning.md), per row
with learning error e_l and for every learnt element w of gain k (kf_i or kg_i)
and regressor p (phi_f,j or psi_k):

    w+ = box(ball(w - h k e_l p - k t (w - w0))),   t = h (sigma + e_mod |e_l|) <= 1/k_max

as in blocks/sliding_aux.py.  The dead zone (threshold delta_i) keeps the
implicit row exact: with r = e_i + h (Wf^_i phi_f + Wg^_i psi) and D = 1 + h kx_i
+ h^2 G_i, the solution of e+ (1 + h kx_i) + h^2 G_i dz(e+) = r is

    e_l = dz_{delta_i (1 + h kx_i)}(r) / D,   e_i+ = (r - h^2 G_i e_l) / (1 + h kx_i)

(the last a multiplication by a constant); under euler e_l = dz(e_i).

Float: the block does not store x^ itself but d = x^ - x_prev and x_prev (the
previous sample), so e = d + (x_prev - x): both terms are small or exact
(Sterbenz), where x^ - x would lose the learning signal h W~ phi (~1e-6 for
the vessel) in the rounding of x^ ~ 10.  Mathematically identical.
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.blocks.common import num, real
from lnoc_codegen.blocks.sliding_aux import NONE, Modifications, dead_zone, robust_updates
from lnoc_codegen.symbolic import product

SCHEMES = ("implicit", "euler")


@dataclass(frozen=True)
class StateAuxSpec:
    """The design of the auxiliary system (2.23): the gains Kx, Kf, Kg (one per
    state row), the sampling step h and the discretisation (one of SCHEMES).
    robust: the robustness modifications (dead_zone one number or one per row);
    box: estimate symbol -> (lo, hi); nominal: estimate symbol -> w0 (needed for
    every learnt element when robust leaks or has a ball)."""

    Kx: tuple
    Kf: tuple
    Kg: tuple
    h: float
    scheme: str
    robust: Modifications = NONE
    box: dict = None
    nominal: dict = None

    def __post_init__(self):
        for name in ("Kx", "Kf", "Kg"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if not len(self.Kx) == len(self.Kf) == len(self.Kg):
            raise ValueError(f"StateAuxSpec: Kx, Kf, Kg differ in length ({self})")
        if self.scheme not in SCHEMES:
            raise ValueError(f"StateAuxSpec: unknown scheme {self.scheme!r}, use one of {SCHEMES}")
        if not isinstance(self.robust, Modifications):
            raise ValueError(f"StateAuxSpec: robust must be a Modifications, got {self.robust!r}")
        dz = self.robust.dead_zone
        if isinstance(dz, (list, tuple)) and len(dz) != len(self.Kx):
            raise ValueError(f"StateAuxSpec: dead_zone needs one threshold per row ({len(self.Kx)})")
        object.__setattr__(self, "box", dict(self.box or {}))
        object.__setattr__(self, "nominal", dict(self.nominal or {}))

    def delta(self, i: int) -> float:
        dz = self.robust.dead_zone
        return float(dz[i] if isinstance(dz, (list, tuple)) else dz)

    @property
    def modified(self) -> bool:
        m = self.robust
        return (m.leaks or m.ball is not None or bool(self.box)
                or any(self.delta(i) > 0 for i in range(len(self.Kx))))


def build(spec: StateAuxSpec, *, x, dx, xprev, phi_f, psi, Wf, Wg, learnt: set) -> ir.Block:
    """x: the measured state; dx, xprev: the state symbols d = x^ - x_prev and
    x_prev per row.  phi_f: the drift's basis (N_f entries); psi = phi_g(x) u
    (N_g entries).  Wf, Wg: rows of estimate symbols or numbers (0 =
    structurally absent); learnt: the symbols that adapt."""
    Kx, Kf, Kg, h, scheme = spec.Kx, spec.Kf, spec.Kg, spec.h, spec.scheme
    block = ir.Block("aux", f"state-feedback auxiliary system (2.23), {scheme}")
    if spec.modified:
        return _build_modified(spec, block, x=x, dx=dx, xprev=xprev, phi_f=phi_f, psi=psi, Wf=Wf, Wg=Wg,
                               learnt=learnt)
    hh, squares = num(h), {}
    for i in range(len(x)):
        e, drift, learnt_f, learnt_g = _row(block, i, x, dx, xprev, phi_f, psi, Wf, Wg, learnt)
        if scheme == "euler":
            block.updates.append((dx[i], e + hh * (drift - num(Kx[i]) * e)))
            kf_e, kg_e = -num(Kf[i]) * e, -num(Kg[i]) * e   # once a row, not once an element
            block.rates += [(w, kf_e * p) for w, p in learnt_f]
            block.rates += [(w, kg_e * p) for w, p in learnt_g]
        else:
            G = num(Kf[i]) * _squares(learnt_f, squares) + num(Kg[i]) * _squares(learnt_g, squares)
            # h drift as sympy distributes it (h W_ij p_j for every term), each product built by
            # symbolic.product: the same sum, without a new float coefficient a term
            h_drift = sp.Add(*[product((hh,) + sp.Mul.make_args(t)) for t in sp.Add.make_args(drift)])
            en = block.assign(real(f"aux_en{i}"), (e + h_drift) / (1 + num(h * Kx[i]) + num(h * h) * G))
            block.updates.append((dx[i], en))
            # -h k e+ once a row, and each W + (-h k e+) p as one Add of one product (the same
            # expression as W - h k e+ p, which builds and negates a product more an element)
            kf_en, kg_en = -(num(h * Kf[i]) * en), -(num(h * Kg[i]) * en)
            block.updates += [(w, sp.Add(w, product(sp.Mul.make_args(kf_en) + (p,)))) for w, p in learnt_f]
            block.updates += [(w, sp.Add(w, product(sp.Mul.make_args(kg_en) + (p,)))) for w, p in learnt_g]
    return block


def _squares(pairs, memo: dict):
    """sum_j p_j^2 over the (estimate, regressor) pairs, as one Add, built once (`memo`) for
    the rows that learn from the same regressors."""
    key = tuple(p for _, p in pairs)
    if key not in memo:
        memo[key] = sp.Add(*[p * p for p in key])
    return memo[key]


def _row(block: ir.Block, i: int, x, dx, xprev, phi_f, psi, Wf, Wg, learnt: set):
    """Row i of (2.23): the estimate error e = x^ - x, the estimated drift, the learnt
    (estimate, regressor) pairs; x_prev takes the new sample."""
    step = block.assign(real(f"aux_dxm{i}"), xprev[i] - x[i])
    e = block.assign(real(f"aux_e{i}"), dx[i] + step)
    # one Add of all terms (a Python sum re-sorts the growing Add at every term: n^2 a row)
    drift = sp.Add(*[product((w,) + sp.Mul.make_args(p)) for w, p in zip(Wf[i], phi_f)],
                   *[product((w,) + sp.Mul.make_args(p)) for w, p in zip(Wg[i], psi)])
    learnt_f = [(w, p) for w, p in zip(Wf[i], phi_f) if w in learnt]
    learnt_g = [(w, p) for w, p in zip(Wg[i], psi) if w in learnt]
    block.updates.append((xprev[i], x[i]))
    return e, drift, learnt_f, learnt_g


def _build_modified(spec: StateAuxSpec, block: ir.Block, *, x, dx, xprev, phi_f, psi, Wf, Wg, learnt: set) -> ir.Block:
    """(2.23) with the robustness modifications: the rows as in build, the learnt
    elements' next values through sliding_aux.robust_updates (the ball over all
    rows' learnt elements together)."""
    Kx, Kf, Kg, h, scheme = spec.Kx, spec.Kf, spec.Kg, spec.h, spec.scheme
    hh, squares = num(h), {}
    items = []
    for i in range(len(x)):
        e, drift, learnt_f, learnt_g = _row(block, i, x, dx, xprev, phi_f, psi, Wf, Wg, learnt)
        delta = spec.delta(i)
        if scheme == "euler":
            block.updates.append((dx[i], e + hh * (drift - num(Kx[i]) * e)))
            e_l = block.assign(real(f"aux_el{i}"), dead_zone(e, delta)) if delta > 0 else e
        else:
            G = num(Kf[i]) * _squares(learnt_f, squares) + num(Kg[i]) * _squares(learnt_g, squares)
            D = 1 + num(h * Kx[i]) + num(h * h) * G
            if delta > 0:
                r = block.assign(real(f"aux_r{i}"), e + hh * drift)
                e_l = block.assign(real(f"aux_el{i}"), dead_zone(r, delta * (1 + h * Kx[i])) / D)
                block.updates.append((dx[i], (r - num(h * h) * G * e_l) * num(1.0 / (1.0 + h * Kx[i]))))
            else:
                e_l = block.assign(real(f"aux_en{i}"), (e + hh * drift) / D)
                block.updates.append((dx[i], e_l))
        items += [(w, float(Kf[i]), p, spec.box.get(w), spec.nominal.get(w), e_l) for w, p in learnt_f]
        items += [(w, float(Kg[i]), p, spec.box.get(w), spec.nominal.get(w), e_l) for w, p in learnt_g]
    block.updates += robust_updates(block, items, h, spec.robust, "aux")
    return block
