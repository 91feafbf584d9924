"""A geared DC motor position servo with a potentiometer on the output shaft.

Plant (the SIL integrates it by RK4, 10 sub-steps a period):

    theta' = omega,   omega' = -a omega + b u + c,   y = theta

a = 20 1/s (a 50 ms mechanical time constant through the gearbox), b = 10 rad/s^2/V (5 rad/s,
48 rpm, at the 10 V saturation), c = -3 rad/s^2 (a constant load torque, 0.3 V to hold); u
in volts from a 12 V supply, saturated at +-10 V.  Slower and far more damped than the
reference DC motor (a = 5, b = 100): the damping term a omega dominates, so the learnt
feed-forward carries the tracking.

Wiring intended (UNO): potentiometer wiper on A1, 300 degrees (5.236 rad) over 0..5 V,
10-bit ADC (5.11 mrad per code); H-bridge PWM on D5 (OC0B), direction on D7/D8.  The
controller's one input is the angle theta in rad measured from mid-travel (the firmware's
ADC scaling: theta = (code - 512) 5.236/1024, so -2.62..+2.62 rad), its output u in V.
The shaft starts at rest at mid-travel, theta = 0.

Design (chapter 3, sliding-mode auxiliary system of order 1 on the differentiator's
omega_e, as in dc_motor):

- theta'' = W1 . [omega, 1] + W2 u, phi2 = [1]: the structure of (3.18); true
  W1 = [-a, c] = [-20, -3], W2 = b = 10.
- Angle from mid-travel, start at 0: the differentiator's z1 starts at 0, so the first
  measurement must be near 0.  With the pot's absolute reading (2.0 rad at the start) z2
  was kicked to 15 rad/s, the learning of W1_0_0 knocked from -22.7 to -2.3 (40 s to
  recover), and at ~3 rad the float build left the equivalence tolerance (1.26e-3 > 1e-3:
  the differentiator's sqrt|z1 - w| amplifies the float spacing of w).
- Reference 1 + 0.5 sin(2 pi t) rad (29..86 degrees from mid-travel, 1 Hz): 1/1000 turn a
  step, so y_d and its derivatives come from a 1000-entry flash sine table (~640 cycles).
  The first 1 rad is a step from the rest position (saturated for ~0.25 s).  Peak speed
  3.1 rad/s, |u| up to ~7 V after the step.
- Law T = 0.1 s: error poles -12.5 +- 13.3j, |z| = 0.988 (T_min = 1.33 ms); 10/(3T^2)/b =
  33 V/rad, 0.17 V (3.6 PWM steps) per ADC code.  On the quantised pot omega_e lags ~5 ms
  (the staircase), which the learning turns into all W ~12 % low; the y_d''/W2 feed-forward
  error this leaves grows as 3T^2/10, so a larger T is worse here (quantised final-window
  max |e| 0.024 rad at T = 0.2 s, 0.011 at 0.1 s; 0.008 at 0.05 s, with 4x the gain).
- Differentiator C = 100, implicit (|theta''| reaches b u_max = 100 rad/s^2 in the step).
  Explicit Euler with C = 50 is measured better on the quantised pot (quantised /
  unquantised mean |e| 1.00-1.07, final-window max 0.006-0.009 rad: no lag) and ~550 cycles
  cheaper, but its chattering sliding mode makes the replay chaotic: the float build
  matches only "within the replay's own conditioning" (u 0.096 V from double, s 9 %)
  instead of within 1e-3; the implicit one is kept for a clean equivalence.
- lambda = 2, K1 = [2, 10], K2 = [2]: the estimates converge within ~6 s (seed 0: W1 ->
  [-19.3, -2.84], W2 -> 9.70).  Initial estimates drawn with the seed: W1 = [-U(10, 30),
  0], W2 = U(5, 15) (seed 0: [-22.7, 0], 7.70).  Box (beyond the thesis): damping W1_0_0
  in [-100, 0], load W1_0_1 in [-50, 50], input gain W2 in [2, 50].
- Scenario latency 0.63 ms: the PIL's measured input-to-actuation delay (`lnoc pil`,
  latency mean 10,055 cycles: the ADC conversion, the step and the PWM write).

Measured (seed 0; tests/plants/README.md):
  lnoc check: no warning (info: T above T_min; the box).
  lnoc sil (10 s, float): mean |e| 0.0321 rad, final-window (2 s) max |e| 0.0019 rad,
    saturated 2.6 % (the first step); equivalence within tolerance: C double vs Python 0,
    C float vs Python 6.0e-6 (tolerance 1e-3).
  lnoc bench: cycles a step min 6,189 / mean 7,481 / max 7,716 of 16,000.
  Quantised (scratch experiment: ADC floor to 5.11 mrad, 8-bit PWM of 12 V): mean |e|
    0.0360 rad = 7.0 codes, 1.12x the unquantised run (seeds 0-4: 1.03-1.13); final-window
    max 0.011 rad = 2.1 codes.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen.iomap import Analog, HBridge, IoMap
from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Plant, Robust, SlidingModeAux, Y, t

theta, omega, u = sp.symbols("theta omega u", real=True)

A, B, C_LOAD = 20.0, 10.0, -3.0  # damping [1/s], input gain [rad/s^2/V], load [rad/s^2]
U_SAT = 10.0  # V, of the 12 V supply

# beyond the thesis: the declared bounds of W1 = [-a, c] and W2 = b
ROBUST = Robust(box={"W1_0_0": (-100.0, 0.0), "W1_0_1": (-50.0, 50.0), "W2_0_0": (2.0, 50.0)})

# how the controller meets the UNO: the pot's wiper on A1, 300 degrees over 0..5 V, theta from
# mid-travel (theta = 1.0472 rad/V volts - 2.618 rad); the H-bridge on D5 (OC0B), direction D7/D8
POT_SPAN = 300.0 * 3.141592653589793 / 180.0
IO = IoMap(inputs={"theta": Analog(channel="A1", gain=POT_SPAN / 5.0, offset=-POT_SPAN / 2.0)},
           outputs={"u": HBridge(pwm="D5", direction=("D7", "D8"), v_supply=12.0, limits=(-U_SAT, U_SAT))})

SCENARIO = dict(seconds=10.0, final_window=2.0, latency=0.63e-3,
                true_values={"W1_0_0": -A, "W1_0_1": C_LOAD, "W2_0_0": B})


def plant() -> Plant:
    return Plant(states=[theta, omega], input=u, f=[omega, -A * omega + C_LOAD], g=[0, B], output=theta,
                 x0=[0.0, 0.0], doc="geared motor with a constant load",
                 units={theta: "rad", omega: "rad/s", u: "V"})


def initial_estimates(seed: int) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    return [-float(rng.uniform(10.0, 30.0)), 0.0], [float(rng.uniform(5.0, 15.0))]


def build(seed: int = 0, **overrides) -> LnocModel:
    w1, w2 = initial_estimates(seed)
    args = dict(
        name="servo_pot", h=1e-3, plant=plant(), relative_degree=2,
        reference=1 + sp.Rational(1, 2) * sp.sin(2 * sp.pi * t), output_name="theta",
        derivatives={1: Differentiator(C=100)}, state_map={theta: Y[0], omega: Y[1]},
        aux=SlidingModeAux(phi1=[omega, 1], phi2=[1], lam=2, alpha=[1], K1=[2.0, 10.0], K2=[2.0],
                           W1_0=w1, W2_0=w2, order=1, robust=ROBUST),
        law=LnocLaw(T=0.1, Q=1000, regularisation="floor"), saturation=U_SAT, io=IO,
        doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
