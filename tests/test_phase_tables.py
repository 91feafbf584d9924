"""The reference's sine tables (lnoc_codegen/ir.py TWO_LEVEL_DOC, SPLIT_DOC): the generated C's
sin and cos of a phase against math.sin/cos of its angle, over the whole circle, within the
stated bounds, in the float and the double build."""
from __future__ import annotations

import math

import numpy as np
import pytest

from host_tools.sil.build import CController
from lnoc_codegen import ir


def test_split_modulus_takes_the_fewest_entries():
    assert ir.split_modulus(10000) == (200, 50)         # 200 + 2 * 50 = 300 entries
    assert ir.split_modulus(9973) == ()                 # a prime has no split
    # 6000: 120 + 2 x 50 = 220 entries (100 + 2 x 60 ties it; 200 + 2 x 30 = 260, 240 + 2 x 25 = 290)
    assert ir.split_modulus(6000) == (120, 50)
    # 1250 = 50 x 25: 4 does not divide 50, so the coarse cosines get their own table: 100 + 50
    assert ir.split_modulus(1250) == (50, 25)


def _sweep(ctrl, ph, counts, inputs):
    rows = []
    for c in counts:
        ctrl.reset()
        ctrl.state_struct.phase0 = int(c)
        out = ctrl.step(inputs)
        rows.append((ph.angle(int(c)), out["ref0"], out["ref1"]))
    return np.array(rows)


@pytest.mark.parametrize("real, bound", [("float", 3.1e-7), ("double", 1e-14)])
def test_split_phase_tables_give_sin_and_cos(real, bound, gen_cache):
    # dc_motor_nn: y_d = 4 sin(2 pi t / 10) + 0.2, an exact phase of modulus 10000 = 200 x 50
    # (mutation caught: the coarse cosine read a quarter turn the wrong way, i_ + 150)
    model, gen = gen_cache("dc_motor_nn")
    ph = gen.program.phases[0]
    assert ph.split == (200, 50)
    rows = _sweep(CController(gen, real), ph, range(0, ph.modulus, 7), {"theta": 0.0})
    a = rows[:, 0]
    w = 2 * math.pi / 10
    # the bound is SPLIT_DOC's on sin and cos (amplitude 1), scaled by the amplitude, plus the
    # rounding of the reference's own product and sum
    assert np.max(np.abs(rows[:, 1] - (4 * np.sin(a) + 0.2))) <= 4 * bound + 4 * 2.0 ** -24 * (real == "float")
    assert np.max(np.abs(rows[:, 2] - 4 * w * np.cos(a))) <= 4 * w * (bound + 2.0 ** -24 * (real == "float"))


@pytest.mark.parametrize("real, bound", [("float", 3.1e-7), ("double", 1e-14)])
def test_two_level_tables_give_sin_and_cos(real, bound, gen_cache):
    # example1: y_d = cos(t / 2) / 2 + 7 / 2 on a 2^-32-turn phase; phases spread over the circle
    # and over the 16-bit remainder (mutation caught: the float build's c_ * r_ term dropped)
    model, gen = gen_cache("example1")
    ph = gen.program.phases[0]
    assert ph.two_level
    rng = np.random.default_rng(3)
    counts = np.concatenate([rng.integers(0, 2**32, 3000, dtype=np.uint64), [0, 2**31, 2**32 - 1, 0xFFFF, 2**24 - 1]])
    rows = _sweep(CController(gen, real), ph, counts, {"y": 0.0, "dy1": 0.0, "x2": 0.0})
    a = rows[:, 0]
    assert np.max(np.abs(rows[:, 1] - (0.5 * np.cos(a) + 3.5))) <= 0.5 * bound + 4 * 2.0 ** -24 * (real == "float")
    assert np.max(np.abs(rows[:, 2] - (-0.25 * np.sin(a)))) <= 0.25 * (bound + 2.0 ** -24 * (real == "float"))
