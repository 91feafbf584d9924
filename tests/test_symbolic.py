import math

import sympy as sp

from lnoc_codegen import ir
from lnoc_codegen.examples import example1
from lnoc_codegen.symbolic import error_polynomial, law_weights, reference_derivatives, relative_degree
from lnoc_codegen.model import t


def test_relative_degree_by_lie_derivatives():
    p = example1.plant()
    r, lf, lg = relative_degree(p.f, p.g, p.output, p.states)
    x1, x2 = p.states
    assert r == 2
    assert sp.simplify(lf - 8 * x1 * x2) == 0
    assert sp.simplify(lg - 14 * (sp.sin(x2) + sp.Rational(11, 10))) == 0


def test_law_weights_rho2_match_the_thesis():
    # for rho = 2: u = (10/(3T^2) e + 5/(2T) e' + e'') / W2phi2 (3.13)
    T = sp.Rational(3, 5)
    v, kappa = law_weights(2, T)
    assert sp.simplify(v[0] / kappa - sp.Rational(10, 3) / T**2) == 0
    assert sp.simplify(v[1] / kappa - sp.Rational(5, 2) / T) == 0
    assert v[2] == kappa == T**5 / 20


def test_error_polynomial_hurwitz_for_rho_1_to_4():
    import numpy as np

    for rho in (1, 2, 3, 4):
        assert np.all(np.roots(error_polynomial(rho, 0.5)).real < 0)


def test_reference_on_wrapped_phase_matches_the_expression():
    ref = reference_derivatives(2 * sp.sin(4 * sp.pi * t) + 1, 2, 1e-3, sp.Symbol("k"))
    (theta, w), = ref.phases
    assert math.isclose(float(w), 4 * math.pi)
    ph = ir.make_phase("phase0", theta, w, 1e-3)
    assert (ph.increment, ph.modulus) == (1, 500)
    w = float(w)
    for k in (0, 137, 10**6, 3_600_000):
        angle = ph.angle((k * ph.increment) % ph.modulus)
        vals = [float(d.subs(theta, angle)) for d in ref.derivatives]
        tk = k * 1e-3
        exact = [2 * math.sin(w * tk) + 1, 2 * w * math.cos(w * tk), -2 * w * w * math.sin(w * tk)]
        # exact for 4 pi at 1 kHz (500 steps a turn): no drift at all
        assert all(abs(a - b) <= 1e-9 * max(1, abs(b)) for a, b in zip(vals, exact))


def test_phase_quantisation_drift_is_bounded():
    # omega = 0.5 rad/s is not a whole number of steps a turn: the frequency is
    # quantised to 2^-32 turn per step; the drift after one hour stays below 3e-3 rad
    inc = ir.phase_increment(0.5, 1e-3)
    k = 3_600_000
    drift = abs(inc * k * 2 * math.pi / ir.TURN - 0.5 * k * 1e-3)
    assert drift < 3e-3
