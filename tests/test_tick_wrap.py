"""Time that never wraps within a board's life: a reference with a non-periodic part (a ramp,
y_d = 2 sin(4 pi t) + t / 10) reads the sample counter k, which the generated step keeps past the
32-bit wrap (`tick` and `tick_base`, 2^32 times its wraps, lnoc_codegen/ir.py): started 5 samples before the 32-bit wrap
(2^32 samples, 49.7 days at 1 kHz), y_d goes on rising across it in the Python reference, the C
double build and the C float build, each equal to the closed form at k (double to 1e-9, float to
float accuracy).  With the 32-bit counter alone the C's t jumped back from 4,294,967 s to 0."""
from __future__ import annotations

import math

import pytest
import sympy as sp

from host_tools.sil.build import CController, generate
from lnoc_codegen import ir
from lnoc_codegen.loader import load
from lnoc_codegen.model import t
from lnoc_codegen.pyref import ReferenceStep

H = 1e-3
K0 = ir.TICK_WRAP - 5
STEPS = 12
# |C - closed form| at y_d ~ 4.3e5: double to 1e-9; float to 2^-20 of the value (a few float ulps:
# k itself rounds to a multiple of 512 in float there, which t / 10 turns into 0.05)
TOL = {"py": 1e-9, "double": 1e-9, "float": 2.0**-20}


@pytest.fixture(scope="module")
def ramp(tmp_path_factory):
    return generate(load("dc_motor", reference=2 * sp.sin(4 * sp.pi * t) + t / 10), tmp_path_factory.mktemp("wrap"))


def closed_form(k: int, phase_count: int) -> float:
    # the phase counts 1/500 turn a step (4 pi at 1 kHz), exactly; t = k h
    return 2.0 * math.sin(2.0 * math.pi * phase_count / 500) + k * H / 10.0


@pytest.mark.parametrize("kind", ["py", "double", "float"])
def test_a_ramp_reference_is_continuous_across_the_tick_wrap(ramp, kind):
    prog = ramp.program
    assert prog.uses_tick
    ctrl = ReferenceStep(prog) if kind == "py" else CController(ramp, kind)
    ctrl.reset()
    ctrl.tick = K0
    ref0 = prog.ref0_names[0]
    got, want = [], []
    for _ in range(STEPS):
        k, (phase,) = ctrl.tick, ctrl.phases().values()
        out = ctrl.step({i.name: 0.0 for i in prog.inputs})
        got.append(out[ref0])
        want.append(closed_form(k, phase))
    assert ctrl.tick == K0 + STEPS                          # past 2^32, in every build
    scale = 1.0 if kind != "float" else max(map(abs, want))
    for g, w in zip(got, want):
        assert abs(g - w) <= TOL[kind] * scale, (kind, g, w)
    # continuous: no step moves y_d by more than the sine's largest change in 1 ms (2 x 4 pi x h)
    # plus the ramp's h / 10, and float's k-rounding (a 512-sample step of the float k: 0.0512)
    jump = 2 * 4 * math.pi * H + H / 10 + (0.0512 if kind == "float" else 1e-9)
    assert all(abs(b - a) <= jump for a, b in zip(got, got[1:])), (kind, got)


def test_the_c_carries_the_high_word_only_when_k_is_read(ramp, tmp_path):
    h = ramp.h_file.read_text() if hasattr(ramp, "h_file") else (ramp.out_dir / "dc_motor.h").read_text()
    c = ramp.c_file.read_text()
    assert "LNOC_REAL tick_base;" in h and "state->tick_base += (LNOC_REAL)4294967296.0;" in c
    assert c.count("dc_motor_wrap_(state);") == 1 and "return state->tick_base + (LNOC_REAL)state->tick;" in c
    pure = generate(load("dc_motor"), tmp_path / "pure")
    assert not pure.program.uses_tick
    assert "tick_base" not in pure.c_file.read_text() and "tick_base" not in (pure.out_dir / "dc_motor.h").read_text()
