"""Three-way equivalence on a recorded input sequence: Python reference (double),
generated C on the host (float), generated C with avr-libc on the simulated
ATmega328P (lnoc replay --target avr-sim).  Errors are normalised by each signal's
peak, as in the core issue."""
from __future__ import annotations

import numpy as np
import pytest

from host_tools.pil.replay import replay_avr
from host_tools.sil.equivalence import FIXED_FLOAT_TOLERANCE, as_float32, derived_float_tolerance
from host_tools.sil.run import max_rel_error, replay, run_closed_loop

pytestmark = pytest.mark.slow

STEPS = 2000
EXAMPLE1_AVR_VS_FLOAT = 1e-4
EXAMPLE1_AVR_VS_DOUBLE = 1e-3


def _three_way(gen_cache, name):
    model, gen = gen_cache(name)
    traj = run_closed_loop(model, seconds=STEPS * float(model.h), controller="double", gen=gen)
    ins = as_float32(traj.inputs[:STEPS])
    assert len(ins) == STEPS
    ref_o, ref_s = replay(gen, ins, "py")
    flt_o, flt_s = replay(gen, ins, "float")
    rows = replay_avr(name, ins)
    ref, flt = {**ref_o, **ref_s}, {**flt_o, **flt_s}
    common = [k for k in ref if k in rows[0]]
    assert {"u", "ref0"} <= set(common) and len(common) >= len(ref_o)
    avr = {k: np.array([r[k] for r in rows], dtype=float) for k in common}
    ref = {k: ref[k] for k in common}
    flt = {k: flt[k] for k in common}
    return model, ref_o, ref_s, ref, flt, avr, rows


def test_example1_avr_sim_matches_host_float_and_python(gen_cache):
    _, _, _, ref, flt, avr, rows = _three_way(gen_cache, "example1")
    e_flt, sig_flt = max_rel_error(avr, flt)
    e_ref, sig_ref = max_rel_error(avr, ref)
    assert e_flt <= EXAMPLE1_AVR_VS_FLOAT, (e_flt, sig_flt)
    assert e_ref <= EXAMPLE1_AVR_VS_DOUBLE, (e_ref, sig_ref)
    assert min(r["cycles"] for r in rows) > 500          # the step really ran on the chip


def test_dc_motor_avr_sim_within_the_derived_float_tolerance(gen_cache):
    model, ref_o, ref_s, ref, flt, avr, _ = _three_way(gen_cache, "dc_motor")
    tol = max(FIXED_FLOAT_TOLERANCE, derived_float_tolerance(model, ref_o, ref_s))
    e_flt, sig_flt = max_rel_error(avr, flt)
    e_ref, sig_ref = max_rel_error(avr, ref)
    assert e_flt <= tol, (e_flt, sig_flt, tol)
    assert e_ref <= tol, (e_ref, sig_ref, tol)
