"""Property tests of model validation: any numeric setting either composes or is
rejected with a ModelError naming its field, never another exception."""
import math

from hypothesis import given, settings, strategies as st

from lnoc_codegen.compose import compose
from lnoc_codegen.errors import ModelError
from lnoc_codegen.examples import example1, load
from lnoc_codegen.model import Differentiator, LnocLaw

numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64), st.integers(-10, 10))


def outcome(field, **overrides):
    try:
        compose(load("example2", **overrides))
        return "ok"
    except ModelError as exc:
        assert exc.field == field, (exc.field, str(exc))
        assert "Fix:" in str(exc)
        return "rejected"


@settings(max_examples=40, deadline=None, derandomize=True)
@given(T=numbers)
def test_horizon(T):
    got = outcome("law.T", law=LnocLaw(T=T, Q=2))
    assert got == ("ok" if math.isfinite(T) and T > 0 else "rejected")


@settings(max_examples=40, deadline=None, derandomize=True)
@given(C=numbers)
def test_differentiator_gain(C):
    got = outcome("derivatives[1].C", derivatives={1: Differentiator(C=C)})
    assert got == ("ok" if math.isfinite(C) and C > 0 else "rejected")


@settings(max_examples=40, deadline=None, derandomize=True)
@given(lam=numbers)
def test_auxiliary_lambda(lam):
    got = outcome("aux.lam", aux=example1.aux(0, lam=lam))
    assert got == ("ok" if math.isfinite(lam) and lam > 0 else "rejected")
