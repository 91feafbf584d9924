"""A run-time setpoint (model.Setpoint): a setpoint written over serial (the tunable "setpoint"),
shaped by the prefilter (omega / (s + omega))^rho discretised exactly, so y_d and its rho
derivatives exist and are bounded; a setpoint step in PIL is followed with the designed rise time."""
from __future__ import annotations

import math
import pathlib
import shutil

import numpy as np
import pytest

from lnoc_codegen.blocks import prefilter
from lnoc_codegen.errors import ModelError
from lnoc_codegen.loader import load
from lnoc_codegen.model import Setpoint

PLANTS = pathlib.Path(__file__).resolve().parent / "plants"


@pytest.mark.parametrize("rho", [1, 2, 3])
def test_the_exact_discretisation_is_the_continuous_step_response(rho):
    w, h = 8.0, 1e-3
    Ad, Bd = prefilter.discrete(rho, w, h)
    Ad = np.array(Ad.tolist(), dtype=float)
    Bd = np.array(Bd.tolist(), dtype=float).ravel()
    x = np.zeros(rho)
    for k in range(1, 1001):
        x = Ad @ x + Bd * 1.0
        wt = w * k * h
        exact = 1.0 - math.exp(-wt) * sum(wt ** j / math.factorial(j) for j in range(rho))
        assert abs(x[-1] - exact) <= 1e-12
    assert math.isclose(prefilter.rise_time(1, 2.0), math.log(9.0) / 2.0, rel_tol=1e-9)
    # y_d^(rho) jumps by omega^rho x step and stays bounded by it; the lower ones are continuous
    assert math.isclose(prefilter.peak_derivative(rho, w, 1.0, rho), w ** rho, rel_tol=1e-6)


def test_c_equals_the_reference_through_setpoint_steps(tmp_path):
    from host_tools.sil.build import CController, generate
    from lnoc_codegen.pyref import ReferenceStep

    m = load("dc_motor", reference=Setpoint(value=0.0, bandwidth=8.0, lo=-6.0, hi=6.0))
    gen = generate(m, tmp_path)
    assert [t.path for t in gen.program.tunables] == ["setpoint"]
    c, py = CController(gen, "double"), ReferenceStep(gen.program)
    outs = []
    for k in range(2000):
        if k in (100, 900):
            v = 3.0 if k == 100 else -2.0
            assert c.tune({"setpoint": v}) == 0 == py.tune({"setpoint": v})
        th = 0.5 * math.sin(k * 1e-3)
        a, b = c.step({"theta": th}), py.step({"theta": th})
        outs.append((a["ref0"], b["ref0"], a["ref2"], b["ref2"], a["u"], b["u"]))
    o = np.array(outs)
    for j in (0, 2, 4):
        assert np.max(np.abs(o[:, j] - o[:, j + 1])) <= 1e-9 * max(1.0, np.max(np.abs(o[:, j + 1])))
    wt = 8 * 0.799                 # 799 updates with r = 3 (steps 100 .. 898) before step 899 reads y_d
    assert abs(o[899, 1] - 3.0 * (1 - math.exp(-wt) * (1 + wt))) < 1e-9   # y_d on the exact response
    assert c.tune({"setpoint": 7.0}) == 1                                         # outside [-6, 6]


BAD = [
    (Setpoint(value=0.0, bandwidth=0.0, lo=-1.0, hi=1.0), "reference.bandwidth"),
    (Setpoint(value=0.0, bandwidth=5.0, lo=1.0, hi=-1.0), "reference.lo"),
    (Setpoint(value=2.0, bandwidth=5.0, lo=-1.0, hi=1.0), "reference.value"),
    (Setpoint(value=0.0, bandwidth=float("inf"), lo=-1.0, hi=1.0), "reference.bandwidth"),
]


@pytest.mark.parametrize("sp_,field", BAD)
def test_bad_setpoints_name_the_field(sp_, field):
    from lnoc_codegen.api import validate

    with pytest.raises(ModelError) as exc:
        validate(load("dc_motor", reference=sp_))
    assert exc.value.field == field


def test_check_states_the_rise_time():
    from lnoc_codegen.api import check

    text = check(load("dc_motor", reference=Setpoint(value=0.0, bandwidth=8.0, lo=-6.0, hi=6.0))).text()
    assert f"10-90 % rise time {prefilter.rise_time(2, 8.0):.4g} s" in text


@pytest.mark.slow
def test_a_setpoint_step_in_pil_follows_the_designed_rise_time(tmp_path):
    from host_tools.pil import build, run
    from host_tools.sil.run import run_closed_loop
    from host_tools.tune import encode_param_frame

    for name in ("tank.py", "tank_setpoint.py"):
        shutil.copy(PLANTS / name, tmp_path / name)
    m = load(str(tmp_path / "tank_setpoint.py"))
    fw = build.build_firmware(m, build_dir=tmp_path / "fw")
    # 24 s, not the scenario's 30: the step at 12 s has its 90 % point by ~17 s and y_d is within
    # 1e-3 of r1 from 12 + ln(0.05 / 1e-3) / omega = 19.8 s (1.2e-4 at 24 s)
    t0, r0, r1, seconds = 12.0, 0.25, 0.30, 24.0
    r = run.run_pil(fw.example, seconds, fw=fw, rx=[(t0, encode_param_frame(fw.schema.schema_id, 1, {0: r1}))])

    def rise(t, y):
        s = t >= t0
        x = (y[s] - r0) / (r1 - r0)
        return t[s][np.argmax(x >= 0.9)] - t[s][np.argmax(x >= 0.1)]

    designed = prefilter.rise_time(1, m.reference.bandwidth)        # 4.39 s for omega = 0.5 rad/s
    pil = rise(r.plant_t, r.plant_output)
    assert abs(pil / designed - 1) <= 0.10, (pil, designed)
    sil = run_closed_loop(m, seconds, tune=[(t0, {"setpoint": r1})])
    assert abs(pil - rise(sil.t, sil.y)) <= 0.02                      # the SIL predicts it
    assert r.stats["overruns"] == 0 and r.stats["params"]["revision"] == 1
    f = r.frames
    assert abs(f.cols["level_d"][-1] - r1) < 1e-3                     # y_d has arrived
