import math
import subprocess
import sys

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


# -- the generator's fast symbolic paths (issue 23 item 6): the same expressions as sympy's ----

def _random_polynomial(rng, syms):
    coeffs = [1, -1, 2, sp.Rational(1, 3), -3, sp.Rational(-5, 7)]
    terms = []
    for _ in range(rng.randint(1, 5)):
        term = sp.sympify(rng.choice(coeffs))
        for _ in range(rng.randint(0, 3)):
            term *= rng.choice(syms) ** rng.choice([1, 1, 2, 3])
        terms.append(term)
    return sp.Add(*terms)


def test_lie_derivatives_multiplied_out_equal_sympys_expand():
    """symbolic.lie multiplies exact polynomials out itself: 100 seeded random polynomials give
    sp.expand's expression (srepr equal); a derivative with sin or a float coefficient goes through
    sp.expand (mutation caught: a product term left out)."""
    import random

    from lnoc_codegen.symbolic import lie

    rng = random.Random(3)
    xs, ws = list(sp.symbols("x1:6", real=True)), list(sp.symbols("w1:8", real=True))

    def expanded(expr, vector):
        return sp.expand(sp.Add(*[sp.diff(expr, x) * v for x, v in zip(xs, vector) if x in expr.free_symbols]))

    for _ in range(100):
        expr, vector = _random_polynomial(rng, xs + ws), [_random_polynomial(rng, xs + ws) for _ in xs]
        assert sp.srepr(lie(expr, vector, xs)) == sp.srepr(expanded(expr, vector))
    x1, x2 = xs[:2]
    for expr, vector in ((sp.sin(x1) * x2, [x2, 0.5 * x1 + 1]), (0.25 * x1 ** 2, [x2 * (x1 + 1), 0])):
        assert sp.srepr(lie(expr, vector, xs[:2])) == sp.srepr(expanded(expr, vector + [0, 0, 0]))


def test_product_is_sympys_mul():
    """symbolic.product builds sp.Mul(*args) (3,000 seeded cases: numbers, zero, floats, symbols
    of any name order, repeated symbols and powers fall back to sp.Mul; mutation caught: the
    factors left unsorted)."""
    import random

    from lnoc_codegen.symbolic import product

    rng = random.Random(5)
    syms = list(sp.symbols("a b c x1 x2 x10 W_0_1 W_0_10 aux_t3 aux_t10", real=True)) + [sp.Symbol("z")]
    others = [sp.S.One, sp.S.NegativeOne, sp.Integer(2), sp.Float(0.03), sp.Float(-0.5), sp.Rational(1, 3),
              sp.Float(1.0), sp.S.Zero, syms[0] ** 2, syms[1] + syms[2]]
    for _ in range(3000):
        args = rng.sample(syms, rng.randint(0, 4)) + rng.sample(others, rng.randint(0, 2))
        rng.shuffle(args)
        got, want = product(args), sp.Mul(*args)
        assert got == want and sp.srepr(got) == sp.srepr(want), args


def test_generating_a_model_imports_no_numpy_module_it_does_not_use(tmp_path):
    """`lnoc_codegen.generate` in a fresh process imports neither numpy.testing nor numpy.f2py
    nor numpy.ma (lambdify's `from numpy import *` for the name "numpy" imported them, and
    np.unique numpy.ma: 0.2 s of every generation; mutations caught: either put back)."""
    code = ("import sys; from lnoc_codegen import api; from lnoc_codegen.scaling import chain; "
            f"api.generate(chain(n=5), {str(tmp_path)!r}); "
            "print(sorted(m for m in ('numpy.testing', 'numpy.f2py', 'numpy.ma') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
