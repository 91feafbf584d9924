"""A fan on a brushed motor under the model-free controller of chapter 4: a sigmoid network learns
the drift F and the input gain F' online, and nothing of the plant is in the controller.

Plant (the SIL integrates it by RK4 with the model's own equations):

    w' = -a w - c w^2 + b u   (rad/s, s, V),  a = 1 1/s, c = 0.002 s/rad, b = 30 rad/s^2/V

12 V spins it to ~200 rad/s.

Wiring intended (UNO): a tachometer, 0..5 V for 0..500 rad/s (100 rad/s per volt), on A0, the
mean of 2 conversions; the fan's MOSFET on D6, unipolar PWM, 0..12 V.

Design (chapter 4, relative degree 1):

- Network input z = [w]; `neurons` sigmoids (default 4, a build() argument) with centres over
  0..250 rad/s, c_j = 0.02 (so each sigmoid spans the speed range), w_o(0) from (0, 1) and
  w'_o(0) from (0, 2) with the seed; gamma = 0.5, lambda = 2, d0 = 1 (F' >= 1 rad/s^2/V); a box
  keeps w_o in [-100, 100] and w'_o in [-20, 60].
- h = 10 ms: the network's expf calls make the step ~30,000 cycles; at 1 ms it overruns (lnoc
  pil exits 3 naming the overruns and the fault that latched; lnoc build refuses it).
- Reference 120 + 30 sin(pi t / 2) rad/s.  Law T = 0.2 s, Q = 1.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen.iomap import Analog, IoMap, UnipolarPWM
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, Robust, SigmoidNetworkAux, Y, t

w, u = sp.symbols("w u", real=True)
A, C, B = 1.0, 0.002, 30.0
IO = IoMap(inputs={"w": Analog(channel="A0", gain=100.0, oversample=2)},
           outputs={"u": UnipolarPWM(pin="D6", full_scale=12.0)})
SCENARIO = dict(seconds=10.0, final_window=2.0)


def build(seed: int = 0, neurons: int = 4, **overrides) -> LnocModel:
    rng = np.random.default_rng(seed)
    net = dict(w_in=[[1.0]] * neurons, bias=np.linspace(0.0, 250.0, neurons).tolist(), sharpness=[0.02] * neurons,
               wo_0=rng.uniform(0.0, 1.0, neurons).tolist(), wpo_0=rng.uniform(0.0, 2.0, neurons).tolist())
    plant = Plant(states=[w], input=u, f=[-A * w - C * w * w], g=[B], output=w, x0=[100.0],
                  doc="fan", units={w: "rad/s", u: "V"})
    args = dict(
        name="fan", h=10e-3, plant=plant, relative_degree=1,
        reference=120 + 30 * sp.sin(sp.pi * t / 2), output_name="w", state_map={w: Y[0]},
        aux=SigmoidNetworkAux(inputs=[w], lam=2.0, gamma=0.5, alpha=[1], d0=1.0,
                              robust=Robust(box={"net_wo": (-100.0, 100.0), "net_wpo": (-20.0, 60.0)}), **net),
        law=LnocLaw(T=0.2, Q=1), saturation=12.0, io=IO, input_ranges={"w": (0.0, 500.0)}, doc=__doc__)
    args.update(overrides)
    return LnocModel(**args)
