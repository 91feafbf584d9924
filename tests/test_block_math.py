"""The blocks' mathematics pinned against the thesis's equations written out by hand here, not
re-derived from the generator, in the Python reference (pyref) and in the generated C (double and
float): a wrong gain in a block fails these even where the C-vs-Python equivalence cannot see it
(both sides come from the same model).

Mutations each test was run against (and failed on), in lnoc_codegen/blocks:
- differentiator.py, euler: `num(1.1 * C)` -> `num(1.0 * C)`, and `num(C**0.5)` -> `num(C)`:
  test_differentiator_one_step_is_3_16;
- differentiator.py, implicit: `copysign(num(h * 1.1 * C), a)` -> `copysign(num(h * 1.0 * C), a)`:
  test_implicit_differentiator_one_step (the ramp and the sine run in the sliding mode, where
  that gain does not act: they pin exactness and the error bound instead);
- symbolic.law_weights: `(rho + 1 + j)` -> `(rho + j)`: test_law_gains_for_rho_1_to_4 and
  test_law_output_is_3_13;
- saturation.py: `clamp(u_raw, float(u_max))` -> `clamp(u_raw, 0.9 * float(u_max))`: test_saturation_table.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

from host_tools.sil.build import CController, generate
from lnoc_codegen.loader import load
from lnoc_codegen.model import Differentiator
from lnoc_codegen.pyref import ReferenceStep
from lnoc_codegen.symbolic import law_weights

H = 1e-3


@pytest.fixture(scope="module")
def motor(tmp_path_factory):
    """dc_motor_thesis: explicit differentiator C = 100, the law (3.13) for rho = 2, floor regularisation."""
    return generate(load("dc_motor_thesis"), tmp_path_factory.mktemp("bm"))


def controllers(gen):
    return {"py": ReferenceStep(gen.program), "double": CController(gen, "double"),
            "float": CController(gen, "float")}


TOL = {"py": 1e-12, "double": 1e-12, "float": 2e-6}


@pytest.mark.parametrize("z1,z2,w", [(0.3, -1.2, 0.1), (0.1, 2.0, 0.4), (0.25, 0.0, 0.25)])
def test_differentiator_one_step_is_3_16(motor, z1, z2, w):
    """(3.16) by explicit Euler, by hand: e = z1 - w, z3 = z2 - sqrt(C) |e|^(1/2) sgn(e),
    z1+ = z1 + h z3, z2+ = z2 - h 1.1 C sgn(e) (sgn(0) = 0)."""
    C = 100.0
    e = z1 - w
    sgn = (e > 0) - (e < 0)
    z3 = z2 - math.sqrt(C) * math.sqrt(abs(e)) * sgn
    want = {"dy1": z3, "diff_z1": z1 + H * z3, "diff_z2": z2 - H * 1.1 * C * sgn}
    for kind, c in controllers(motor).items():
        c.reset({"diff_z1": z1, "diff_z2": z2})
        out = c.step({"theta": w})
        st = c.state_by_name()
        got = {"dy1": out["dy1"], "diff_z1": st["diff_z1"], "diff_z2": st["diff_z2"]}
        for k, v in want.items():
            assert abs(got[k] - v) <= TOL[kind] * max(1.0, abs(v)), (kind, k, got[k], v)


@pytest.mark.parametrize("z1,z2,w", [(1.0, 0.5, 0.0), (-0.4, 3.0, 0.2), (0.2, 0.0, 0.2000001)])
def test_implicit_differentiator_one_step(tmp_path_factory, z1, z2, w):
    """Backward Euler of (3.16), by hand: a = (z1 - w) + h z2, l0 = 1.1 C, l1 = sqrt(C).  Outside
    the sliding mode (|a| > h^2 l0): z2+ = z2 - h l0 sgn(a) and sigma = sgn(a) r^2 with
    r^2 + h l1 r - (|a| - h^2 l0) = 0; inside: sigma = 0, z2+ = z2 - a / h.  z1+ = w + sigma."""
    C = 100.0
    if "imp" not in _PID:
        _PID["imp"] = generate(load("dc_motor_thesis", derivatives={1: Differentiator(C=C, scheme="implicit")},
                                    name="imp"), tmp_path_factory.mktemp("imp"))
    l0, l1 = 1.1 * C, math.sqrt(C)
    a = (z1 - w) + H * z2
    b = abs(a) - H * H * l0
    if b > 0:
        r = (-H * l1 + math.sqrt(H * H * l1 * l1 + 4 * b)) / 2
        want_z2, want_z1 = z2 - H * l0 * math.copysign(1.0, a), w + math.copysign(r * r, a)
    else:
        want_z2, want_z1 = z2 - a / H, w
    for kind, c in controllers(_PID["imp"]).items():
        c.reset({"diff_z1": z1, "diff_z2": z2})
        out = c.step({"theta": w})
        st = c.state_by_name()
        tol = 5e-6 if kind == "float" else 1e-9
        assert abs(st["diff_z2"] - want_z2) <= tol * max(1.0, abs(want_z2)), (kind, st["diff_z2"], want_z2)
        assert abs(st["diff_z1"] - want_z1) <= tol * max(1.0, abs(want_z1)), (kind, st["diff_z1"], want_z1)
        assert out["dy1"] == pytest.approx(st["diff_z2"], rel=1e-12, abs=1e-12)


def test_implicit_differentiator_on_a_ramp_and_a_sine(tmp_path):
    """Backward Euler of (3.16): in its sliding mode z2 is exact for a ramp; on a sine its error
    is bounded by the discretisation (|z2 - w'| <= 1.1 C h here, once converged)."""
    C = 100.0
    gen = generate(load("dc_motor_thesis", derivatives={1: Differentiator(C=C, scheme="implicit")}), tmp_path)
    for kind in ("py", "double"):
        c = controllers(gen)[kind]
        c.reset()
        outs = [c.step({"theta": 0.7 * k * H})["dy1"] for k in range(3000)]
        assert abs(outs[-1] - 0.7) <= 1e-9 and max(abs(v - 0.7) for v in outs[-500:]) <= 1e-9, kind
        c.reset()
        w = [math.sin(2 * math.pi * k * H) for k in range(4000)]
        d = [c.step({"theta": x})["dy1"] for x in w]
        err = [abs(d[k] - 2 * math.pi * math.cos(2 * math.pi * k * H)) for k in range(2000, 4000)]
        assert max(err) <= 1.1 * C * H + 0.02, (kind, max(err))
        assert max(err) > 1e-4          # not trivially exact: the bound is what it is tested against


# v_j / kappa of (3.13) for rho = 1..4, computed by hand from v_j = T^(rho+1+j) / ((rho+1+j) rho! j!)
GAINS = {
    1: [sp.Rational(3, 2), 1],
    2: [sp.Rational(10, 3), sp.Rational(5, 2), 1],
    3: [sp.Rational(21, 2), sp.Rational(42, 5), sp.Rational(7, 2), 1],
    4: [sp.Rational(216, 5), 36, sp.Rational(108, 7), sp.Rational(9, 2), 1],
}


@pytest.mark.parametrize("rho", [1, 2, 3, 4])
def test_law_gains_for_rho_1_to_4(rho):
    T = sp.Symbol("T", positive=True)
    v, kappa = law_weights(rho, T)
    for j, g in enumerate(GAINS[rho]):
        assert sp.simplify(v[j] / kappa - g / T ** (rho - j)) == 0, (rho, j)


def test_law_output_is_3_13(motor):
    """u_raw = (sum_j g_j (y_d^(j) - y^^(j))) / M~, y^ = [y, omega_e, W1 phi1], M = W2 phi2 with
    |M| floored at nu (Remark 1, 'floor'); phi1 = [omega_e, 1], phi2 = [1]; T = 1 ms, nu = 1e-6."""
    T, nu = 1e-3, 1e-6
    g = [float(x) / T ** (2 - j) for j, x in enumerate(GAINS[2])]
    for kind, c in controllers(motor).items():
        state = {"diff_z1": 0.2, "diff_z2": 1.5, "W1_0_0": -3.0, "W1_0_1": 0.5, "W2_0_0": 80.0, "aux_yhat1": 1.0}
        c.reset(state)
        out = c.step({"theta": 0.21})
        y, dy = 0.21, out["dy1"]
        f1 = state["W1_0_0"] * dy + state["W1_0_1"] * 1.0
        M = state["W2_0_0"]
        M = M if abs(M) >= nu else math.copysign(nu, M)
        n = g[0] * (out["ref0"] - y) + g[1] * (out["ref1"] - dy) + g[2] * (out["ref2"] - f1)
        want = n / M
        assert abs(out["u_raw"] - want) <= TOL[kind] * 50 * max(1.0, abs(want)), (kind, out["u_raw"], want)
        assert out["ref0"] == pytest.approx(1.0, abs=1e-6)        # y_d(0) = 2 sin 0 + 1


@pytest.mark.parametrize("u_raw,u", [(-10.0, -7.0), (-7.0, -7.0), (-6.999, -6.999), (0.0, 0.0), (3.5, 3.5),
                                     (7.0, 7.0), (7.001, 7.0), (1e30, 7.0)])
def test_saturation_table(u_raw, u, tmp_path_factory):
    """(3.19) with u_max = 7 V on a fixed table: the law's output forced through a PID with Kp = 1,
    y_d - y = u_raw (Ki = Kd = 0)."""
    from lnoc_codegen.model import Pid

    gen = _pid_gen(tmp_path_factory)
    for kind, c in controllers(gen).items():
        c.reset()
        ref0 = 1.0                                   # y_d(0) of dc_motor
        out = c.step({"theta": ref0 - u_raw})
        tol = 1e-6 * max(1.0, abs(u)) if kind == "float" else 1e-12
        assert abs(out["u"] - u) <= tol, (kind, u_raw, out["u"])
    assert Pid  # the family the table runs through


_PID = {}


def _pid_gen(tmp_path_factory):
    if "gen" not in _PID:
        from lnoc_codegen.model import Pid

        _PID["gen"] = generate(load("dc_motor_thesis", law=Pid(Kp=1.0, Ki=0.0, Kd=0.0), aux=None, name="sat_table"),
                               tmp_path_factory.mktemp("sat"))
    return _PID["gen"]


def test_mimo_law_solves_2_26_with_a_non_symmetric_M():
    """(2.26): u = (T R + nu I + kappa M^T Q M)^(-1) (Q M)^T n, by numpy.linalg.solve, against the
    generated closed form (adjugate over the determinant) evaluated by the reference on the same M."""
    from lnoc_codegen.blocks import law

    spec = law.MimoLawSpec(rho=2, T=0.2, Q=[1.0, 2.0], R=[0.1, 0.3], nu=1e-3)
    M = sp.Matrix([[2.0, 0.7], [-1.3, 0.4]])                  # not symmetric
    ref = [[sp.Float(0.5), sp.Float(0.1), sp.Float(-0.2)], [sp.Float(-0.3), sp.Float(0.4), sp.Float(0.05)]]
    yhat = [[sp.Float(0.45), sp.Float(0.2), sp.Float(0.1)], [sp.Float(-0.1), sp.Float(0.3), sp.Float(-0.4)]]
    block, u = law.build_mimo(spec, ref=ref, yhat=yhat, M=M)[:2]
    env = {}
    for sym, expr in block.assigns:
        env[sym] = float(sp.sympify(expr).xreplace(env))
    got = np.array([env[s] if s in env else float(sp.sympify(s).xreplace(env)) for s in u])
    T, Q, R, nu = 0.2, np.diag([1.0, 2.0]), np.diag([0.1, 0.3]), 1e-3
    v = [T ** (3 + j) / ((3 + j) * 2 * math.factorial(j)) for j in range(3)]
    kappa = v[2]
    Mn = np.array([[2.0, 0.7], [-1.3, 0.4]])
    n = np.array([sum(v[j] * (float(ref[i][j]) - float(yhat[i][j])) for j in range(3)) for i in range(2)])
    want = np.linalg.solve(T * R + nu * np.eye(2) + kappa * Mn.T @ Q @ Mn, (Q @ Mn).T @ n)
    assert np.allclose(got, want, rtol=1e-9, atol=1e-12), (got, want)


def test_the_networks_sigmoid_is_the_logistic_function():
    """The generated sigma: 1/2 + x/4 below |x| = 2^-7, a cubic below |x| = 1/32 and
    1 / (1 + e^-x) beyond; within the alternating series' first dropped term of the logistic
    function on each piece ((2^-7)^3 / 48 = 9.9e-9, a third of float's half-ulp at 1/2, then
    (1/32)^5 / 480 = 6.2e-11), continuous at the switches to those bounds (mutations: the
    cubic's 1/48 -> 1/24, or the linear piece's bound 2^-7 -> 2^-5, fail it)."""
    from lnoc_codegen.blocks import sigmoid_net

    x = sp.Symbol("net_x", real=True)
    body = sigmoid_net.build(sigmoid_net.NetworkSpec(w_in=[[1.0]], bias=[0.0], sharpness=[1.0], wo_0=[0.0],
                                                     wpo_0=[0.0]), z=[sp.Symbol("z")]).body
    f = sp.lambdify([x], body, "math")
    lin, cub = (2.0 ** -7) ** 3 / 48, (1 / 32) ** 5 / 480
    assert lin < 2.0 ** -25 / 2
    edges = [1 / 128 - 1e-12, -1 / 128 + 1e-12, 1 / 128, 1 / 32 - 1e-12, -1 / 32 + 1e-12, 1 / 32, 5.0, -30.0]
    for v in np.concatenate([np.linspace(-0.2, 0.2, 4001), edges]):
        exact = 1.0 / (1.0 + math.exp(-v))
        bound = lin if abs(v) < 1 / 128 else cub
        assert abs(f(float(v)) - exact) <= bound + 1e-16, v
    # the linear piece is taken where it is meant to be: exactly 1/2 + x/4 there
    assert f(0.005) == 0.5 + 0.005 / 4


def test_lowering_factors_sums_without_changing_their_value():
    """share_coefficients and factor_common (lnoc_codegen/lower.py): the lowered form of a sum
    equals it for random values (relative 1e-14) and never costs more multiplications; on
    a*b*x*y - a*c*y - b*d + 2*x*y the greedy factoring needs 5 multiplications of 8 (mutation caught: taking
    the factor out of every term, also of those that lack it)."""
    from lnoc_codegen.flops import count
    from lnoc_codegen.lower import factor_common, share_coefficients

    a, b, c, d, x, y = sp.symbols("a b c d x y", real=True)
    exprs = [a * b * x * y - a * c * y - b * d + 2 * x * y, 2 * a + 2 * b - 3 * c + 3 * d + x,
             sp.Float(1.6e-5) * a ** 2 + sp.Float(1.6e-5) * b ** 2 + sp.Float(1e-6), a * x ** 2 + b * x + 1,
             sp.sin(a * x + a * y) + x * y * sp.cos(a * x + a * y)]
    rng = np.random.default_rng(2)
    for e in exprs:
        low = share_coefficients(factor_common(e))
        assert count(low).mul <= count(e).mul
        f, g = sp.lambdify([a, b, c, d, x, y], e), sp.lambdify([a, b, c, d, x, y], low)
        for v in rng.uniform(-3, 3, (50, 6)):
            assert g(*v) == pytest.approx(f(*v), rel=1e-14, abs=1e-14)
    low = factor_common(exprs[0])
    assert (count(exprs[0]).mul, count(low).mul) == (8, 5)


def test_products_whose_coefficients_differ_by_powers_of_two_share_one(gen_cache):
    """share_scaled_factors (lnoc_codegen/lower.py): 2e-4 s dy, 4e-4 s, 1e-4 s u (dc_motor's
    learning) become t = 1e-4 s, then 2 t dy, 4 t, t u: equal for random values (relative
    1e-15), with one multiplication by a coefficient that is not a power of two instead of
    three; coefficients 3e-4 and 1e-4 (ratio 3) are left alone (mutations caught: a
    scale 2^(k+1), and grouping by the coefficient's exponent instead of its mantissa)."""
    from lnoc_codegen.backends.c.printer import power_of_two_exponent
    from lnoc_codegen.lower import Line, LoweredBlock, share_scaled_factors

    s_, dy, u, w = sp.symbols("s dy u w", real=True)
    exprs = [w - sp.Float(2e-4) * dy * s_, w - sp.Float(4e-4) * s_, w - sp.Float(1e-4) * s_ * u,
             w + sp.Float(3e-4) * s_ * dy]
    targets = sp.symbols("a0:4", real=True)
    lb = LoweredBlock("aux", "", [Line(tg, e, "next") for tg, e in zip(targets, exprs)])
    share_scaled_factors(lb)

    def scaled_muls(e):   # products by a numeric coefficient that is not +-1 or +-2^k
        return sum(1 for m in sp.preorder_traversal(e) if m.is_Mul and m.as_coeff_Mul()[0].is_Number
                   and abs(m.as_coeff_Mul()[0]) != 1 and power_of_two_exponent(float(m.as_coeff_Mul()[0])) is None)

    assert [line.kind for line in lb.lines] == ["temp", "next", "next", "next", "next"]
    assert lb.lines[0].expr == sp.Float(1e-4) * s_
    assert sum(scaled_muls(line.expr) for line in lb.lines) == 2   # 1e-4 s once, 3e-4 s dy kept
    env = {line.target: line.expr for line in lb.lines}
    rng = np.random.default_rng(3)
    for v in rng.uniform(-5, 5, (50, 4)):
        vals = dict(zip((s_, dy, u, w), v))
        t0 = float(env[lb.lines[0].target].subs(vals))
        for tg, e in zip(targets, exprs):
            got = float(env[tg].subs({**vals, lb.lines[0].target: t0}))
            assert got == pytest.approx(float(e.subs(vals)), rel=1e-15, abs=1e-18)


def test_a_reference_of_the_phase_alone_is_its_exact_table(gen_cache):
    """tabulate_references: dc_motor's y_d = 2 sin(4 pi t) + 1 and its derivatives, read from
    their tables by the C double build, against the formulas written here (not the
    generator's): within 1e-12 over the 500-step period and past its wrap (mutations
    caught: a table of the cosine for y_d', a phase read one count late)."""
    import math

    from host_tools.sil.build import CController

    model, gen = gen_cache("dc_motor_thesis")
    assert "dc_motor_thesis_phase0_ref1" in gen.c_file.read_text()
    ctrl = CController(gen, "double")
    w = 4 * math.pi
    for k in range(700):
        out = ctrl.step({"theta": 0.0})
        tk = k * model.h
        assert out["ref0"] == pytest.approx(2 * math.sin(w * tk) + 1, abs=1e-12)
        assert out["ref1"] == pytest.approx(2 * w * math.cos(w * tk), abs=1e-11)
        assert out["ref2"] == pytest.approx(-2 * w * w * math.sin(w * tk), abs=1e-9)
