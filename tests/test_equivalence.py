"""Generated C vs the Python reference, step by step, on a recorded input sequence.

Tolerances: C double vs Python double <= 1e-9 of each signal's peak; C float
<= 1e-3 for example1, example2, vanderpol and the designed dc_motor (T = 40 ms), and within
the tolerance derived from the law's conditioning for dc_motor_thesis (T = 1 ms: see
host_tools/sil/equivalence.py).
"""
import pytest

from host_tools.sil.equivalence import equivalence
from host_tools.sil.run import run_closed_loop

SECONDS = {"example1": 6.0, "example2": 6.0, "vanderpol": 6.0, "dc_motor": 3.0, "dc_motor_thesis": 3.0,
           "dc_motor_pid": 3.0}


@pytest.mark.parametrize("name", list(SECONDS))
def test_open_loop_equivalence(name, gen_cache):
    model, gen = gen_cache(name)
    traj = run_closed_loop(model, SECONDS[name], gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    assert eq["steps"] >= 3000
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9, eq
    if name == "dc_motor_thesis":
        assert eq["float_tolerance_derived"] > 1e-3  # the law's 3.3e6 gain shows in the bound
        assert eq["c_float_vs_ref_double_max_rel"] <= eq["float_tolerance_derived"], eq
    else:
        assert eq["c_float_vs_ref_double_max_rel"] <= 1e-3, eq
    assert eq["c_float_vs_ref_double_max_rel"] > 0  # the float build really is float


def test_equivalence_detects_a_wrong_build(gen_cache):
    """A C step that differs from the reference by one coefficient must fail."""
    import numpy as np

    from host_tools.sil.run import max_rel_error, replay

    model, gen = gen_cache("example1")
    traj = run_closed_loop(model, 1.0, gen=gen)
    ref_o, _ = replay(gen, traj.inputs, "py")
    bad = {k: v * (1 + 1e-6) for k, v in ref_o.items()}
    err, _ = max_rel_error(bad, ref_o)
    assert err > 1e-9 and np.isclose(err, 1e-6, rtol=1e-3)


def test_a_saturated_law_does_not_widen_the_float_tolerance(gen_cache):
    """dc_motor_nn's law saturates on every step of this run: u is the bound whatever the
    rounding of u_raw = n / F', so the derived bound (which divides by min |F'| = d0 = 1e-4)
    must not apply: the tolerance is the fixed 1e-3 and the float build meets it (mutation
    caught: min |M| over every step, which made it 2.4e3, a check that could not fail)."""
    model, gen = gen_cache("dc_motor_nn")
    traj = run_closed_loop(model, 3.0, gen=gen)
    eq = equivalence(model, gen, traj.inputs)
    assert eq["float_tolerance"] == 1e-3
    assert 0 < eq["c_float_vs_ref_double_max_rel"] <= 1e-3, eq
    assert eq["c_double_vs_ref_double_max_rel"] <= 1e-9, eq
