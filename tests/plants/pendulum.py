"""A pendulum (an arm on a motor shaft) driven by a DC motor through an H-bridge.

Plant (the SIL integrates it by RK4, 10 sub-steps a period):

    theta' = omega,   omega' = -(g/l) sin(theta) - b omega + k u,   y = theta

g/l = 20 1/s^2 (l = 0.49 m), b = 1.5 1/s (viscous and back-EMF damping), k = 8 rad/s^2/V;
u in volts from a 12 V supply, saturated at +-10 V.  theta = 0 hangs down; the arm starts
there at rest (so the differentiator's z1 = 0 starts on the measurement); holding it at
0.9 rad takes about 2 V.

Wiring intended (UNO): quadrature encoder, 1040 counts/rev after 4x decoding (2 pi / 1040 =
6.04 mrad a count), on D2/D3 (INT0/INT1); H-bridge PWM on D6 (OC0A), direction on D7/D8.
The controller's one input is the angle theta in rad, its output u in V.

Design (chapter 3, sliding-mode auxiliary system of order 1 on the differentiator's
omega_e, as in dc_motor):

- theta'' = W1 . phi1 + W2 u with phi1 = [omega, sin~(theta)], phi2 = [1]; true
  W1 = [-b, -g/l] = [-1.5, -20], W2 = k = 8.  sin~ is the Taylor polynomial
  theta (1 - theta^2/6 + theta^4/120) in Horner form (four multiplications): within
  2e-4 of sin on |theta| <= 1 rad, 4.5e-3 at pi/2, and ~1,000 cycles a step cheaper on
  the chip than sinf (bench max 8,792 against 9,803 with sp.sin).  The plant keeps sin.
- Reference 0.5 + 0.4 sin(2 pi t) rad, 1 Hz: at 1 kHz a 1 Hz phase is exactly 1/1000
  turn a step, so y_d, y_d', y_d'' come from a 1000-entry flash sine table (624 cycles);
  0.5 Hz would need 2000 entries, beyond the table limit (1024), and sinf + cosf
  (4,222 cycles measured).
- Law T = 0.3 s: error poles (-1.25 +- 1.33j)/T = -4.2 +- 4.4j, |z| = 0.996 at h = 1 ms
  (T_min = 1.33 ms).  Gains 10/(3 T^2)/k = 4.6 V/rad (0.028 V, under one 47 mV PWM step,
  per encoder count) and 5/(2T)/k = 1.04 V/(rad/s) on omega_e.  Tracking rests on the
  learnt feed-forward; a smaller T mostly amplifies the encoder's quantisation
  (quantised / unquantised mean |e|: 1.24 at T = 0.1 s, 1.06 at 0.2 s, 1.01 at 0.3 s).
- Differentiator C = 100, implicit: follows |theta''| <= k u_max = 80 rad/s^2 (C = 20
  loses the loop).  On the quantised encoder its omega_e error is ~0.15 rad/s rms; the
  explicit scheme's chatter biases the learning there (quantised final-window max |e|
  0.066 against 0.024 unquantised, and ~680 cycles cheaper, so not worth it).
- lambda = 2, K1 = [2, 20], K2 = [2]: the estimates converge within the 10 s run (seed 0:
  W1 -> [-1.89, -20.2], W2 -> 7.97).  Larger gains learn faster but let the quantisation
  noise in omega_e (shared by the regressor, the law's u and s) bias W2 down: quantised /
  unquantised mean |e| 1.11 with gains x2, 1.23 with x4.
- Initial estimates drawn with the seed: W1 = [0, -U(8, 16)], W2 = U(4, 8) (seed 0:
  [0, -13.1], 5.08).  Box (beyond the thesis): damping W1_0_0 in [-10, 0], gravity
  W1_0_1 in [-60, -2], input gain W2 in [4, 40] -- signs known, W2 at most 2x below
  nominal; without the W2 floor a noisy learning can collapse the input gain (W2 -> box
  floor, u chatters between the limits).
- Scenario latency 0.58 ms: the PIL's measured input-to-actuation delay (`lnoc pil`,
  latency mean 9,274 cycles: the encoder read, the step and the PWM write).

Measured (seed 0; tests/plants/README.md):
  lnoc check: no warning (info: T above T_min; the box).
  lnoc sil (10 s, float): mean |e| 0.0505 rad, final-window (2 s) max |e| 0.0231 rad,
    never saturated; equivalence within tolerance: C double vs Python 3.9e-17, C float
    vs Python 3.3e-6 (tolerance 1e-3).
  lnoc bench: cycles a step min 6,943 / mean 8,537 / max 8,792 of 16,000.
  Quantised (scratch experiment: encoder floor(theta 1040 / 2 pi), 8-bit PWM of 12 V):
    mean |e| 0.0510 rad = 8.4 counts, 1.01x the unquantised run (seeds 0-4: 0.97-1.04);
    final-window max 0.011 rad.
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from lnoc_codegen.iomap import Encoder, HBridge, IoMap
from lnoc_codegen.model import Differentiator, LnocLaw, LnocModel, Plant, Robust, SlidingModeAux, Y, t

theta, omega, u = sp.symbols("theta omega u", real=True)

G_L, B, K = 20.0, 1.5, 8.0  # g/l [1/s^2], damping [1/s], input gain [rad/s^2/V]
U_SAT = 10.0  # V, of the 12 V supply

# sin(theta) to 5th order, Horner form: what the auxiliary system learns gravity on
SIN5 = theta * (1 + theta**2 * (sp.Rational(-1, 6) + theta**2 / 120))

# beyond the thesis: the declared bounds of W1 = [-b, -g/l] and W2 = k
ROBUST = Robust(box={"W1_0_0": (-10.0, 0.0), "W1_0_1": (-60.0, -2.0), "W2_0_0": (4.0, 40.0)})

# how the controller meets the UNO: the encoder on D2/D3 (rad), the H-bridge on D6 with
# direction on D7/D8 from the 12 V supply, clamped to the saturation
IO = IoMap(inputs={"theta": Encoder(cpr=1040)},
           outputs={"u": HBridge(pwm="D6", direction=("D7", "D8"), v_supply=12.0, limits=(-U_SAT, U_SAT))})

SCENARIO = dict(seconds=10.0, final_window=2.0, latency=0.58e-3,
                true_values={"W1_0_0": -B, "W1_0_1": -G_L, "W2_0_0": K})


def plant() -> Plant:
    return Plant(states=[theta, omega], input=u, f=[omega, -G_L * sp.sin(theta) - B * omega], g=[0, K],
                 output=theta, x0=[0.0, 0.0], doc="pendulum on a DC motor",
                 units={theta: "rad", omega: "rad/s", u: "V"})


def initial_estimates(seed: int) -> tuple[list, list]:
    rng = np.random.default_rng(seed)
    return [0.0, -float(rng.uniform(8.0, 16.0))], [float(rng.uniform(4.0, 8.0))]


def build(seed: int = 0, **overrides) -> LnocModel:
    w1, w2 = initial_estimates(seed)
    args = dict(
        name="pendulum", h=1e-3, plant=plant(), relative_degree=2,
        reference=sp.Rational(1, 2) + sp.Rational(2, 5) * sp.sin(2 * sp.pi * t), output_name="theta",
        derivatives={1: Differentiator(C=100)}, state_map={theta: Y[0], omega: Y[1]},
        aux=SlidingModeAux(phi1=[omega, SIN5], phi2=[1], lam=2, alpha=[1], K1=[2.0, 20.0], K2=[2.0],
                           W1_0=w1, W2_0=w2, order=1, robust=ROBUST),
        law=LnocLaw(T=0.3, Q=1000, regularisation="floor"), saturation=U_SAT, io=IO,
        doc=__doc__,
    )
    args.update(overrides)
    return LnocModel(**args)
