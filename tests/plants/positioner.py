"""A user's state-feedback positioning stage: a carriage on a lead screw driven by a DC motor,
position and speed both measured (a linear encoder and a tachometer), the motor's damping and
gain unknown.

    x' = v,   v' = -b v + k u,   y = x            (x in m, v in m/s, u in V)

b = 6 1/s, k = 0.8 m/(s^2 V) (the carriage reaches 0.13 m/s at 1 V), |u| <= 12 V.  The
chapter-2 family (StateAux, law (2.26)) learns the second row, Wf = [0, -b] on phi_f = [x, v]
and Wg = k (the first row, x' = v, is kinematics: known, not learnt), from a rough prior
(each within 30 %).  The reference moves the carriage 0.1 m and back once a second.

The law's horizon T = 0.02 s (the user's choice: fast for a positioning loop) with nu left to
the family (LnocLaw(nu=None)): (2.26) adds (T R + nu) / kappa to M^T Q M with kappa ~ T^5, so the
thesis's fixed nu = 1e-6 would leave the law 2e-4 of its gain at this T (`lnoc check` warns,
`lnoc sil` fails the law verdict: it sits still, mean |e| 0.04 m); the family's default scales
nu with kappa.  Measured (`lnoc sil tests/plants/positioner.py`): mean |e| 1.289e-5 m at T = 0.02 s,
near the encoder's count; the design procedure from T = h (`lnoc check ... --design --set
law.T=0.002`) picks the same T (3.784e-5 m at T = h).  tests/test_state_feedback.py holds it to
2 x the design's.

h = 2 ms: at 1 ms the step (~7,300 cycles) and its I/O (~9,500: the tachometer's ADC read 4,154
and a 46-byte frame) take 105 % of the period; `lnoc build` refuses it, and its PIL overran 80
times in 2 s (tests/test_budget_bound.py).
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.iomap import Analog, Encoder, HBridge, IoMap
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, Robust, StateAux, t

x, v, u = sp.symbols("x v u", real=True)
B, K = 6.0, 0.8

# a 4 mm lead screw with a 100-line encoder (x4: 10 um per count); a tachometer on A0,
# -0.5 .. 0.5 m/s over 0 .. 5 V (1 mm/s per ADC code); the motor on an H-bridge from 12 V.
IO = IoMap(inputs={"x": Encoder(units_per_count=1e-5), "v": Analog(channel="A0", gain=0.2, offset=-0.5)},
           outputs={"u": HBridge(v_supply=12.0)})

SCENARIO = dict(seconds=6.0, final_window=2.0,
                true_values={"Wf_1_1": -B, "Wg_1_0": K})


def build(seed: int = 0, **overrides) -> LnocModel:
    plant = Plant(states=[x, v], input=[u], f=[v, -B * v], g=[[0], [K]], output=[x], x0=[0.0, 0.0],
                  doc="a carriage on a lead screw", units={x: "m", v: "m/s", u: "V"})
    aux = StateAux(phi_f=[x, v], phi_g=[[1]], Kx=[20.0, 20.0], Kf=[5000.0, 5000.0], Kg=[500.0, 500.0],
                   Wf_0=[[0.0, 1.0], [0.0, -0.7 * B]], Wg_0=[[0.0], [1.3 * K]],
                   Wf_adapt=[[False, False], [False, True]], Wg_adapt=[[False], [True]],
                   robust=Robust(box={"Wf_1_1": (-100.0, 0.0), "Wg_1_0": (0.05, 20.0)}))
    args = dict(name="positioner", h=2e-3, plant=plant, relative_degree=2,
                reference=[sp.Rational(1, 20) * (1 - sp.cos(2 * sp.pi * t))], aux=aux,
                law=LnocLaw(T=0.02, Q=1, R=0), saturation=12.0, io=IO, doc=__doc__)
    args.update(overrides)
    return LnocModel(**args)
