"""A belt cart: a DC motor drives a toothed belt over a 10 mm-radius pulley, the carriage going round
a closed track (a conveyor: its position grows without end).

Plant (the SIL integrates it by RK4 with the model's own equations):

    x'' = -a x' + b u   (m, s, V),  a = 5 1/s, b = 2 m/s^2/V

Wiring intended (UNO): a 2,000-count (4x) encoder on the motor shaft, on D2/D3: 2 pi 0.01 / 2000
= 31.4 um a count; an analog tachometer on A0, 0..5 V for -0.8..+0.8 m/s (0.32 m/s a volt); the
H-bridge's PWM on D6, direction on D7/D8, 12 V.

Design (chapter 3, relative degree 2, the velocity measured by the tachometer: a measured
derivative, so no differentiator):

- x'' = W1 phi1 + W2 u with phi1 = [v], phi2 = [1]; true W1 = -5, W2 = 2.
- Every count of the encoder is an interrupt (~127 cycles).  The tachometer's span, declared
  as input_ranges["dy1"] = (-0.8, 0.8) m/s, bounds the count rate at 25,465 a second, which the
  budget counts: at h = 1 ms the step, the ADC read, the frame and ~40 encoder interrupts do not
  fit (lnoc build refuses it, naming the encoder's cycles); at h = 2 ms they do.
- Reference 0.7 t m: the carriage at 0.7 m/s, 22,282 counts a second, all the time (so the PIL's
  busiest period has the encoder near the rate the budget counts).
- Law T = 0.1 s, Q = 100; lambda = 2; K1 = [1], K2 = [0.5]; W1(0) = -3, W2(0) = 1.5; a box
  keeps W1 in [-50, 0] and W2 in [0.2, 20].
"""
from __future__ import annotations

import math

import sympy as sp

from lnoc_codegen.iomap import Analog, Encoder, HBridge, IoMap
from lnoc_codegen.model import LnocLaw, LnocModel, Measured, Plant, Robust, SlidingModeAux, Y, t

x, v, u = sp.symbols("x v u", real=True)
A, B = 5.0, 2.0
PER_COUNT = 2 * math.pi * 0.01 / 2000   # m a count
V_SPAN = 0.8                            # m/s, the tachometer's +-range
IO = IoMap(inputs={"x": Encoder(cpr=2000, units_per_count=PER_COUNT),
                   "dy1": Analog(channel="A0", gain=2 * V_SPAN / 5.0, offset=-V_SPAN)},
           outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"), v_supply=12.0)})
SCENARIO = dict(seconds=5.0, final_window=2.0, true_values={"W1_0_0": -A, "W2_0_0": B})


def build(seed: int = 0, **overrides) -> LnocModel:
    plant = Plant(states=[x, v], input=u, f=[v, -A * v], g=[0, B], output=x, x0=[0.0, 0.0],
                  doc="belt cart", units={x: "m", v: "m/s", u: "V"})
    args = dict(
        name="cart", h=2e-3, plant=plant, relative_degree=2,
        reference=sp.Rational(7, 10) * t, output_name="x",
        derivatives={1: Measured(v)}, state_map={x: Y[0], v: Y[1]},
        aux=SlidingModeAux(phi1=[v], phi2=[1], lam=2.0, alpha=[1], K1=[1.0], K2=[0.5], W1_0=[-3.0], W2_0=[1.5],
                           order=1, robust=Robust(box={"W1_0_0": (-50.0, 0.0), "W2_0_0": (0.2, 20.0)})),
        law=LnocLaw(T=0.1, Q=100, regularisation="floor"), saturation=12.0, io=IO,
        input_ranges={"dy1": (-V_SPAN, V_SPAN)}, doc=__doc__)
    args.update(overrides)
    return LnocModel(**args)
