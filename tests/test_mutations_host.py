"""Behavioural tests for one-line changes that no test caught (issue 21, item 9).  Each test
names the mutation it fails on, checked by applying it.  The generated C runs under gcc
through ctypes (host_tools.sil.build), the Python reference beside it; no golden text is
compared here.  (The sweep cell key without `seed`: tests/test_sweep.py, two seeds.)"""
from __future__ import annotations

import math

import pytest
import sympy as sp

from host_tools.sil.build import CController, generate
from lnoc_codegen import ir
from lnoc_codegen.loader import load
from lnoc_codegen.model import nu_of
from lnoc_codegen.pyref import ReferenceStep
from user_models import FRICTION, MOTOR


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("mutations")
    (d / "friction.py").write_text(FRICTION)
    return d


def _model(model_dir, name, **replace):
    text = MOTOR
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    (model_dir / name).write_text(text)
    return load(str(model_dir / name))


def _controllers(gen):
    return {"py": ReferenceStep(gen.program), "double": CController(gen, "double"), "float": CController(gen, "float")}


def _first_step(ctrl, state: dict, theta: float = 0.0) -> dict:
    """One step from the initial state with `state`'s estimates set: the law at t = 0, where the
    reference sin(2 pi t) moves at 2 pi rad/s and the differentiator is at rest (n != 0)."""
    ctrl.reset()
    ctrl.set_state_by_name({**ctrl.state_by_name(), **state})
    return ctrl.step({"theta": theta})


def test_the_floored_gain_keeps_the_sign_of_M(model_dir, tmp_path):
    """regularisation "floor": u = n / M~, M~ = M with its magnitude floored at nu and its sign
    kept.  M = W2^ phi2 = -1e-9 and +1e-9 (below nu = 1e-6): u_raw = n / (-nu) and n / (+nu),
    opposite and 1e6 |n| each, in the Python reference and the C (double and float).
    Mutation caught: blocks/law.py `copysign(nu_, M)` -> `nu_` (the same u for both signs)."""
    model = _model(model_dir, "floor.py")
    assert model.law.regularisation == "floor" and nu_of(model.law) == 1e-6
    gen = generate(model, tmp_path / "gen")
    for kind, ctrl in _controllers(gen).items():
        neg = _first_step(ctrl, {"W2_0_0": -1e-9, "W1_0_0": 0.0, "W1_0_1": 0.0, "W1_0_2": 0.0})["u_raw"]
        pos = _first_step(ctrl, {"W2_0_0": +1e-9, "W1_0_0": 0.0, "W1_0_1": 0.0, "W1_0_2": 0.0})["u_raw"]
        assert abs(pos) > 1e5 and math.isfinite(pos), (kind, pos)           # |n| / nu: the floor, not 1/M
        assert neg == pytest.approx(-pos, rel=1e-6), (kind, neg, pos)      # the sign of M, kept


def test_an_inverse_square_root_is_one(model_dir, tmp_path):
    """A basis function 1/sqrt(1 + omega^2) (x^(-1/2) in the printer): the C step equals the
    Python reference (double to 1e-12 over 300 steps), and the printed C has the division.
    Mutation caught: backends/c/printer.py the `e == -sp.S.Half` branch printing
    `LNOC_SQRT(b)` (the C's phi would be sqrt(1 + omega^2): another u from the first step)."""
    model = _model(model_dir, "inv_sqrt.py", **{"phi1=[omega, 1, coulomb(omega)]":
                                                "phi1=[omega, 1, 1 / sp.sqrt(1 + omega**2)]"})
    gen = generate(model, tmp_path / "gen")
    assert "LNOC_F(1.0)/LNOC_SQRT(" in gen.c_file.read_text()
    py, c = ReferenceStep(gen.program), CController(gen, "double")
    py.reset(), c.reset()
    worst = 0.0
    for k in range(300):
        meas = {"theta": 0.3 * math.sin(0.01 * k) + 0.05 * math.cos(0.03 * k)}
        a, b = py.step(meas), c.step(meas)
        for name in a:
            worst = max(worst, abs(a[name] - b[name]) / max(1.0, abs(a[name])))
    assert worst <= 1e-12, worst
    # and the printer itself: x^(-1/2) at x = 4 is 0.5 (not 2)
    from lnoc_codegen.backends.c.printer import LnocCPrinter

    x = sp.Symbol("x", positive=True)
    text = LnocCPrinter({x: "x"}).doprint(x ** sp.Rational(-1, 2))
    assert eval(text.replace("LNOC_F(1.0)", "1.0").replace("LNOC_SQRT", "math.sqrt"), {"math": math, "x": 4.0}) == 0.5


@pytest.mark.parametrize("kind", ["double", "float", "py"])
def test_the_step_flags_an_actuator_value_that_is_not_finite(kind, model_dir, tmp_path_factory):
    """No saturation, a learnt drift W1^ = inf: u = -inf, and the step's status has the
    nonfinite bit; W1^ = nan: u = nan, the same.  A finite u: not set.
    Mutation caught: templates/model.c.j2 `!isfinite(out->u)` weakened to `isnan(out->u)` (inf
    passes as a number) -- or the check dropped -- and the same in pyref.py's _status."""
    gen = _unsaturated(model_dir, tmp_path_factory)
    ctrl = _controllers(gen)[kind]
    nonfinite = ir.STATUS["nonfinite"]
    for w1, expect in ((math.inf, -math.inf), (math.nan, math.nan), (0.0, None)):
        out = _first_step(ctrl, {"W1_0_0": 0.0, "W1_0_1": w1, "W1_0_2": 0.0, "W2_0_0": 50.0})
        if expect is None:
            assert math.isfinite(out["u"]) and not ctrl.status & nonfinite, (kind, out["u"], ctrl.status)
        else:
            assert (math.isnan(out["u"]) if math.isnan(expect) else out["u"] == expect), (kind, out["u"])
            assert ctrl.status & nonfinite, (kind, w1, out["u"], ctrl.status)


_UNSATURATED = {}


def _unsaturated(model_dir, tmp_path_factory):
    if "gen" not in _UNSATURATED:
        model = _model(model_dir, "unsaturated.py", **{"regularisation=\"floor\"), saturation=7.0)":
                                                       "regularisation=\"floor\"), saturation=None)"})
        assert model.saturation is None
        _UNSATURATED["gen"] = generate(model, tmp_path_factory.mktemp("unsat") / "gen")
    return _UNSATURATED["gen"]


def test_the_design_gives_the_differentiator_three_times_the_reach(model_dir):
    """The design procedure's C: 3 x |y_d''|max / 1.1, rounded up on 1-2-5, never lowered.  The
    reference sin(2 pi t) has |y_d''|max = 4 pi^2 = 39.48: 3 x 39.48 / 1.1 = 107.7 -> C = 200
    from C = 10 (a margin of 2 would give 71.8 -> 100).
    Mutation caught: host_tools/sil/sampled_design.py REACH_MARGIN 3 -> 2 (and -> 1)."""
    from host_tools.sil import sampled_design as sd

    _model(model_dir, "reach.py")
    d = sd.design(str(model_dir / "reach.py"), sets=["derivatives.1.C=10"], seconds=0.5)
    row = next(r for r in d["rules"] if r["field"] == "derivatives.1.C")
    assert row["was"] == 10.0 and row["now"] == 200.0, row
    assert "derivatives.1.C=200" in d["sets"]
    peak = 4 * math.pi ** 2
    assert row["now"] * 1.1 >= 3 * peak > 100 * 1.1     # the designed C reaches 3x the peak; 100 would not
