"""The float build's reference stays accurate for hours: time is a tick count,
periodic parts a wrapped uint32 phase."""
import math

import pytest

from host_tools.sil.build import CController


@pytest.mark.parametrize("hours", [0.0, 1.0, 10.0])
def test_reference_in_float_after_hours(hours, gen_cache):
    model, gen = gen_cache("dc_motor")
    ctrl = CController(gen, "float")
    k = int(hours * 3600 / model.h)
    ph = gen.program.phases[0]
    ctrl.state_struct.tick = k % 2**32
    ctrl.state_struct.phase0 = (k * ph.increment) % ph.modulus
    out = ctrl.step({"theta": 0.0})
    t = k * model.h
    w = 4 * math.pi
    # |error| of theta_d within float rounding of a value ~3: ~3e-7 (a float t would give ~1e-3 after an hour)
    assert abs(out["ref0"] - (2 * math.sin(w * t) + 1)) < 2e-6
    assert abs(out["ref1"] - 2 * w * math.cos(w * t)) < 2e-5
