"""A cartridge heater in an aluminium block: a first-order thermal plant, at h = 10 ms.

Plant (the SIL integrates it by RK4 with the model's own equations):

    T' = -a (T - T_amb) + b u,   y = T   (degC, s, V)

a = 0.5 1/s (a 2 s time constant), T_amb = 25 degC, b = 2 degC/s/V: 12 V holds 73 degC.

Wiring intended (UNO): a thermocouple amplifier, 0..5 V for 0..100 degC (20 degC per volt),
on A0, the mean of 4 conversions (10-bit: 0.1 degC a code, a quarter of it averaged); the
heater's MOSFET on D6, unipolar PWM, 0..12 V.

Design (chapter 3, relative degree 1: no differentiator):

- T' = W1 phi1 + W2 u with phi1 = [T - 25, 1], phi2 = [1]; true W1 = [-0.5, 0], W2 = 2.
- h = 10 ms: a thermal loop's period, which the firmware's tick makes with Timer2 at
  prescaler 128, 250 counts and every 5th match a tick (lnoc_codegen/tick.py); before the
  divider it built and hung at start-up.  `lnoc check` prints its budget: the four ADC
  conversions (~8,600 cycles with the read) cost twice the step (~4,000): at h = 1 ms the step
  and its I/O do not fit (lnoc build refuses it, naming the sensors), at 3 ms they do.
- Reference 50 + 5 sin(2 pi 0.2 t) degC: 500 samples a period at 10 ms, a flash table.
- Law T = 0.5 s: error pole -3 1/s, |z| = 0.97 at h = 10 ms (T_min = 7.5 ms).
- lambda = 1, K1 = [0.05, 0.05], K2 = [0.05]; W1(0) = [-0.3, 0], W2(0) = 1.5 (an engineer's
  guess); a box keeps W2 in [0.2, 10] (the heater heats).

tests/test_timing.py runs it in PIL at several periods; tests/test_budget_bound.py holds its
measured busy period against the budget's worst case.
"""
from __future__ import annotations

import sympy as sp

from lnoc_codegen.iomap import Analog, IoMap, UnipolarPWM
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, Robust, SlidingModeAux, Y, t

T, u = sp.symbols("T u", real=True)
A, T_AMB, B = 0.5, 25.0, 2.0
IO = IoMap(inputs={"T": Analog(channel="A0", gain=20.0, oversample=4)},
           outputs={"u": UnipolarPWM(pin="D6", full_scale=12.0)})
SCENARIO = dict(seconds=10.0, final_window=2.0, true_values={"W1_0_0": -A, "W1_0_1": 0.0, "W2_0_0": B})


def build(seed: int = 0, **overrides) -> LnocModel:
    plant = Plant(states=[T], input=u, f=[-A * (T - T_AMB)], g=[B], output=T, x0=[45.0],
                  doc="heater block", units={T: "degC", u: "V"})
    args = dict(
        name="heater", h=10e-3, plant=plant, relative_degree=1,
        reference=50 + 5 * sp.sin(2 * sp.pi * t / 5), output_name="T", state_map={T: Y[0]},
        aux=SlidingModeAux(phi1=[T - 25, 1], phi2=[1], lam=1.0, alpha=[1], K1=[0.05, 0.05], K2=[0.05],
                           W1_0=[-0.3, 0.0], W2_0=[1.5],
                           robust=Robust(box={"W1_0_0": (-5.0, 0.0), "W1_0_1": (-10.0, 10.0), "W2_0_0": (0.2, 10.0)})),
        law=LnocLaw(T=0.5, Q=1, nu=1e-6, regularisation="floor"), saturation=12.0, io=IO,
        input_ranges={"T": (0.0, 100.0)}, doc=__doc__)
    args.update(overrides)
    return LnocModel(**args)
