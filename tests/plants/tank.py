"""A water column filled by a pump and drained through an orifice (Torricelli).

Plant (the SIL integrates it by RK4 with the model's own equations):

    A level' = -a sqrt(level) + b u,   y = level

A = 0.002 m^2 (a 50 mm column), orifice a = 1.2e-4 m^2.5/s (Cd a_o sqrt(2 g): a 7.6 mm
hole at Cd = 0.6), pump b = 1e-5 m^3/s/V (7.2 l/min at 12 V); so
level' = -0.06 sqrt(level) + 0.005 u (m, s, V).  The pump runs from 0 to 12 V only
(unipolar PWM); holding 0.25 m takes 6 V.  The column starts at 0.2 m.

Wiring intended (UNO): level sensor 0..5 V for 0..0.5 m (0.1 m per volt) on A0, 10-bit ADC
(0.49 mm per code); pump PWM on D6 (OC0A), unipolar, 0..12 V.  The controller's one input
is the level in m, its output u in V.

Design (chapter 3, sliding-mode auxiliary system, relative degree 1: no differentiator):

- level' = W1 phi1 + W2 u with phi1 = [sqrt(level)], phi2 = [1]; true W1 = -0.06,
  W2 = 0.005.  The controller takes sqrtf of the measured level (~500 cycles); the input
  is declared in [0, 0.5] m (input_ranges, the sensor's span), so a reading outside it,
  or a NaN, is refused by the step (state held, u = 0, bad_input) and sqrtf never sees a
  negative.  Validation accepts the plant's sqrt: only the reference is checked for poles
  and branch cuts, and the level stays in 0.2..0.3 m, far from sqrt's edge under RK4.
- Reference 0.25 + 0.05 sin(2 pi 0.05 t) m: a 20 s period (20,000 steps) cannot be
  tabulated (the limit is 1024 entries), so the reference costs sinf + cosf, ~4,150
  cycles: half the step, affordable because rho = 1 needs no differentiator.
- Unipolar pump.  The controller saturates at +-12 V (symmetric); the firmware will clamp
  to [0, 12].  For rho = 1 the law (3.13) is u = (3/(2T) e + y_d' - W1 sqrt(level)) / W2,
  and the drain -W1 sqrt(level) >= 0.027 m/s exceeds the reference's fastest fall
  (0.0157 m/s), so u > 0 unless the level overshoots the reference by 4.7 mm (T = 0.5 s;
  the margin is least at 0.24 m on the falling slope).  The first fill (0.05 m below the
  reference) runs at +12 V for ~1 s and the learnt feed-forward never overshoots after it:
  u < 0 in 0 % of the steps (SIL and quantised, seeds 0-4), u >= 2.65 V throughout.
- Law T = 0.5 s: error pole -3/(2T) = -3 1/s, |z| = 0.997 at h = 1 ms (T_min = 0.75 ms).
  Gain 3/(2T)/W2 = 600 V/m: 0.29 V (six 8-bit PWM steps) per ADC code.
- lambda = 1, K1 = [0.2], K2 = [0.005]: the drain in volts, W1/W2, is learnt within ~6 s;
  the two regressors (sqrt(level) in 0.45..0.55, and u) are nearly collinear, so W1 and W2
  themselves are not separately identified in 20 s (seed 0: -0.0706, 0.0057).  Initial
  estimates drawn with the seed: W1 = -U(0.03, 0.09), W2 = U(0.003, 0.008) (seed 0:
  -0.0682, 0.00436).  Box (beyond the thesis): W1 in [-0.5, 0] (the orifice drains), W2 in
  [0.001, 0.05] (the pump fills).
- Scenario latency 0.68 ms: the PIL's measured input-to-actuation delay (`lnoc pil`,
  latency mean 10,955 cycles: the ADC conversion, the step and the PWM write).

Measured (seed 0; tests/plants/README.md):
  lnoc check: no warning (info: T above T_min; the box).
  lnoc sil (20 s, float): mean |e| 5.88 mm, final-window (5 s) max |e| 0.86 mm, saturated
    5.5 % (the first fill); equivalence within tolerance: C double vs Python 0, C float vs
    Python 3.5e-5 (tolerance 1e-3).
  lnoc bench: cycles a step min 7,564 / mean 8,504 / max 8,667 of 16,000.
  Quantised (scratch experiment: ADC floor to 0.488 mm, 8-bit PWM of 12 V clamped at 0):
    mean |e| 5.85 mm = 12 codes, 0.99x the unquantised run (seeds 0-4: 0.99-1.00);
    final-window max 0.58 mm; u < 0 in 0 % of the steps.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen.iomap import Analog, IoMap, UnipolarPWM
from lnoc_codegen.model import LnocLaw, LnocModel, Plant, Robust, SlidingModeAux, Y, t

level, u = sp.symbols("level u", real=True)

AREA, ORIFICE, PUMP = 0.002, 1.2e-4, 1e-5  # m^2, m^2.5/s, m^3/s/V
C1, C2 = ORIFICE / AREA, PUMP / AREA  # level' = -C1 sqrt(level) + C2 u
U_MAX = 12.0  # V, the pump's supply

# beyond the thesis: the declared bounds of W1 = -C1 and W2 = C2 (a box)
ROBUST = Robust(box={"W1_0_0": (-0.5, 0.0), "W2_0_0": (0.001, 0.05)})

# how the controller meets the UNO: the level sensor's 0..5 V (0.1 m per volt) on A0, the
# pump on D6, unipolar 0..12 V (off on a fault)
IO = IoMap(inputs={"level": Analog(channel="A0", gain=0.1)},
           outputs={"u": UnipolarPWM(pin="D6", full_scale=U_MAX)})

SCENARIO = dict(seconds=20.0, final_window=5.0, latency=0.68e-3,
                true_values={"W1_0_0": -C1, "W2_0_0": C2})


def plant() -> Plant:
    return Plant(states=[level], input=u, f=[-C1 * sp.sqrt(level)], g=[C2], output=level, x0=[0.2],
                 doc="Torricelli tank with a pump", units={level: "m", u: "V"})


def initial_estimates(seed: int) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    return [-float(rng.uniform(0.03, 0.09))], [float(rng.uniform(0.003, 0.008))]


def build(seed: int = 0, **overrides) -> LnocModel:
    w1, w2 = initial_estimates(seed)
    args = dict(
        name="tank", h=1e-3, plant=plant(), relative_degree=1,
        reference=sp.Rational(1, 4) + sp.Rational(1, 20) * sp.sin(sp.pi * t / 10), output_name="level",
        state_map={level: Y[0]},
        aux=SlidingModeAux(phi1=[sp.sqrt(level)], phi2=[1], lam=1.0, alpha=[1], K1=[0.2], K2=[0.005],
                           W1_0=w1, W2_0=w2, robust=ROBUST),
        law=LnocLaw(T=0.5, Q=1, nu=1e-6, regularisation="floor"), saturation=U_MAX, io=IO,
        input_ranges={"level": (0.0, 0.5)},
        doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
